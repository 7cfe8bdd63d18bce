"""The training loop (needs the ``train`` extra: torch, Stable-Baselines3, TensorBoard).

One run: scripted-planner demonstrations on the training objects, an optional behaviour-
cloning warm start of the actor and critic warm-up on the demonstrations
(:mod:`trigrasp.training.demos`), then SB3 TD3 / SAC / DDPG (:mod:`trigrasp.training.algorithms`)
on the native batch (:class:`trigrasp.sb3.GraspSB3VecEnv`), evaluated on the held-out objects
and checkpointed as it goes (:mod:`trigrasp.training.callbacks`,
:mod:`trigrasp.training.checkpoints`). At the end the final model and actor, ``state.json``,
the learning curve and the training plots of :mod:`trigrasp.plots` are written.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.logger import configure
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from trigrasp._io import atomic_write_text
from trigrasp.plots import keep_progress_log, plot_curve, plot_training
from trigrasp.sb3 import GraspSB3VecEnv
from trigrasp.training.algorithms import (
    make_model,
    set_actor_learning_rate,
    set_planner_prior,
    zero_actor_output,
)
from trigrasp.training.callbacks import HeldOutEval
from trigrasp.training.checkpoints import latest_checkpoint, restore_checkpoint
from trigrasp.training.config import train_env, zero_action_is_planner
from trigrasp.training.demos import Log, collect_demos, warm_start
from trigrasp.training.export import export_actor
from trigrasp.training.features import observation_normalization


def train(
    config: dict[str, Any],
    resume: Path | None = None,
    log: Log = print,
    on_eval: Callable[[dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Runs (or resumes) a training run; returns the final state (curve, best, counters).

    ``resume`` is a run folder: the run continues from its newest complete checkpoint, or
    starts fresh in it when there is none. ``on_eval`` gets each held-out evaluation's point
    of the learning curve once it is written (``curve.json``).
    """
    run = config["run"]
    run_dir = Path(resume or run["out"])
    run_dir.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    env = GraspSB3VecEnv(
        run["num_envs"], train_env(config), threads=run["threads"], seed=run["seed"]
    )
    checkpoint = latest_checkpoint(run_dir) if resume else None
    if checkpoint is not None:
        model, state = restore_checkpoint(checkpoint, config, env)
        # What the resume layered over the run's configuration holds from here on.
        (run_dir / "config.json").write_text(json.dumps(config, indent=1))
        log(f"resumed from {checkpoint} at step {state['num_timesteps']}")
    else:
        if resume:
            log(f"no complete checkpoint in {run_dir}; starting fresh")
        model, state = start_run(config, env, run_dir, started, log)
    set_actor_learning_rate(model, config["algorithm"]["actor_learning_rate"])
    set_planner_prior(model, config["algorithm"]["planner_prior"])
    open_logs(model, run_dir, resumed=checkpoint is not None)
    callback = HeldOutEval(run_dir, config, state, on_eval)
    if checkpoint is None:
        # The warm-started actor's own point on the curve (step 0).
        callback.init_callback(model)
        callback.evaluate_now()
    learn(model, callback, config, state, reset=checkpoint is None)
    finish(model, callback, run_dir, state, log)
    return state


def start_run(
    config: dict[str, Any],
    env: GraspSB3VecEnv,
    run_dir: Path,
    started: float,
    log: Log = print,
) -> tuple[OffPolicyAlgorithm, dict[str, Any]]:
    """A fresh run: the resolved configuration written, demonstrations, the warm-started model.

    ``started`` is the run's ``time.monotonic()`` start: the returned state's clock counts
    the set-up.
    """
    atomic_write_text(run_dir / "config.json", json.dumps(config, indent=1))
    state: dict[str, Any] = {
        "num_timesteps": 0,
        "wall_s": 0.0,
        "curve": [],
        "best": {"success_rate": -1.0},
    }
    demos = collect_demos(config, log) if config["demos"]["episodes"] > 0 else None
    norm = None
    if demos is not None and config["demos"]["normalize_observations"]:
        norm = observation_normalization(demos)
    model = make_model(config, env, norm)
    if zero_action_is_planner(train_env(config)):
        zero_actor_output(model)
        log("the actor starts at zero output, which is the scripted planner")
    if demos is not None:
        warm_start(model, demos, config, log)
    state["setup_s"] = round(time.monotonic() - started, 2)
    # The learning curve's clock starts with the run, demonstrations and warm start
    # included: "time to 80 %" is the whole cost of a fresh run.
    state["wall_s"] = time.monotonic() - started
    state["curve_includes_setup"] = True
    return model, state


def open_logs(model: OffPolicyAlgorithm, run_dir: Path, resumed: bool) -> None:
    """Points the model's logger at ``run_dir/tb`` (TensorBoard and ``progress.csv``)."""
    if resumed:
        # SB3's CSV logger truncates progress.csv: keep the interrupted run's rows.
        keep_progress_log(run_dir / "tb")
    model.set_logger(configure(str(run_dir / "tb"), ["tensorboard", "csv"]))


def learn(
    model: OffPolicyAlgorithm,
    callback: HeldOutEval,
    config: dict[str, Any],
    state: dict[str, Any],
    reset: bool,
) -> None:
    """SB3's learning up to ``run.total_timesteps`` (``reset``: a fresh run's step counter)."""
    run = config["run"]
    remaining = run["total_timesteps"] - int(state["num_timesteps"])
    if remaining > 0:
        model.learn(
            remaining,
            callback=callback,
            reset_num_timesteps=reset,
            progress_bar=run["progress_bar"],
        )


def finish(
    model: OffPolicyAlgorithm,
    callback: HeldOutEval,
    run_dir: Path,
    state: dict[str, Any],
    log: Log = print,
) -> None:
    """The last evaluation and checkpoint, the final model and actor, ``state.json``, plots."""
    if not state["curve"] or state["curve"][-1]["timesteps"] != model.num_timesteps:
        callback.evaluate_now()
    callback.save_checkpoint()
    model.save(run_dir / "final_model.zip")
    export_actor(model, run_dir / "final_actor.npz")
    state["time_to_80_s"] = next(
        (p["wall_s"] for p in state["curve"] if p["success_rate"] >= 0.8), None
    )
    atomic_write_text(run_dir / "state.json", json.dumps(state, indent=1))
    plot_curve(state["curve"], run_dir / "curve.png")
    for path in plot_training(run_dir):
        log(f"wrote {path}")
