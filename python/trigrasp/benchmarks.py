"""End-to-end throughput of the grasping environments (``trigrasp bench env``).

Agent steps per second and simulated seconds per wall second of the native batch for several
batch sizes, the one-to-N-thread speed-up, and, as the peer measured in the same run, the
same environments one per subprocess under Gymnasium's ``AsyncVectorEnv``.

The speed-up is measured on two workloads. Random actions rarely trigger a grasp, and a batch
step waits for its one grasping environment (a grasp routine is thousands of physics steps in
one agent step), so threads cannot share that work. The scripted planner's actions grasp
every few steps, as a policy in training does; there the grasps of one batch step spread
over the threads.

Beside each speed-up stands the most that any scheduler could reach on the same work: from
the one-thread run's per-environment step times, a batch step on P threads cannot take less
than its costliest environment nor less than its total over P, so the bound is
``sum(total) / sum(max(costliest, total / P))`` over the steps.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

import numpy as np

from trigrasp import _native
from trigrasp._native import InvalidInputError
from trigrasp.env import GraspEnv, GraspVectorEnv


class SchedulingBound:
    """Accumulates the speed-up bound of the module docs over batch steps."""

    def __init__(self, threads: int) -> None:
        if threads < 1:
            raise InvalidInputError(f"invalid input: threads = {threads}; expected an integer >= 1")
        self.threads = threads
        self.work = 0.0
        self.floor = 0.0

    def add(self, envs: Any) -> None:
        """Adds the last step of ``envs`` (native batches only; others are skipped)."""
        if isinstance(envs, GraspVectorEnv):
            self.add_seconds(envs.last_step_seconds())

    def add_seconds(self, seconds: np.ndarray) -> None:
        """Adds one batch step given each environment's part of it, s."""
        total = float(seconds.sum())
        self.work += total
        self.floor += max(float(seconds.max(initial=0.0)), total / self.threads)

    def speedup(self) -> float:
        """The bound, or 1.0 before any step."""
        return self.work / self.floor if self.floor > 0 else 1.0


def _threads() -> int:
    return os.cpu_count() or 1


def _run(envs: Any, num_envs: int, steps: int, seed: int) -> dict[str, float]:
    """Steps ``envs`` with uniform random actions; returns rates."""
    rng = np.random.default_rng(seed)
    envs.reset(seed=seed)
    actions = rng.uniform(-1, 1, size=(steps, num_envs, 4)).astype(np.float32)
    sim_time = 0.0
    episodes = 0
    grasps = 0
    bound = SchedulingBound(_threads())
    start = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, info = envs.step(actions[k])
        bound.add(envs)
        done = np.asarray(term) | np.asarray(trunc)
        episodes += int(done.sum())
        # sim_time is the episode's running total: count it where episodes end.
        sim_time += float(np.asarray(info["sim_time"])[done].sum())
        grasps += int(np.asarray(info["grasp_attempted"]).sum())
    wall = time.perf_counter() - start
    agent_steps = steps * num_envs
    return {
        "agent_steps": agent_steps,
        "wall_s": wall,
        "steps_per_s": agent_steps / wall,
        "episodes": episodes,
        "grasp_attempts": grasps,
        "sim_s_per_wall_s": sim_time / wall if wall > 0 else 0.0,
        "scheduling_bound": bound.speedup(),
    }


def _run_scripted(
    envs: GraspVectorEnv, num_envs: int, steps: int, seed: int, config_json: str
) -> dict[str, float]:
    """Steps ``envs`` with the scripted planner's actions (native); returns rates."""
    obs, _ = envs.reset(seed=seed)
    episodes = 0
    grasps = 0
    bound = SchedulingBound(_threads())
    start = time.perf_counter()
    for _ in range(steps):
        actions = _native.scripted_actions(config_json, np.asarray(obs, dtype=np.float32))
        obs, _, term, trunc, info = envs.step(actions)
        bound.add(envs)
        episodes += int((np.asarray(term) | np.asarray(trunc)).sum())
        grasps += int(np.asarray(info["grasp_attempted"]).sum())
    wall = time.perf_counter() - start
    return {
        "agent_steps": steps * num_envs,
        "wall_s": wall,
        "steps_per_s": steps * num_envs / wall,
        "episodes": episodes,
        "grasp_attempts": grasps,
        "scheduling_bound": bound.speedup(),
    }


def scripted_scaling(
    num_envs: int = 16,
    steps: int = 30,
    seed: int = 0,
    config: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """One thread against every core on the scripted planner's actions (a grasp-heavy load)."""
    config_json = json.dumps(config or {})
    one = _run_scripted(
        GraspVectorEnv(num_envs=num_envs, config=config, threads=1),
        num_envs,
        steps,
        seed,
        config_json,
    )
    every = _run_scripted(
        GraspVectorEnv(num_envs=num_envs, config=config), num_envs, steps, seed, config_json
    )
    return {
        "num_envs": num_envs,
        "steps_per_env": steps,
        "grasp_attempts": every["grasp_attempts"],
        "one_thread_steps_per_s": one["steps_per_s"],
        "all_threads_steps_per_s": every["steps_per_s"],
        "speedup": every["steps_per_s"] / one["steps_per_s"],
        "threads": _threads(),
        "scheduling_bound": one["scheduling_bound"],
    }


def bench_env(
    batch_sizes: tuple[int, ...] = (1, 4, 16, 64),
    steps: int = 200,
    seed: int = 0,
    config: dict[str, Any] | None = None,
    async_envs: int = 2,
    scripted_envs: int = 16,
    scripted_steps: int = 30,
) -> dict[str, Any]:
    """Measures the native batch, its thread scaling and the ``AsyncVectorEnv`` peer.

    The thread scaling is measured on random actions and (unless ``scripted_steps`` is 0) on
    the scripted planner's actions.
    """
    result: dict[str, Any] = {"cpus": os.cpu_count(), "steps_per_env": steps, "native": []}
    for n in batch_sizes:
        envs = GraspVectorEnv(num_envs=n, config=config)
        row = {"num_envs": n, "threads": 0, **_run(envs, n, steps, seed)}
        result["native"].append(row)
    scaling_n = max(batch_sizes)
    one = _run(GraspVectorEnv(num_envs=scaling_n, config=config, threads=1), scaling_n, steps, seed)
    every = next(r for r in result["native"] if r["num_envs"] == scaling_n)
    result["thread_scaling"] = {
        "num_envs": scaling_n,
        "one_thread_steps_per_s": one["steps_per_s"],
        "all_threads_steps_per_s": every["steps_per_s"],
        "speedup": every["steps_per_s"] / one["steps_per_s"],
        "threads": _threads(),
        "scheduling_bound": one["scheduling_bound"],
    }
    if scripted_steps > 0 and scripted_envs > 0:
        result["scripted_thread_scaling"] = scripted_scaling(
            scripted_envs, scripted_steps, seed, config
        )
    if async_envs > 0:
        from gymnasium.vector import AsyncVectorEnv

        envs = AsyncVectorEnv([lambda: GraspEnv(config=config) for _ in range(async_envs)])
        try:
            peer = _run(envs, async_envs, steps, seed)
        finally:
            envs.close()
        native_same = _run(
            GraspVectorEnv(num_envs=async_envs, config=config), async_envs, steps, seed
        )
        result["async_vector_env"] = {
            "num_envs": async_envs,
            "steps_per_s": peer["steps_per_s"],
            "native_steps_per_s": native_same["steps_per_s"],
            "native_over_async": native_same["steps_per_s"] / peer["steps_per_s"],
        }
    return result
