"""Bundling a trained run as a policy folder: actor, configuration, learning curve, report.

Needs no torch: the held-out evaluation runs the exported actor natively, with seeds apart
from those the run used to pick its best actor.

The output folder is checked before the evaluations start, and its files are written only
once everything is computed (each atomically, all of them with Ctrl-C held back): a bundle
that fails or is interrupted before then leaves the folder as it was.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from trigrasp import _native
from trigrasp._interrupt import signals_deferred
from trigrasp._io import atomic_copy, atomic_write_text, prepare_output_dir, remove_if_empty
from trigrasp._progress import StageProgress, stages
from trigrasp.config import ConfigError, merge
from trigrasp.evaluation import (
    evaluate_native,
    evaluate_scripted,
    resolved_config,
    wilson_interval,
)
from trigrasp.plots import plot_curve
from trigrasp.training.config import builtin_names, eval_env, load_config, load_run_config

#: What a training run folder holds that a bundle needs.
RUN_FILES = ("config.json", "state.json", "best/actor.npz")
#: The keys of a run's ``state.json`` that a bundle reads.
STATE_KEYS = ("num_timesteps", "wall_s", "curve", "best")


class RunFolderError(ConfigError):
    """A folder is not a complete training run: the message names what is missing or bad."""


def builtin_test_task(config: dict[str, Any]) -> dict[str, Any]:
    """The task of the bundle's first test set, the 24 built-ins.

    The run's evaluation task with its objects reset to the built-ins, whatever the run chose
    its best actor on (``[objects] eval``, its selection set).
    """
    return merge(eval_env(config), {"objects": []})


def check_run_folder(run_dir: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The resolved configuration and the state of the training run in ``run_dir``.

    Raises :class:`RunFolderError` naming every file of :data:`RUN_FILES` that is missing,
    or the file that does not read as what a run writes there.
    """
    missing = [name for name in RUN_FILES if not (run_dir / name).is_file()]
    if missing:
        raise RunFolderError(f"{run_dir} is not a training run: no {', '.join(missing)}")
    try:
        config = load_run_config(run_dir)
    except ConfigError as e:
        raise RunFolderError(f"{run_dir} is not a usable training run: {e}") from e
    state_file = run_dir / "state.json"
    try:
        state = json.loads(state_file.read_text())
    except (OSError, ValueError) as e:
        raise RunFolderError(f"{state_file}: {e}") from e
    absent = [k for k in STATE_KEYS if not isinstance(state, dict) or k not in state]
    if absent:
        raise RunFolderError(f"{state_file}: expected the keys {', '.join(absent)} of a run")
    try:
        _native.NativePolicy(str(run_dir / "best" / "actor.npz"))
    except _native.TriGraspError as e:
        raise RunFolderError(f"{run_dir}: best/actor.npz: {e}") from e
    return config, state


def _pct(x: float) -> str:
    return f"{100 * x:.1f} %"


def bundle(
    run_dir: Path,
    out_dir: Path,
    config_toml: Path | None,
    episodes: int = 4,
    seed: int = 0,
    command: str = "",
    progress: StageProgress | None = None,
) -> dict[str, Any]:
    """Copies ``run_dir``'s best actor to ``out_dir`` and writes ``report.json``/``report.md``.

    The run folder (:func:`check_run_folder`) and ``config_toml`` are checked, and the output
    folder prepared, before anything is evaluated; ``progress`` shows the evaluations as
    stages.
    """
    config, state = check_run_folder(run_dir)
    if config_toml is not None:
        load_config(config_toml)
    best_actor = run_dir / "best" / "actor.npz"
    created = prepare_output_dir(out_dir)
    try:
        report, curve = _evaluate_bundle(
            run_dir, out_dir, config, state, episodes, seed, command, stages(progress)
        )
        with signals_deferred():
            atomic_copy(best_actor, out_dir / "actor.npz")
            if config_toml is not None and (
                config_toml.resolve() != (out_dir / "config.toml").resolve()
            ):
                atomic_copy(config_toml, out_dir / "config.toml")
            atomic_write_text(out_dir / "curve.json", json.dumps(curve, indent=1))
            plot_curve(curve, out_dir / "curve.png")
            atomic_write_text(out_dir / "report.json", json.dumps(report, indent=1))
            atomic_write_text(out_dir / "report.md", _markdown(report))
    except BaseException:
        if created:
            remove_if_empty(out_dir)
        raise
    return report


def _evaluate_bundle(
    run_dir: Path,
    out_dir: Path,
    config: dict[str, Any],
    state: dict[str, Any],
    episodes: int,
    seed: int,
    command: str,
    show: StageProgress,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The report of :func:`bundle` and its learning curve, computed without writing."""
    # Evaluated from the run's file, reported as the bundled copy (the same bytes).
    source = str(run_dir / "best" / "actor.npz")
    actor = out_dir / "actor.npz"
    # The test sets are the 24 built-ins and HELD_OUT_SETS.
    task = builtin_test_task(config)
    t = time.monotonic()
    with show.stage("evaluating the actor") as progress:
        policy = evaluate_native(source, task, episodes, seed, progress)
    policy_s = time.monotonic() - t
    with show.stage("scripted baseline") as progress:
        scripted = evaluate_scripted(task, episodes, seed, progress)
    extra = _extra_heldout_sets(config, source, task, episodes, seed, show)
    trained = {e for e in config["objects"]["train"] if isinstance(e, str)}
    seen = sorted(trained & set(builtin_names()))
    selection = config["objects"]["eval"]
    curve = [dict(p) for p in state["curve"]]
    if not state.get("curve_includes_setup"):
        # This run's curve was timed from the end of its set-up: add the set-up, so that
        # every time is counted from the start of the run.
        for p in curve:
            p["wall_s"] = round(p["wall_s"] + state.get("setup_s", 0.0), 2)
        state["best"]["wall_s"] = round(state["best"]["wall_s"] + state.get("setup_s", 0.0), 2)
    time_to_80 = next((p["wall_s"] for p in curve if p["success_rate"] >= 0.8), None)
    report = {
        "policy": str(actor),
        "held_out": "the 24 built-in objects"
        + (f" ({', '.join(seen)} seen in training)" if seen else " (none seen in training)"),
        "selected_on": ", ".join(e if isinstance(e, str) else json.dumps(e) for e in selection)
        if selection
        else "the 24 built-in objects",
        "criterion": "lift-verified: object raised >= grasp.success_height, held grasp.hold_time",
        "episodes_per_object": episodes,
        "seed": seed,
        "selection_seed": config["run"]["eval_seed"],
        "config": resolved_config(task),
        "success_rate": policy["summary"]["success_rate"],
        "successes": policy["summary"]["successes"],
        "episodes": policy["summary"]["episodes"],
        "wilson_95": policy["summary"]["wilson_95"],
        "failures": policy["summary"]["failures"],
        "evaluation_wall_s": round(policy_s, 1),
        "scripted_baseline": {
            k: scripted["summary"][k]
            for k in ("success_rate", "successes", "episodes", "wilson_95", "failures")
        },
        "training": {
            "best": state["best"],
            "time_to_80_s": time_to_80,
            "setup_s": state.get("setup_s"),
            "total_wall_s": round(
                state["wall_s"]
                + (0.0 if state.get("curve_includes_setup") else state.get("setup_s", 0.0)),
                1,
            ),
            "timesteps": state["num_timesteps"],
            "curve": curve,
        },
        "per_object": policy["summary"]["objects"],
        "other_held_out_sets": extra,
        "command": command,
    }
    return report, curve


#: Held-out sets beyond the configuration's evaluation set, each never trained on: the
#: disjoint procedural family (as many episodes as the 24 built-ins get together), the
#: four OBJ meshes and the 24 generated irregular meshes of the held-out collection.
HELD_OUT_SETS: dict[str, list[str]] = {
    "held-out procedural family": ["procedural_heldout"],
    "held-out meshes": ["mesh_vase", "mesh_pear", "mesh_star_prism", "mesh_crescent"],
    "held-out irregular meshes": ["irregular_heldout"],
}


def _extra_heldout_sets(
    config: dict[str, Any],
    actor: str,
    task: dict[str, Any],
    episodes: int,
    seed: int,
    show: StageProgress,
) -> list[dict[str, Any]]:
    """The policy and the scripted planner on :data:`HELD_OUT_SETS` (those not trained on)."""
    # The names trained on (tables of files name none of these sets).
    trained = {e for e in config["objects"]["train"] if isinstance(e, str)}
    rows = []
    for name, objects in HELD_OUT_SETS.items():
        if trained & set(objects):
            continue
        k = episodes * 24 if objects == ["procedural_heldout"] else episodes
        cfg = merge(task, {"objects": objects})
        with show.stage(f"{name}: the actor") as progress:
            p = evaluate_native(actor, cfg, k, seed, progress)["summary"]
        with show.stage(f"{name}: scripted baseline") as progress:
            b = evaluate_scripted(cfg, k, seed, progress)["summary"]
        keys = ("success_rate", "successes", "episodes", "wilson_95", "failures")
        rows.append(
            {
                "set": name,
                "objects": objects,
                "episodes_per_object": k,
                **{key: p[key] for key in keys},
                "per_object": p["objects"],
                "scripted_baseline": {key: b[key] for key in keys},
            }
        )
    return rows


def _markdown(r: dict[str, Any]) -> str:
    lo, hi = r["wilson_95"]
    b = r["scripted_baseline"]
    blo, bhi = b["wilson_95"]
    tr = r["training"]
    lines = [
        "# Bundled policy: held-out evaluation",
        "",
        f"Held-out objects: {r['held_out']}. Criterion: {r['criterion']}.",
        f"{r['episodes_per_object']} episodes per object, seed {r['seed']} (the run picked its"
        f" best actor on {r.get('selected_on', 'the 24 built-in objects')}, with seed"
        f" {r['selection_seed']}).",
        "",
        "| policy | successes | success | 95 % Wilson interval |",
        "| --- | --- | --- | --- |",
        f"| this actor (native, no torch) | {r['successes']}/{r['episodes']} |"
        f" {_pct(r['success_rate'])} | [{_pct(lo)}, {_pct(hi)}] |",
        f"| scripted planner | {b['successes']}/{b['episodes']} | {_pct(b['success_rate'])} |"
        f" [{_pct(blo)}, {_pct(bhi)}] |",
        "",
        f"Failures of the actor: {r['failures'] or 'none'}.",
        "",
    ]
    extra = r.get("other_held_out_sets", [])
    if extra:
        lines += [
            "Other held-out sets, same seed (never trained on):",
            "",
            "| set | episodes per object | this actor | 95 % interval | scripted | failures |",
            "| --- | --- | --- | --- | --- | --- |",
        ]
        for e in extra:
            a, c = e["wilson_95"]
            sb = e["scripted_baseline"]
            lines.append(
                f"| {e['set']} ({', '.join(e['objects'])}) | {e['episodes_per_object']} |"
                f" {e['successes']}/{e['episodes']} ({_pct(e['success_rate'])}) |"
                f" [{_pct(a)}, {_pct(c)}] | {sb['successes']}/{sb['episodes']}"
                f" ({_pct(sb['success_rate'])}) | {e['failures'] or 'none'} |"
            )
        total = r["successes"] + sum(e["successes"] for e in extra)
        n = r["episodes"] + sum(e["episodes"] for e in extra)
        lo2, hi2 = wilson_interval(total, n)
        lines += [
            "",
            f"All held-out episodes together: {total}/{n} ({_pct(total / n)},"
            f" [{_pct(lo2)}, {_pct(hi2)}]).",
            "",
        ]
    lines += [
        "## Training",
        "",
        f"Best held-out success during training {_pct(tr['best']['success_rate'])} at step"
        f" {tr['best']['timesteps']} ({tr['best']['wall_s']} s after the run started);"
        f" first evaluation at >= 80 %: {tr['time_to_80_s']} s; set-up (demonstrations,"
        f" behaviour cloning, critic warm-up) {tr['setup_s']} s; whole run {tr['total_wall_s']} s,"
        f" {tr['timesteps']} environment steps.",
        "",
        "| step | wall-clock s | held-out success | 95 % interval |",
        "| --- | --- | --- | --- |",
    ]
    for p in tr["curve"]:
        a, c = p["wilson_95"]
        lines.append(
            f"| {p['timesteps']} | {p['wall_s']} | {p['successes']}/{p['episodes']}"
            f" ({_pct(p['success_rate'])}) | [{_pct(a)}, {_pct(c)}] |"
        )
    lines += ["", "![learning curve](curve.png)", "", f"Command: `{r['command']}`", ""]
    return "\n".join(lines)
