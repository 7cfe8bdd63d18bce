"""Every plot of TriGrasp: a run's learning curve and training plots (matplotlib, Agg backend).

The learning curve (:func:`plot_curve`, ``curve.png``) is held-out success with its 95 %
Wilson interval against wall-clock minutes since the run started. The training plots, like
the thesis's Figures 5.14 to 5.16 (:func:`plot_training`), come from the run folder's logs -
``tb/progress.csv`` written by SB3's CSV logger and ``curve.json`` with the held-out
evaluations - three PNGs, each quantity against environment steps (left) and wall-clock
minutes since the run started (right):

- ``training_losses.png``: actor and critic loss (``train/actor_loss``, ``train/critic_loss``);
- ``training_rollout.png``: rollout reward and episode length (``rollout/ep_rew_mean``,
  ``rollout/ep_len_mean``: means over SB3's last 100 training episodes);
- ``training_evaluation.png``: held-out evaluation reward and episode length (mean and
  standard deviation of each evaluation in ``curve.json``).

A resumed run keeps the interrupted run's log as ``progress.1.csv`` (and so on); the rows it
logged past its last checkpoint are left out, since the resumed run repeats those steps.
The learning curve over training seeds (:func:`seed_curves`, :func:`plot_seed_curves`,
``trigrasp report RUN_DIR... --out DIR``) is the held-out success of several runs of one
configuration, mean and spread at each evaluated step, against steps and wall-clock.
The plots of a sweep (:func:`plot_sweep`, ``trigrasp sweep``) are each trial's best held-out
success against each searched parameter, and every trial's held-out success against its
time.

Needs matplotlib (the ``train`` and ``cluster`` extras), not torch.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from trigrasp._io import atomic_path
from trigrasp.evaluation import wilson_interval

#: SB3's CSV log in the run's ``tb`` folder.
PROGRESS = "progress.csv"
#: The steps column of SB3's log.
STEPS = "time/total_timesteps"
#: The PNGs :func:`plot_training` writes into the run folder.
PLOTS = ("training_losses.png", "training_rollout.png", "training_evaluation.png")


def keep_progress_log(tb_dir: Path) -> Path | None:
    """Moves ``tb_dir/progress.csv`` to the next free ``progress.K.csv`` (K = 1, 2, ...).

    Called before a resumed run's logger opens (and truncates) ``progress.csv``; returns the
    new name, or None when there was no log.
    """
    current = tb_dir / PROGRESS
    if not current.is_file():
        return None
    k = 1
    while (tb_dir / f"progress.{k}.csv").exists():
        k += 1
    target = tb_dir / f"progress.{k}.csv"
    current.rename(target)
    return target


def progress_logs(tb_dir: Path) -> list[Path]:
    """The run's progress logs in the order they were written (``progress.csv`` last)."""
    earlier = []
    for p in tb_dir.glob("progress.*.csv"):
        middle = p.name[len("progress.") : -len(".csv")]
        if middle.isdigit():
            earlier.append((int(middle), p))
    logs = [p for _, p in sorted(earlier)]
    if (tb_dir / PROGRESS).is_file():
        logs.append(tb_dir / PROGRESS)
    return logs


def _read_csv(path: Path) -> list[dict[str, float]]:
    rows = []
    with path.open(newline="") as f:
        for raw in csv.DictReader(f):
            row = {}
            for key, value in raw.items():
                if key is None or value in (None, ""):
                    continue
                try:
                    row[key] = float(value)
                except ValueError:
                    continue
            if STEPS in row:
                rows.append(row)
    return rows


def read_progress(run_dir: Path) -> list[dict[str, float]]:
    """Every row of the run's progress logs, in step order, across resumes.

    Rows of an interrupted log at or past the first step of the log that follows it are
    dropped: the resumed run went through those steps again from its checkpoint.
    """
    segments = [_read_csv(p) for p in progress_logs(run_dir / "tb")]
    segments = [s for s in segments if s]
    rows: list[dict[str, float]] = []
    for i, seg in enumerate(segments):
        if i + 1 < len(segments):
            resumed_at = segments[i + 1][0][STEPS]
            seg = [r for r in seg if r[STEPS] < resumed_at]
        rows.extend(seg)
    return rows


def read_curve(run_dir: Path) -> list[dict[str, Any]]:
    """The held-out evaluations of ``curve.json`` (empty when there is none)."""
    path = run_dir / "curve.json"
    if not path.is_file():
        return []
    return list(json.loads(path.read_text()))


def _wall_min(row: dict[str, float]) -> float | None:
    # time/run_wall_s: the run's clock (set-up included); older logs have only SB3's own.
    for key in ("time/run_wall_s", "time/time_elapsed"):
        if key in row:
            return row[key] / 60.0
    return None


def _series(rows: list[dict[str, float]], key: str) -> tuple[list, list, list]:
    """Steps, wall-clock minutes and values of the rows that logged ``key``."""
    steps, wall, values = [], [], []
    for r in rows:
        v = r.get(key)
        if v is None or not math.isfinite(v):
            continue
        steps.append(r[STEPS])
        wall.append(_wall_min(r))
        values.append(v)
    return steps, wall, values


def _pyplot() -> Any:
    """The pyplot module of matplotlib on the Agg backend (files only, no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _panel(ax: Any, x: list, y: list, xlabel: str, ylabel: str, band: list | None = None) -> None:
    pairs = [(a, b, c) for a, b, c in zip(x, y, band or [None] * len(x), strict=True)]
    pairs = [p for p in pairs if p[0] is not None]
    if not pairs:
        ax.text(0.5, 0.5, "not logged", ha="center", va="center", transform=ax.transAxes)
    else:
        xs = [p[0] for p in pairs]
        ys = [p[1] for p in pairs]
        ax.plot(xs, ys, marker="o" if len(xs) < 30 else None, ms=3, lw=1.2)
        if band is not None and all(p[2] is not None for p in pairs):
            lo = [p[1] - p[2] for p in pairs]
            hi = [p[1] + p[2] for p in pairs]
            ax.fill_between(xs, lo, hi, alpha=0.2, label="+- 1 std")
            ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)


def _figure(
    title: str,
    panels: list[tuple[str, tuple[list, list, list], list | None]],
    out: Path,
) -> Path:
    plt = _pyplot()
    fig, axes = plt.subplots(len(panels), 2, figsize=(10, 3.2 * len(panels)), squeeze=False)
    for row, (label, (steps, wall, values), band) in enumerate(panels):
        _panel(axes[row][0], steps, values, "environment steps", label, band)
        _panel(axes[row][1], wall, values, "wall-clock since run start, min", label, band)
        axes[row][1].set_xlim(left=0)
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(out) as temporary:
        fig.savefig(temporary, dpi=110, format="png")
    plt.close(fig)
    return out


def plot_training(run_dir: Path) -> list[Path]:
    """Writes the three training plots (module docs) into ``run_dir``; returns their paths.

    Works from the logs alone (``tb/progress*.csv``, ``curve.json``), so it regenerates the
    plots of any run, finished, interrupted or still going.
    """
    run_dir = Path(run_dir)
    rows = read_progress(run_dir)
    curve = read_curve(run_dir)
    written = []
    written.append(
        _figure(
            "Actor and critic loss",
            [
                ("actor loss", _series(rows, "train/actor_loss"), None),
                ("critic loss", _series(rows, "train/critic_loss"), None),
            ],
            run_dir / PLOTS[0],
        )
    )
    written.append(
        _figure(
            "Rollout (training episodes, mean of the last 100)",
            [
                ("episode reward", _series(rows, "rollout/ep_rew_mean"), None),
                ("episode length, steps", _series(rows, "rollout/ep_len_mean"), None),
            ],
            run_dir / PLOTS[1],
        )
    )

    def points(key: str) -> tuple[list, list, list]:
        chosen = [p for p in curve if p.get(key) is not None]
        return (
            [p["timesteps"] for p in chosen],
            [p["wall_s"] / 60.0 for p in chosen],
            [p[key] for p in chosen],
        )

    def spread(mean_key: str, std_key: str) -> list | None:
        chosen = [p for p in curve if p.get(mean_key) is not None]
        if not chosen or any(p.get(std_key) is None for p in chosen):
            return None
        return [p[std_key] for p in chosen]

    written.append(
        _figure(
            "Held-out evaluation (native, lift-verified)",
            [
                ("episode reward", points("mean_return"), spread("mean_return", "std_return")),
                (
                    "episode length, steps",
                    points("mean_length"),
                    spread("mean_length", "std_length"),
                ),
            ],
            run_dir / PLOTS[2],
        )
    )
    return written


def plot_curve(curve: list[dict[str, Any]], out: Path) -> None:
    """Held-out success (with its Wilson interval) against wall-clock minutes, to ``out``.

    Writes nothing for an empty curve.
    """
    plt = _pyplot()
    if not curve:
        return
    t = [p["wall_s"] / 60 for p in curve]
    s = [100 * p["success_rate"] for p in curve]
    lo = [100 * wilson_interval(p["successes"], p["episodes"])[0] for p in curve]
    hi = [100 * wilson_interval(p["successes"], p["episodes"])[1] for p in curve]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.fill_between(t, lo, hi, alpha=0.25, label="95 % Wilson interval")
    ax.plot(t, s, marker="o", label="held-out success")
    ax.axhline(80, ls="--", c="grey", lw=0.8)
    ax.set_xlabel("wall-clock since run start, min")
    ax.set_ylabel("lift-verified success, %")
    ax.set_ylim(0, 100)
    ax.set_xlim(left=0)
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_path(out) as temporary:
        fig.savefig(temporary, dpi=120, format="png")
    plt.close(fig)


def seed_curves(run_dirs: Sequence[Path]) -> dict[str, Any]:
    """The held-out curves of several runs of one configuration (training seeds), pooled.

    At each step that every run evaluated: the runs' success rates, their mean, standard
    deviation, minimum and maximum, and the mean wall-clock. ``start`` is the step-0 point
    (the warm start, or under residual actions the scripted planner); ``beats_start`` is the
    first later step whose mean success is above the start's mean, with its mean wall-clock
    (None when none is). Raises ``ValueError`` for a run without a curve or for runs that
    evaluated on different episodes (a different count per evaluation).
    """
    curves = {str(d): read_curve(Path(d)) for d in run_dirs}
    empty = [d for d, c in curves.items() if not c]
    if empty:
        raise ValueError(f"no curve.json (or an empty one) in {', '.join(empty)}")
    counts = {p["episodes"] for c in curves.values() for p in c}
    if len(counts) != 1:
        raise ValueError(f"the runs evaluated different numbers of episodes: {sorted(counts)}")
    by_step = [{p["timesteps"]: p for p in c} for c in curves.values()]
    common = sorted(set.intersection(*(set(b) for b in by_step)))
    points = []
    for step in common:
        rates = [b[step]["success_rate"] for b in by_step]
        walls = [b[step]["wall_s"] for b in by_step]
        mean = sum(rates) / len(rates)
        std = math.sqrt(sum((r - mean) ** 2 for r in rates) / len(rates))
        points.append(
            {
                "timesteps": step,
                "wall_s": sum(walls) / len(walls),
                "success_rates": rates,
                "mean": mean,
                "std": std,
                "min": min(rates),
                "max": max(rates),
            }
        )
    start = points[0] if points and points[0]["timesteps"] == 0 else None
    beats = None
    if start is not None:
        beats = next((p for p in points[1:] if p["mean"] > start["mean"]), None)
    return {
        "runs": list(curves),
        "episodes_per_evaluation": counts.pop(),
        "points": points,
        "start": start,
        "beats_start": None
        if beats is None
        else {"timesteps": beats["timesteps"], "wall_s": beats["wall_s"]},
    }


def plot_seed_curves(summary: Mapping[str, Any], out: Path) -> Path:
    """Plots the pooled curve of :func:`seed_curves` to ``out``.

    Mean, +- 1 std band, min-max band and each run, against environment steps and against
    wall-clock minutes.
    """
    plt = _pyplot()
    pts = summary["points"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), squeeze=False)
    for ax, key, scale, label in (
        (axes[0][0], "timesteps", 1.0, "environment steps"),
        (axes[0][1], "wall_s", 1 / 60, "wall-clock since run start, min (mean of runs)"),
    ):
        x = [p[key] * scale for p in pts]
        mean = [100 * p["mean"] for p in pts]
        ax.fill_between(
            x,
            [100 * p["min"] for p in pts],
            [100 * p["max"] for p in pts],
            alpha=0.12,
            label="min-max",
        )
        ax.fill_between(
            x,
            [100 * (p["mean"] - p["std"]) for p in pts],
            [100 * (p["mean"] + p["std"]) for p in pts],
            alpha=0.25,
            label="+- 1 std",
        )
        for i in range(len(summary["runs"])):
            ax.plot(x, [100 * p["success_rates"][i] for p in pts], lw=0.6, alpha=0.5)
        ax.plot(x, mean, marker="o", ms=3, lw=1.6, c="k", label=f"mean of {len(summary['runs'])}")
        if summary["start"] is not None:
            ax.axhline(100 * summary["start"]["mean"], ls="--", c="grey", lw=0.8, label="start")
        ax.set_xlabel(label)
        ax.set_ylabel("held-out success, %")
        ax.set_ylim(0, 100)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    with atomic_path(out) as temporary:
        fig.savefig(temporary, dpi=110, format="png")
    plt.close(fig)
    return out


def is_run_folder(run_dir: Path) -> bool:
    """Whether ``run_dir`` holds a run's logs (``tb/progress*.csv`` or ``curve.json``)."""
    return bool(read_curve(run_dir)) or bool(progress_logs(run_dir / "tb"))


def plot_run(run_dir: Path) -> list[Path]:
    """Writes the training plots and, when there is a curve, ``curve.png``; returns the paths.

    What ``trigrasp report`` regenerates from a run folder's logs.
    """
    run_dir = Path(run_dir)
    written = plot_training(run_dir)
    curve = read_curve(run_dir)
    if curve:
        plot_curve(curve, run_dir / "curve.png")
        written.append(run_dir / "curve.png")
    return written


def plot_sweep(
    rows: list[dict[str, Any]],
    params: Sequence[Any],
    curves: Mapping[str, list[dict[str, float]]],
    folder: Path,
) -> list[Path]:
    """The plots of a sweep into ``folder``; returns the files written.

    ``rows`` are the sweep's trials (``trial``, ``status``, each parameter's value by its key,
    ``best_success_rate``), ``params`` the searched parameters (``key``, ``kind``; a
    ``loguniform`` one gets a log axis, a ``choice`` one its values as categories), ``curves``
    each trial's held-out evaluations (``wall_s``, ``success_rate``). Writes
    ``success_vs_<key>.png`` per parameter and ``success_vs_time.png``.
    """
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    scored = [r for r in rows if r.get("best_success_rate") is not None]
    written = []
    markers = {"finished": "o", "stopped early": "x", "failed": "s", "unfinished": "^"}
    for p in params:
        fig, ax = plt.subplots(figsize=(5.5, 3.5))
        if p.kind == "choice":
            labels = [json.dumps(c) for c in p.choices]
            ax.set_xticks(range(len(labels)), labels, rotation=20, fontsize=8)
        elif p.kind == "loguniform":
            ax.set_xscale("log")

        def x_of(value: Any, p: Any = p) -> float:
            if p.kind == "choice":
                return float([json.dumps(c) for c in p.choices].index(json.dumps(value)))
            return float(value)

        for status, marker in markers.items():
            points = [r for r in scored if r["status"] == status]
            if points:
                ax.scatter(
                    [x_of(r[p.key]) for r in points],
                    [100 * r["best_success_rate"] for r in points],
                    marker=marker,
                    label=status,
                )
        ax.set_xlabel(p.key)
        ax.set_ylabel("best held-out success, %")
        ax.set_ylim(-2, 102)
        ax.grid(True, alpha=0.3)
        if scored:
            ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        out = folder / f"success_vs_{re.sub(r'[^A-Za-z0-9_.-]', '_', p.key)}.png"
        with atomic_path(out) as temporary:
            fig.savefig(temporary, dpi=110, format="png")
        plt.close(fig)
        written.append(out)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for trial, curve in sorted(curves.items()):
        if curve:
            ax.plot(
                [c["wall_s"] / 60 for c in curve],
                [100 * c["success_rate"] for c in curve],
                marker="o",
                ms=3,
                label=trial,
            )
    ax.set_xlabel("trial time, min")
    ax.set_ylabel("held-out success, %")
    ax.set_ylim(-2, 102)
    ax.set_xlim(left=0)
    ax.grid(True, alpha=0.3)
    if any(curves.values()) and len(curves) <= 12:
        ax.legend(loc="best", fontsize=7)
    fig.tight_layout()
    out = folder / "success_vs_time.png"
    with atomic_path(out) as temporary:
        fig.savefig(temporary, dpi=110, format="png")
    plt.close(fig)
    written.append(out)
    return written
