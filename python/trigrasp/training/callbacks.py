"""What a run does while SB3 trains: held-out evaluation, the learning curve, checkpoints.

Every ``run.eval_every`` steps the current actor is exported to ``.npz`` and evaluated
natively on the held-out objects with the strict criterion of ``[env]``; the point goes to
the learning curve (``curve.json``: held-out success against wall-clock seconds since the
run started) and the best actor so far to ``best/``, and to the run's ``on_eval`` hook (a
sweep's trial reports it). Every ``run.checkpoint_every`` steps a checkpoint is written
(:mod:`trigrasp.training.checkpoints`).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from trigrasp import _native
from trigrasp._io import atomic_write_text
from trigrasp.evaluation import summarize
from trigrasp.training.checkpoints import write_checkpoint
from trigrasp.training.config import eval_env
from trigrasp.training.export import export_actor


class HeldOutEval(BaseCallback):
    """Native held-out evaluation, best-model saving, learning curve and checkpoints."""

    model: OffPolicyAlgorithm

    def __init__(
        self,
        run_dir: Path,
        config: dict[str, Any],
        state: dict[str, Any],
        on_eval: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        super().__init__()
        self.run_dir, self.config, self.state = run_dir, config, state
        self.on_eval = on_eval
        self.eval_json = json.dumps(eval_env(config))
        self.t0 = time.monotonic() - state["wall_s"]
        run = config["run"]
        self.next_eval = state.get("next_eval", run["eval_every"])
        self.next_ckpt = state.get("next_ckpt", run["checkpoint_every"])

    def wall(self) -> float:
        """Seconds since the run started (across resumes)."""
        return time.monotonic() - self.t0

    def evaluate_now(self) -> dict[str, Any]:
        """Exports the current actor and evaluates it on the held-out objects."""
        run = self.config["run"]
        path = export_actor(self.model, self.run_dir / "eval_actor.npz")
        t = time.monotonic()
        records = _native.evaluate_policy(
            self.eval_json, str(path), run["eval_episodes"], run["eval_seed"]
        )
        s = summarize(records)
        point = {
            "timesteps": int(self.model.num_timesteps),
            "wall_s": round(self.wall(), 2),
            "eval_s": round(time.monotonic() - t, 2),
            "episodes": s["episodes"],
            "successes": s["successes"],
            "success_rate": s["success_rate"],
            "wilson_95": s["wilson_95"],
            "mean_return": s["return"]["mean"],
            "failures": s["failures"],
            "std_return": s["return"]["std"],
            "mean_length": s["length"]["mean"],
            "std_length": s["length"]["std"],
        }
        self.state["curve"].append(point)
        self.logger.record("eval/success_rate", s["success_rate"])
        self.logger.record("eval/mean_return", s["return"]["mean"])
        self.logger.record("eval/mean_length", s["length"]["mean"])
        if s["success_rate"] > self.state["best"]["success_rate"]:
            self.state["best"] = {k: point[k] for k in ("timesteps", "wall_s", "success_rate")}
            best = self.run_dir / "best"
            best.mkdir(exist_ok=True)
            self.model.save(best / "model.zip")
            export_actor(self.model, best / "actor.npz")
        atomic_write_text(self.run_dir / "curve.json", json.dumps(self.state["curve"], indent=1))
        if self.verbose >= 0:
            lo, hi = s["wilson_95"]
            print(
                f"[eval] step {point['timesteps']} wall {point['wall_s']:.0f} s:"
                f" held-out success {100 * s['success_rate']:.1f} %"
                f" [{100 * lo:.0f}, {100 * hi:.0f}] ({s['successes']}/{s['episodes']})",
                flush=True,
            )
        if self.on_eval is not None:
            self.on_eval(point)
        return point

    def _on_step(self) -> bool:
        n = self.model.num_timesteps
        # The run's clock (set-up included, across resumes) beside SB3's time/time_elapsed,
        # which restarts with every learn call: the wall-clock axis of the training plots.
        self.logger.record("time/run_wall_s", round(self.wall(), 3))
        for info in self.locals.get("infos", []):
            if "terminal_observation" in info:
                self.logger.record_mean("rollout/success_rate", float(info["is_success"]))
        if n >= self.next_eval:
            self.evaluate_now()
            self.next_eval += self.config["run"]["eval_every"]
        return True

    def _on_rollout_start(self) -> None:
        # Here, not in _on_step: mid-step the transition just taken is not in the replay
        # buffer yet and the model's last observation is one step behind the environments.
        n = self.model.num_timesteps
        if n >= self.next_ckpt:
            every = self.config["run"]["checkpoint_every"]
            while self.next_ckpt <= n:
                self.next_ckpt += every
            self.save_checkpoint()

    def save_checkpoint(self) -> Path:
        """Writes a checkpoint of the run's current state."""
        self.state.update(
            num_timesteps=int(self.model.num_timesteps),
            wall_s=self.wall(),
            next_eval=self.next_eval,
            next_ckpt=self.next_ckpt,
        )
        return write_checkpoint(self.run_dir, self.model, self.state)
