"""Evaluating a policy on the objects: the native runs, their summaries and the report folder.

A policy is ``"scripted"`` (the native perception-driven planner) or a native policy file
(``.npz``), run in the native core without torch. The summaries computed from the native
episode records give success with a Wilson interval, returns, quality, a per-object table and
the failure breakdown; :func:`write_report` writes ``summary.json``, ``report.html`` and the
re-run example episodes of ``trigrasp evaluate --out``.

The native runs take a ``progress(done, total)`` callback and stop on Ctrl-C (raising
``KeyboardInterrupt``, their results dropped). The report's files are written whole or not at
all: the examples are re-run into a staging folder, and the files are put in place together
only once everything is computed, so an interrupted or failed report leaves the folder as it
was.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
from collections import Counter, defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from trigrasp import _native
from trigrasp._interrupt import signals_deferred
from trigrasp._io import atomic_write_text, fsync_folder
from trigrasp._progress import ProgressCallback, StageProgress, stages
from trigrasp.config import merge, to_json
from trigrasp.objects import pin_objects
from trigrasp.reports import render_evaluation_html
from trigrasp.training.config import eval_env, load_config

#: The policy name of the native scripted planner.
SCRIPTED = "scripted"

#: What runs the episodes of an evaluation: ``(policy, config, episodes, seed, progress)`` to
#: the episode records in the native order (episode k of object j at ``episodes * j + k``).
#: :func:`run_episodes` runs them in this process; ``trigrasp.cluster`` on Ray workers.
EpisodeRunner = Callable[
    [str, "dict[str, Any] | None", int, int, "ProgressCallback | None"], list[dict[str, Any]]
]


def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default)."""
    if n <= 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def _stats(values: list[float]) -> dict[str, float]:
    if not values:
        return {"mean": 0.0, "std": 0.0, "min": 0.0, "max": 0.0}
    mean = sum(values) / len(values)
    var = sum((v - mean) ** 2 for v in values) / len(values)
    return {"mean": mean, "std": math.sqrt(var), "min": min(values), "max": max(values)}


def summarize(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Summary of episode records (the native ``EpisodeRecord`` fields).

    Each object's row says why the hand cannot grasp it (``ungraspable``: the reasons of its
    episodes, empty when it can; ``ungraspable_episodes``: how many of them), so that an
    object that fails for that reason is not mistaken for a policy's failure.
    """
    n = len(records)
    wins = sum(1 for r in records if r["success"])
    per_object: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for r in records:
        per_object[r["object"]].append(r)
    objects = []
    for name, rows in per_object.items():
        k = sum(1 for r in rows if r["success"])
        lo, hi = wilson_interval(k, len(rows))
        objects.append(
            {
                "object": name,
                "episodes": len(rows),
                "successes": k,
                "success_rate": k / len(rows),
                "wilson_95": [lo, hi],
                "mean_return": _stats([r["episode_return"] for r in rows])["mean"],
                "mean_length": _stats([float(r["length"]) for r in rows])["mean"],
                "failures": dict(Counter(r["failure"] for r in rows if not r["success"])),
                "ungraspable": sorted({why for r in rows for why in r.get("ungraspable", [])}),
                "ungraspable_episodes": sum(1 for r in rows if r.get("ungraspable")),
            }
        )
    grasped = [r for r in records if r["contacts"] > 0]
    return {
        "episodes": n,
        "successes": wins,
        "success_rate": wins / n if n else 0.0,
        "wilson_95": list(wilson_interval(wins, n)),
        "return": _stats([r["episode_return"] for r in records]),
        "length": _stats([float(r["length"]) for r in records]),
        "quality": _stats([r["quality"] for r in grasped]),
        "epsilon": _stats([r["epsilon"] for r in grasped]),
        "failures": dict(Counter(r["failure"] for r in records if not r["success"])),
        "sim_time_s": sum(r["sim_time"] for r in records),
        "objects": objects,
    }


def evaluate_scripted(
    config: dict[str, Any] | None = None,
    episodes: int = 5,
    seed: int = 0,
    progress: ProgressCallback | None = None,
) -> dict[str, Any]:
    """Runs the native scripted planner on every object of ``config``'s set.

    ``progress(done, total)`` is called with the episodes done as they finish.
    """
    records = _native.evaluate_scripted(to_json(config), episodes, seed, progress)
    return {"policy": "scripted", "summary": summarize(records), "records": records}


def evaluate_native(
    policy_path: str,
    config: dict[str, Any] | None = None,
    episodes: int = 5,
    seed: int = 0,
    progress: ProgressCallback | None = None,
) -> dict[str, Any]:
    """Runs a native policy (``.npz`` weight file) on every object of ``config``'s set.

    Inference runs in the native core: no torch is needed. ``progress`` as for
    :func:`evaluate_scripted`.
    """
    records = _native.evaluate_policy(to_json(config), str(policy_path), episodes, seed, progress)
    return {"policy": str(policy_path), "summary": summarize(records), "records": records}


def run_episodes(
    policy: str,
    config: dict[str, Any] | None = None,
    episodes: int = 5,
    seed: int = 0,
    progress: ProgressCallback | None = None,
) -> list[dict[str, Any]]:
    """The episode records of ``policy`` (``"scripted"`` or a policy file), run natively here."""
    if policy == SCRIPTED:
        return evaluate_scripted(config, episodes, seed, progress)["records"]
    return evaluate_native(policy, config, episodes, seed, progress)["records"]


def policy_config(
    policy: str, overrides: Mapping[str, Any], objects: Sequence[Any] = ()
) -> dict[str, Any]:
    """The task configuration to evaluate ``policy`` under: its layers, deep-merged.

    A policy file's neighbour ``config.toml`` (the training configuration bundled with it)
    supplies its ``[env]`` task settings, without its object set; ``overrides`` (keys of the
    native ``TaskConfig``) are merged over them key by key (:func:`trigrasp.config.merge`),
    and ``objects``, when given, are the objects evaluated (names and tables of files,
    :mod:`trigrasp.objects`). The native defaults fill in the rest (:func:`resolved_config`
    shows them).
    """
    base: dict[str, Any] = {}
    if policy != SCRIPTED:
        sidecar = Path(policy).with_name("config.toml")
        if sidecar.is_file():
            base = eval_env(load_config(sidecar))
            base.pop("objects", None)
    layers: list[Mapping[str, Any]] = [overrides]
    if objects:
        layers.append({"objects": list(objects)})
    return merge(base, *layers)


def resolved_config(config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The whole task configuration that ``config`` (overrides) stands for.

    Every key is there, the native defaults filling those not given; a bad key raises the
    native error that names it.
    """
    return dict(_native.task_config(to_json(config)))


def evaluate(
    policy: str,
    config: dict[str, Any] | None = None,
    episodes: int = 5,
    seed: int = 0,
    progress: ProgressCallback | None = None,
    runner: EpisodeRunner | None = None,
) -> dict[str, Any]:
    """Runs ``policy`` (``"scripted"`` or a native policy file) on every object of ``config``.

    Returns the policy name, the resolved task configuration with its file objects pinned
    (:func:`pinned_config`; the runs use it), the :func:`summarize` summary and the episode
    records. ``progress`` as for :func:`evaluate_scripted`; ``runner`` runs the episodes
    (:func:`run_episodes`, here, by default).
    """
    resolved = pinned_config(config)
    records = (runner or run_episodes)(policy, resolved, episodes, seed, progress)
    name = SCRIPTED if policy == SCRIPTED else str(policy)
    return {"policy": name, "config": resolved, "summary": summarize(records), "records": records}


def pinned_config(config: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """:func:`resolved_config` with its file objects pinned (:func:`trigrasp.objects.pin_objects`).

    Each file object becomes a table with its absolute path, name and content digest: an
    evaluation runs on exactly these files, and the re-runs of its report (or any later run
    of the same configuration) refuse a file that changed since, naming it.
    """
    resolved = resolved_config(config)
    if any(not isinstance(e, str) for e in resolved.get("objects", [])):
        resolved["objects"] = pin_objects(resolved["objects"])
    return resolved


def write_report(
    result: dict[str, Any],
    config: dict[str, Any],
    episodes: int,
    seed: int,
    folder: Path,
    baseline: bool = True,
    examples: int = 3,
    progress: StageProgress | None = None,
    runner: EpisodeRunner | None = None,
) -> list[dict[str, Any]]:
    """Writes an evaluation's ``summary.json`` and ``report.html`` into ``folder``.

    ``result`` is what :func:`evaluate` returned for ``config``, ``episodes`` and ``seed``.
    With ``baseline`` a policy file's evaluation gets the scripted planner's on the same
    episodes beside it; the first ``examples`` successes and failures are re-run with a
    picture and an episode log each (:func:`write_examples`). Returns those examples; the
    ``reproduced`` flag of each says whether its re-run ended exactly as evaluated.

    Nothing is written until everything is computed and written to a staging folder beside
    the files: an exception (a full disk) or Ctrl-C before then leaves ``folder`` as it was.
    The files are then renamed into place together. ``progress`` shows the baseline and the
    re-runs as stages; ``runner`` runs the baseline's episodes (as for :func:`evaluate`).
    """
    policy = result["policy"]
    # The configuration the evaluation ran on (its files pinned): the baseline and the
    # re-runs use the same files, or refuse one that changed.
    config = result.get("config", config)
    show = stages(progress)
    folder.mkdir(parents=True, exist_ok=True)
    base_result = None
    if baseline and policy != SCRIPTED:
        with show.stage("scripted baseline") as progress_of_baseline:
            base_records = (runner or run_episodes)(
                SCRIPTED, config, episodes, seed, progress_of_baseline
            )
            base_result = {
                "policy": SCRIPTED,
                "summary": summarize(base_records),
                "records": base_records,
            }
    with _staged_examples(folder) as staging:
        with show.stage("re-running examples") as progress_of_reruns:
            shown, files = _rerun_examples(
                policy,
                config,
                result["records"],
                folder,
                staging,
                examples,
                "episodes",
                progress_of_reruns,
            )
        summary = {
            "policy": policy,
            "config": result["config"] if "config" in result else resolved_config(config),
            "episodes_per_object": episodes,
            "seed": seed,
            "summary": result["summary"],
            "scripted_baseline": None if base_result is None else base_result["summary"],
            "examples": shown,
            "records": result["records"],
        }
        # Written beside the staged examples first: what can fail (a full disk) fails before
        # anything in the folder is replaced; the renames that follow do not.
        staging.mkdir(parents=True, exist_ok=True)
        for name, text in (
            ("summary.json", json.dumps(summary, indent=1)),
            ("report.html", render_evaluation_html(result, base_result, shown)),
        ):
            atomic_write_text(staging / name, text)
            files.append((staging / name, folder / name))
        with signals_deferred():
            _move_into_place(files)
    return shown


def file_stem(name: str, limit: int = 80) -> str:
    """An object name as part of a file name.

    Only ``A-Za-z0-9_.-`` (the ``/`` of a folder's object name becomes ``_``), no leading
    dot, at most ``limit`` characters.
    """
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name).lstrip(".") or "object"
    return safe[:limit]


def select_examples(records: list[dict[str, Any]], per_kind: int = 3) -> list[int]:
    """Indices of the first ``per_kind`` successful and first ``per_kind`` failed records.

    Chosen in record order (deterministic for a given evaluation), successes first.
    """
    wins = [i for i, r in enumerate(records) if r["success"]][:per_kind]
    losses = [i for i, r in enumerate(records) if not r["success"]][:per_kind]
    return wins + losses


def write_examples(
    policy: str,
    config: dict[str, Any] | None,
    records: list[dict[str, Any]],
    out_dir: Path,
    per_kind: int = 3,
    folder: str = "episodes",
    progress: ProgressCallback | None = None,
) -> list[dict[str, Any]]:
    """Re-runs selected evaluated episodes with a picture and an episode log each.

    ``policy`` is ``"scripted"`` or the native policy file the records came from, ``config``
    the task configuration they ran under. The first ``per_kind`` successes and failures
    (:func:`select_examples`) are re-simulated natively from their seed and object, exactly
    as evaluated; each gets a shaded picture of its final scene (PNG, an oblique view of the
    hand and the object) and its MCAP log (``trigrasp replay`` re-simulates it) in
    ``out_dir / folder``. Returns one entry per example, with the files relative to
    ``out_dir`` and ``reproduced``: whether the re-run's record equals the evaluated one.

    The re-runs write into a staging folder beside ``folder``; their files are moved into
    ``folder`` together once all are done (an exception or Ctrl-C before leaves none).
    ``progress(done, total)`` is called with the re-runs done.
    """
    with _staged_examples(out_dir) as staging:
        entries, files = _rerun_examples(
            policy, config, records, out_dir, staging, per_kind, folder, progress
        )
        with signals_deferred():
            _move_into_place(files)
    return entries


@contextlib.contextmanager
def _staged_examples(out_dir: Path) -> Iterator[Path]:
    """A staging folder in ``out_dir`` for re-run files, removed with what is left in it."""
    staging = out_dir / f".episodes.partial-{os.getpid()}"
    try:
        yield staging
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _rerun_examples(
    policy: str,
    config: dict[str, Any] | None,
    records: list[dict[str, Any]],
    out_dir: Path,
    staging: Path,
    per_kind: int,
    folder: str,
    progress: ProgressCallback | None,
) -> tuple[list[dict[str, Any]], list[tuple[Path, Path]]]:
    """The re-runs of :func:`write_examples` into ``staging``, without moving their files.

    Returns the entries, and the moves (staged file, final file) that put their files into
    ``out_dir / folder``.
    """
    chosen = select_examples(records, per_kind)
    if not chosen:
        return [], []
    staging.mkdir(parents=True, exist_ok=True)
    entries: list[dict[str, Any]] = []
    requests = []
    moves: list[tuple[Path, Path]] = []
    for n, i in enumerate(chosen):
        r = records[i]
        kind = "success" if r["success"] else "failure"
        stem = f"{n:02d}_{kind}_{file_stem(r['object'])}_seed{r['seed']}"
        entries.append(
            {
                "kind": kind,
                "record_index": i,
                "image": f"{folder}/{stem}.png",
                "mcap": f"{folder}/{stem}.mcap",
            }
        )
        requests.append(
            {
                "seed": r["seed"],
                "object": r["object"],
                "image": str(staging / f"{stem}.png"),
                "mcap": str(staging / f"{stem}.mcap"),
            }
        )
        for suffix in (".png", ".mcap"):
            moves.append((staging / f"{stem}{suffix}", out_dir / folder / f"{stem}{suffix}"))
    reports = _native.render_episodes(
        to_json(config), str(policy), json.dumps(requests), progress=progress
    )
    for entry, report in zip(entries, reports, strict=True):
        record = records[entry["record_index"]]
        entry.update(
            {
                key: record[key]
                for key in ("object", "seed", "success", "failure", "episode_return", "length")
            }
        )
        entry["episode_seed"] = report["episode_seed"]
        entry["reproduced"] = report["record"] == record
        if not entry["reproduced"]:
            entry["rerun"] = report["record"]
    return entries, moves


def _move_into_place(moves: list[tuple[Path, Path]]) -> None:
    """Renames each staged file over its final name (same folder tree: one step each)."""
    for staged, final in moves:
        final.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged, final)
    for folder in {final.parent for _, final in moves}:
        fsync_folder(folder)
