"""Sweeps of training configurations: ``trigrasp sweep``, trials of ``trigrasp train`` on Ray Tune.

A search space is a TOML file naming configuration keys as ``trigrasp train --set`` does
(``algorithm.learning_rate``, ``env.reward.w_quality``), each with one distribution::

    [algorithm]
    learning_rate = { loguniform = [1e-4, 1e-2] }
    batch_size = { choice = [128, 256, 512] }
    net_arch = { choice = [[64, 64], [256, 256]] }

    [run]
    seed = { int = [0, 9] }           # both ends included

    "env.reward.w_quality" = { uniform = [0.0, 2.0] }

:func:`prepare` reads the training configuration and the space and refuses, naming the key, a
key the training configuration does not have, a distribution that is not one of
:data:`DISTRIBUTIONS`, a range that is empty or not finite, and any value of the space the
training configuration refuses (each end of a range and every choice is checked as
``trigrasp train`` checks it, the native task included), before Ray starts.

:func:`run_sweep` runs the trials on Ray Tune (the ``cluster`` extra) with an Optuna search
and early stopping of poor trials (ASHA, or the median stopping rule): each trial is one
training run (the ``train`` extra) that reports its held-out success at every evaluation. The
trial's run folder (``run/`` of the trial's folder) is kept with the sweep; its checkpoints
are Tune's, so an interrupted sweep restored from its ``--out`` folder continues each
unfinished trial from its last checkpoint and starts the ones not started. At the end the
sweep's folder holds ``results.csv`` and ``results.json`` (a row per trial), ``best.toml``
(the configuration of the best trial, for ``trigrasp train``) and the plots of the search
(``plots/``).

This module imports Ray only inside :func:`run_sweep` and the trials.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import os
import shutil
import signal
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trigrasp._io import atomic_write_text
from trigrasp.config import ConfigError, check_values, merge
from trigrasp.training.config import load_config, read_toml

#: The distributions of a search space; ``int`` includes both ends.
DISTRIBUTIONS = ("uniform", "loguniform", "int", "choice")
#: Early stopping of poor trials: asynchronous successive halving or the median rule.
SCHEDULERS = ("asha", "median", "none")
#: The metric every trial reports at each held-out evaluation, maximised.
METRIC = "success_rate"
#: Keys each trial sets itself: not searchable.
RESERVED = {
    "run.out": "each trial trains in its own folder of the sweep",
    "run.progress_bar": "trials run without a terminal",
}
#: The experiment's folder inside the sweep's ``--out`` folder (Tune's state, the trials).
EXPERIMENT = "tune"
#: What a sweep writes into its ``--out`` folder besides the experiment.
REQUEST_FILE = "sweep.json"

#: One training run of a trial: ``(config, resume, on_eval)`` as
#: :func:`trigrasp.training.loop.train` takes them; returns the run's final state.
TrainFunction = Callable[[dict[str, Any], Path | None, Callable[[dict[str, Any]], None]], Any]


@dataclass(frozen=True)
class Param:
    """One searched key: its distribution and range (or its choices)."""

    key: str
    kind: str
    low: float | int = 0
    high: float | int = 0
    choices: tuple[Any, ...] = ()

    def probes(self) -> list[Any]:
        """The values checked against the training configuration before the sweep."""
        return list(self.choices) if self.kind == "choice" else [self.low, self.high]

    def domain(self, tune: Any) -> Any:
        """The Tune search domain (a choice by index: its values may be lists)."""
        if self.kind == "uniform":
            return tune.uniform(self.low, self.high)
        if self.kind == "loguniform":
            return tune.loguniform(self.low, self.high)
        if self.kind == "int":
            return tune.randint(int(self.low), int(self.high) + 1)
        return tune.choice(list(range(len(self.choices))))

    def decode(self, value: Any) -> Any:
        """The configuration value of the Tune sample ``value``."""
        if self.kind == "choice":
            return self.choices[int(value)]
        if self.kind == "int":
            return int(value)
        return float(value)

    def as_dict(self) -> dict[str, Any]:
        """The parameter as JSON-ready data (``sweep.json``)."""
        if self.kind == "choice":
            return {"key": self.key, "choice": list(self.choices)}
        return {"key": self.key, self.kind: [self.low, self.high]}


@dataclass
class Sweep:
    """A checked sweep request: the training configuration's layers, the space, the budget."""

    config_file: Path
    base: dict[str, Any]
    params: list[Param]
    trials: int
    out: Path
    cpus_per_trial: int = 1
    scheduler: str = "asha"
    seed: int = 0
    resolved: dict[str, Any] = field(default_factory=dict)

    def request(self) -> dict[str, Any]:
        """What identifies the sweep: a resumed sweep must ask for the same."""
        return {
            "config": self.base,
            "space": [p.as_dict() for p in self.params],
            "trials": self.trials,
            "cpus_per_trial": self.cpus_per_trial,
            "scheduler": self.scheduler,
            "seed": self.seed,
        }

    @property
    def experiment(self) -> Path:
        """Tune's experiment folder."""
        return self.out / EXPERIMENT

    def max_timesteps(self) -> int:
        """The most environment steps a trial trains for (the schedulers' horizon)."""
        total = int(self.resolved["run"]["total_timesteps"])
        for p in self.params:
            if p.key == "run.total_timesteps":
                total = max(total, *(int(v) for v in p.probes()))
        return total

    def settings(self, sample: Mapping[str, Any]) -> dict[str, Any]:
        """The configuration values, by dotted key, of a trial's Tune sample."""
        return {p.key: p.decode(sample[p.key]) for p in self.params}


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _leaves(table: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(dotted key, distribution table) of a space: a table whose keys are distributions."""
    for key, value in table.items():
        dotted = f"{prefix}.{key}" if prefix else key
        if isinstance(value, Mapping) and value and set(value) <= set(DISTRIBUTIONS):
            yield dotted, value
        elif isinstance(value, Mapping) and value:
            yield from _leaves(value, dotted)
        else:
            yield dotted, value


def _param(where: str, key: str, spec: Any) -> Param:
    """The parameter of ``key`` from its distribution table, or a ConfigError naming it."""
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise ConfigError(
            f"{where}: {key} = {spec!r}: expected one distribution, as"
            f" {{ {' | '.join(f'{d} = ...' for d in DISTRIBUTIONS)} }}"
        )
    ((kind, value),) = spec.items()
    if kind == "choice":
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{where}: {key}: choice = {value!r}; expected a non-empty list")
        check_values(value, key)
        return Param(key, kind, choices=tuple(value))
    if not (isinstance(value, list) and len(value) == 2 and all(map(_is_number, value))):
        raise ConfigError(f"{where}: {key}: {kind} = {value!r}; expected [low, high], two numbers")
    low, high = value
    if not all(math.isfinite(v) for v in (low, high)):
        raise ConfigError(f"{where}: {key}: {kind} = {value!r}; expected finite numbers")
    if kind == "int":
        if not all(isinstance(v, int) for v in (low, high)) or low > high:
            raise ConfigError(
                f"{where}: {key}: int = {value!r}; expected [low, high], integers, low <= high"
            )
        return Param(key, kind, low, high)
    if not low < high:
        raise ConfigError(f"{where}: {key}: {kind} = {value!r}; expected low < high")
    if kind == "loguniform" and low <= 0:
        raise ConfigError(f"{where}: {key}: loguniform = {value!r}; expected 0 < low < high")
    return Param(key, kind, float(low), float(high))


def read_space(path: str | Path) -> list[Param]:
    """The parameters of the search space file ``path``; ConfigError names the file and key."""
    table = read_toml(path)
    params: list[Param] = []
    seen: set[str] = set()
    for key, spec in _leaves(table):
        if key in seen:
            raise ConfigError(f"{path}: {key}: given twice")
        seen.add(key)
        if key in RESERVED:
            raise ConfigError(f"{path}: {key}: not searchable ({RESERVED[key]})")
        params.append(_param(str(path), key, spec))
    if not params:
        raise ConfigError(f"{path}: no parameter to search (expected TABLE.KEY = {{ ... }})")
    return params


def check_space(base: Mapping[str, Any], params: list[Param], where: str) -> dict[str, Any]:
    """Checks each value of the space against the training configuration ``base``.

    Every end of a range and every choice is layered over ``base`` on its own and checked as
    ``trigrasp train --set KEY=VALUE`` would be (unknown keys, types, ranges, the native task
    configuration). Returns ``base`` resolved; raises ConfigError naming the key and value.
    """
    resolved = load_config(None, (), base)
    for p in params:
        # The task tables are built natively for keys that reach the task alone.
        task = p.key.split(".", 1)[0] in ("env", "train_env", "objects")
        for value in p.probes():
            try:
                load_config(None, (), base, {p.key: value}, task=task)
            except ConfigError as e:
                raise ConfigError(f"{where}: {p.key} = {value!r} is refused: {e}") from None
    return resolved


def prepare(
    config_file: str | Path,
    space_file: str | Path,
    trials: int,
    out: str | Path,
    cpus_per_trial: int = 1,
    scheduler: str = "asha",
    seed: int = 0,
) -> Sweep:
    """The checked sweep: the configuration, the space (:func:`check_space`), the folder.

    Nothing starts here. An ``out`` folder that holds another sweep (its ``sweep.json``
    asks for something else) or other files is refused.
    """
    if scheduler not in SCHEDULERS:
        raise ConfigError(f"scheduler = {scheduler!r}; expected one of {', '.join(SCHEDULERS)}")
    base = read_toml(config_file)
    params = read_space(space_file)
    resolved = check_space(base, params, str(space_file))
    sweep = Sweep(
        Path(config_file),
        base,
        params,
        trials,
        Path(out),
        cpus_per_trial,
        scheduler,
        seed,
        resolved,
    )
    folder = sweep.out
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"--out {folder}: is a file, not a folder")
    request_file = folder / REQUEST_FILE
    if request_file.is_file():
        try:
            earlier = json.loads(request_file.read_text())
        except (OSError, ValueError) as e:
            raise ConfigError(f"{request_file}: {e}") from e
        if earlier != json.loads(json.dumps(sweep.request())):
            raise ConfigError(
                f"--out {folder} holds another sweep (its {REQUEST_FILE} asks for other"
                " settings); give a new folder, or the same settings to resume it"
            )
    elif folder.is_dir() and any(folder.iterdir()):
        raise ConfigError(f"--out {folder}: not empty and not a sweep's folder")
    return sweep


def _train(config: dict[str, Any], resume: Path | None, on_eval: Any) -> Any:
    """The training run of a trial (needs the ``train`` extra)."""
    from trigrasp.training.loop import train

    return train(config, resume, log=lambda message: print(message, flush=True), on_eval=on_eval)


def _copy_run(source: Path, target: Path, keep: str | None) -> None:
    """``source`` run folder into ``target``, of its checkpoints only ``keep``."""

    def ignore(folder: str, names: list[str]) -> list[str]:
        if Path(folder).name != "checkpoints":
            return []
        return [n for n in names if n != keep]

    shutil.copytree(source, target, ignore=ignore, dirs_exist_ok=True)


def _newest_checkpoint(run_dir: Path) -> str | None:
    """The newest checkpoint folder's name in ``run_dir`` (each is renamed in whole)."""
    folder = run_dir / "checkpoints"
    if not folder.is_dir():
        return None
    names = sorted(p.name for p in folder.glob("step_*") if p.is_dir())
    return names[-1] if names else None


def trial(sample: dict[str, Any], sweep: Sweep, train_fn: TrainFunction | None = None) -> None:
    """One trial on a Ray worker: the training run of ``sample``, reported to Tune.

    The run trains in ``run/`` of the trial's working folder (kept with the sweep). Every
    held-out evaluation is reported (``success_rate``, ``timesteps``, ``wall_s``), with the
    run folder as a Tune checkpoint whenever a newer training checkpoint was written; a
    trial restored from one resumes its run from that checkpoint.
    """
    from ray import tune

    cpus = sweep.cpus_per_trial
    # The native thread pool starts with the first native call in this worker: one thread
    # per CPU of the trial.
    os.environ.setdefault("RAYON_NUM_THREADS", str(cpus))
    run_dir = Path.cwd() / "run"
    settings: dict[str, Any] = {
        **sweep.settings(sample),
        "run.out": str(run_dir),
        "run.progress_bar": False,
    }
    if sweep.resolved["run"]["threads"] == 0 and "run.threads" not in settings:
        settings["run.threads"] = cpus
    config = load_config(None, (), sweep.base, settings)
    resume = None
    restored = tune.get_checkpoint()
    if restored is not None:
        with restored.as_directory() as folder:
            _copy_run(Path(folder) / "run", run_dir, _newest_checkpoint(Path(folder) / "run"))
        resume = run_dir
    reported = _newest_checkpoint(run_dir)

    def report(point: dict[str, Any]) -> None:
        nonlocal reported
        metrics = {
            METRIC: float(point["success_rate"]),
            "timesteps": int(point["timesteps"]),
            "wall_s": float(point["wall_s"]),
            "successes": int(point["successes"]),
            "episodes": int(point["episodes"]),
        }
        newest = _newest_checkpoint(run_dir)
        if newest is None or newest == reported:
            tune.report(metrics)
            return
        with tempfile.TemporaryDirectory(prefix="trigrasp-trial-") as staging:
            _copy_run(run_dir, Path(staging) / "run", newest)
            reported = newest
            tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(staging))

    (train_fn or _train)(config, resume, report)


@dataclass
class SweepResult:
    """What a sweep gave: a row per trial, the best row, whether every trial has ended."""

    rows: list[dict[str, Any]]
    best: dict[str, Any] | None
    complete: bool
    files: list[Path]


class _Progress:
    """Tune callback of a sweep's progress: a line per trial event.

    Each line has the trials running, finished, stopped early and failed, and the best
    held-out success so far.
    """

    def __init__(self, sweep: Sweep, log: Callable[[str], None]) -> None:
        self.sweep, self.log = sweep, log
        self.best: tuple[float, str, int] | None = None
        self.horizon = sweep.max_timesteps()

    def _counts(self, trials: list[Any], ending: Any = None, status: str = "") -> str:
        def status_of(t: Any) -> str:
            return status if t is ending else t.status

        running = sum(1 for t in trials if status_of(t) == "RUNNING")
        errors = sum(1 for t in trials if status_of(t) == "ERROR")
        ended = [t for t in trials if status_of(t) == "TERMINATED"]
        stopped = sum(1 for t in ended if _stopped_early(t.last_result, t.config, self.sweep))
        best = (
            "none yet"
            if self.best is None
            else f"{100 * self.best[0]:.1f} % (trial {self.best[1]}, step {self.best[2]})"
        )
        return (
            f"{running} running, {len(ended) - stopped} finished, {stopped} stopped early,"
            f" {errors} failed of {self.sweep.trials}; best so far {best}"
        )

    def on_trial_start(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        params = ", ".join(f"{k}={v!r}" for k, v in self.sweep.settings(trial.config).items())
        self.log(f"[sweep] trial {trial.trial_id} started: {params}")

    def on_trial_result(
        self, iteration: int, trials: list[Any], trial: Any, result: dict[str, Any], **info: Any
    ) -> None:
        value = float(result.get(METRIC, 0.0))
        step = int(result.get("timesteps", 0))
        if self.best is None or value > self.best[0]:
            self.best = (value, trial.trial_id, step)
        self.log(
            f"[sweep] trial {trial.trial_id} step {step}: held-out success"
            f" {100 * value:.1f} % | {self._counts(trials)}"
        )

    def on_trial_complete(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        early = _stopped_early(trial.last_result, trial.config, self.sweep)
        how = "stopped early" if early else "finished"
        self.log(
            f"[sweep] trial {trial.trial_id} {how} | {self._counts(trials, trial, 'TERMINATED')}"
        )

    def on_trial_error(self, iteration: int, trials: list[Any], trial: Any, **info: Any) -> None:
        self.log(
            f"[sweep] trial {trial.trial_id} failed (error in {trial.path}) |"
            f" {self._counts(trials, trial, 'ERROR')}"
        )


def _stopped_early(last: Mapping[str, Any] | None, sample: Mapping[str, Any], sweep: Sweep) -> bool:
    """Whether a trial that ended did so before its training budget (stopped early).

    ``last`` is its last report, ``sample`` its Tune sample.
    """
    if not last:
        return False
    budget = int(sweep.resolved["run"]["total_timesteps"])
    if "run.total_timesteps" in sample:
        budget = int(sweep.settings(sample)["run.total_timesteps"])
    return int(last.get("timesteps", 0)) < budget


def _scheduler(sweep: Sweep, tune: Any) -> Any:
    """The early-stopping scheduler, in environment steps; first rung at one evaluation."""
    from ray.tune.schedulers import ASHAScheduler, MedianStoppingRule

    horizon = sweep.max_timesteps()
    grace = max(1, min(int(sweep.resolved["run"]["eval_every"]), horizon - 1))
    if sweep.scheduler == "asha":
        return ASHAScheduler(
            time_attr="timesteps",
            max_t=max(horizon, grace + 1),
            grace_period=grace,
            reduction_factor=3,
        )
    if sweep.scheduler == "median":
        return MedianStoppingRule(time_attr="timesteps", grace_period=grace)
    return None


def _callback_class(tune: Any) -> type:
    """:class:`_Progress` as a Tune callback (Tune's base class comes with Ray)."""

    class ProgressCallback(_Progress, tune.Callback):
        pass

    return ProgressCallback


def run_sweep(
    sweep: Sweep,
    ray: Any,
    log: Callable[[str], None] = print,
    train_fn: TrainFunction | None = None,
) -> SweepResult:
    """Runs (or resumes) ``sweep`` on the connected Ray; writes its results, best, plots.

    A sweep whose ``--out`` folder holds Tune's state of it is restored: finished trials
    stay as they are, unfinished ones continue from their last checkpoint, and the rest of
    the trials are started. ``train_fn`` replaces the training run of each trial (tests of
    the sweep machinery without the training stack); it must be importable on the workers.

    Ctrl-C (SIGINT) or SIGTERM stops the sweep after Tune saved its state; the result then
    says ``complete = False`` and the same command resumes it.
    """
    # Tune's own console output (a table per step, hints) gives way to the lines of the
    # progress callback; read when the fit starts.
    os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")
    os.environ.setdefault("TUNE_WARN_EXCESSIVE_EXPERIMENT_CHECKPOINT_SYNC_THRESHOLD_S", "0")
    import optuna
    from ray import tune
    from ray.tune.search.optuna import OptunaSearch

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    # A trial resumed from a checkpoint reports again the evaluation it was stopped in.
    warnings.filterwarnings("ignore", "The reported value is ignored", UserWarning)
    cpus = float(ray.cluster_resources().get("CPU", 0))
    if cpus < sweep.cpus_per_trial:
        # Tune would wait for a node large enough for ever.
        raise ConfigError(
            f"--cpus-per-trial = {sweep.cpus_per_trial}; the Ray cluster has {cpus:g} CPUs"
        )
    sweep.out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(sweep.out / REQUEST_FILE, json.dumps(sweep.request(), indent=1))
    trainable = tune.with_resources(
        tune.with_parameters(trial, sweep=sweep, train_fn=train_fn),
        {"cpu": sweep.cpus_per_trial},
    )
    space = {p.key: p.domain(tune) for p in sweep.params}
    progress = _callback_class(tune)(sweep, log)
    if tune.Tuner.can_restore(str(sweep.experiment.resolve())):
        log(f"[sweep] resuming the sweep in {sweep.out}")
        tuner = tune.Tuner.restore(
            str(sweep.experiment.resolve()),
            trainable,
            resume_unfinished=True,
            resume_errored=True,
            param_space=space,
        )
        # Tune restores the callbacks saved with the sweep's first session; this session's
        # progress display replaces them.
        internal = getattr(tuner, "_local_tuner", None)
        if internal is not None:
            internal.get_run_config().callbacks = [progress]
    else:
        tuner = tune.Tuner(
            trainable,
            param_space=space,
            tune_config=tune.TuneConfig(
                metric=METRIC,
                mode="max",
                num_samples=sweep.trials,
                search_alg=OptunaSearch(seed=sweep.seed),
                scheduler=_scheduler(sweep, tune),
                trial_dirname_creator=_trial_folder,
            ),
            run_config=tune.RunConfig(
                name=EXPERIMENT,
                storage_path=str(sweep.out.resolve()),
                verbose=0,
                callbacks=[progress],
                checkpoint_config=tune.CheckpointConfig(num_to_keep=1),
                sync_config=tune.SyncConfig(sync_artifacts=True),
                failure_config=tune.FailureConfig(max_failures=0),
            ),
        )
    terminated = _fit(tuner)
    result = collect(sweep)
    if terminated:
        from trigrasp._interrupt import Terminated

        raise Terminated("terminated by SIGTERM")
    return result


def _trial_folder(t: Any) -> str:
    """A trial's folder name in the experiment: its id alone (the values are in results)."""
    return f"trial_{t.trial_id}"


def _fit(tuner: Any) -> bool:
    """``tuner.fit()``, SIGTERM made Tune's own stop; whether SIGTERM came.

    Tune stops on SIGINT and SIGUSR1 after saving its state; SIGTERM is turned into SIGUSR1
    for the fit, so that it stops the same way. The handlers are put back afterwards.
    """
    main = threading.current_thread() is threading.main_thread()
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
    came: list[int] = []

    def on_term(signum: int, frame: Any) -> None:
        came.append(signum)
        os.kill(os.getpid(), signal.SIGUSR1)

    if main:
        signal.signal(signal.SIGTERM, on_term)
    try:
        tuner.fit()
    finally:
        for s, handler in saved.items():
            if handler is not None:
                signal.signal(s, handler)
    return bool(came)


def collect(sweep: Sweep) -> SweepResult:
    """The sweep's table, best trial and files, from Tune's saved state of its trials."""
    from ray.tune import ExperimentAnalysis

    # A trial not started yet has no results: it is a row of its own, not a warning.
    logging.getLogger("ray.tune.analysis.experiment_analysis").setLevel(logging.ERROR)
    analysis = ExperimentAnalysis(str(sweep.experiment.resolve()))
    frames = analysis.trial_dataframes
    rows: list[dict[str, Any]] = []
    curves: dict[str, list[dict[str, float]]] = {}
    for t in sorted(analysis.trials, key=lambda t: t.trial_id):
        frame = frames.get(t.trial_id, frames.get(t.path))
        reports = [] if frame is None or METRIC not in frame else frame.to_dict("records")
        last = reports[-1] if reports else {}
        best = max((float(r[METRIC]) for r in reports), default=None)
        status = {"TERMINATED": "finished", "ERROR": "failed"}.get(t.status, "unfinished")
        if status == "finished" and _stopped_early(last, t.config, sweep):
            status = "stopped early"
        row: dict[str, Any] = {"trial": t.trial_id, "status": status}
        row.update(sweep.settings(t.config))
        row.update(
            {
                "best_success_rate": best,
                "last_success_rate": float(last[METRIC]) if last else None,
                "timesteps": int(last["timesteps"]) if last else 0,
                "evaluations": len(reports),
                "wall_s": round(float(last["wall_s"]), 2) if last else None,
                "run_dir": str(Path(t.path) / "run"),
            }
        )
        rows.append(row)
        curves[t.trial_id] = [
            {"wall_s": float(r["wall_s"]), METRIC: float(r[METRIC])} for r in reports
        ]
    scored = [r for r in rows if r["best_success_rate"] is not None]
    best_row = (
        max(scored, key=lambda r: (r["best_success_rate"], -(r["wall_s"] or 0.0)))
        if scored
        else None
    )
    complete = len(rows) >= sweep.trials and all(
        r["status"] in ("finished", "stopped early", "failed") for r in rows
    )
    files = write_results(sweep, rows, best_row, curves)
    return SweepResult(rows, best_row, complete, files)


def write_results(
    sweep: Sweep,
    rows: list[dict[str, Any]],
    best: dict[str, Any] | None,
    curves: dict[str, list[dict[str, float]]],
) -> list[Path]:
    """``results.csv``, ``results.json``, ``best.toml`` and the plots, into the sweep folder."""
    import tomli_w

    out = sweep.out
    written = []
    columns = list(rows[0]) if rows else ["trial"]
    with tempfile.NamedTemporaryFile("w", dir=out, delete=False, newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow(
                {k: json.dumps(v) if isinstance(v, list) else v for k, v in row.items()}
            )
    os.replace(f.name, out / "results.csv")
    written.append(out / "results.csv")
    summary = {
        "trials": sweep.trials,
        "metric": f"{METRIC} (held-out, lift-verified; best over a trial's evaluations)",
        "space": [p.as_dict() for p in sweep.params],
        "best": best,
        "rows": rows,
    }
    atomic_write_text(out / "results.json", json.dumps(summary, indent=1))
    written.append(out / "results.json")
    if best is not None:
        layers = merge(sweep.base, *(_layer(p.key, best[p.key]) for p in sweep.params))
        header = (
            f"# The best trial of the sweep in {out}: trial {best['trial']}, held-out success"
            f" {100 * best['best_success_rate']:.1f} %.\n# trigrasp train best.toml\n"
        )
        atomic_write_text(out / "best.toml", header + tomli_w.dumps(layers))
        written.append(out / "best.toml")
    from trigrasp.plots import plot_sweep

    written += plot_sweep(rows, sweep.params, curves, out / "plots")
    return written


def _layer(key: str, value: Any) -> dict[str, Any]:
    from trigrasp.training.config import dotted_layer

    return dotted_layer(key, value)
