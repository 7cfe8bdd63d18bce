"""End-to-end throughput of the grasping environments (``trigrasp bench env``).

Agent steps per second and simulated seconds per wall second of the native batch for several
batch sizes, the one-to-N-thread speed-up, and, as the peer measured in the same run, the
same environments one per subprocess under Gymnasium's ``AsyncVectorEnv``.

The speed-up is measured on two workloads. Random actions rarely trigger a grasp, and a batch
step waits for its one grasping environment (a grasp routine is thousands of physics steps in
one agent step), so threads cannot share that work. The scripted planner's actions grasp
every few steps, as a policy in training does; there the grasps of one batch step spread
over the threads.
"""

from __future__ import annotations

import json
import os
import time
from typing import Any

import numpy as np

from trigrasp import _native
from trigrasp.env import GraspEnv, GraspVectorEnv


def _run(envs: Any, num_envs: int, steps: int, seed: int) -> dict[str, float]:
    """Steps ``envs`` with uniform random actions; returns rates."""
    rng = np.random.default_rng(seed)
    envs.reset(seed=seed)
    actions = rng.uniform(-1, 1, size=(steps, num_envs, 4)).astype(np.float32)
    sim_time = 0.0
    episodes = 0
    grasps = 0
    start = time.perf_counter()
    for k in range(steps):
        _, _, term, trunc, info = envs.step(actions[k])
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
    }


def _run_scripted(
    envs: GraspVectorEnv, num_envs: int, steps: int, seed: int, config_json: str
) -> dict[str, float]:
    """Steps ``envs`` with the scripted planner's actions (native); returns rates."""
    obs, _ = envs.reset(seed=seed)
    episodes = 0
    grasps = 0
    start = time.perf_counter()
    for _ in range(steps):
        actions = _native.scripted_actions(config_json, np.asarray(obs, dtype=np.float32))
        obs, _, term, trunc, info = envs.step(actions)
        episodes += int((np.asarray(term) | np.asarray(trunc)).sum())
        grasps += int(np.asarray(info["grasp_attempted"]).sum())
    wall = time.perf_counter() - start
    return {
        "agent_steps": steps * num_envs,
        "wall_s": wall,
        "steps_per_s": steps * num_envs / wall,
        "episodes": episodes,
        "grasp_attempts": grasps,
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
