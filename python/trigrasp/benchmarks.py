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

The asynchronous pool (:class:`trigrasp.pool.GraspEnvPool`) is not held to that bound: it
returns whichever environments are ready, so the others run on while one grasps. Its scaling
is measured on the same random actions as the batch's (environment i gets the batch's
column i), so both do exactly the same work and their rates compare directly. Beside it
stands the speed-up of the same one-thread job run in two processes at once: what the
machine's second core gives at that moment, which no in-process speed-up can beat.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from typing import Any

import numpy as np

from trigrasp import _native
from trigrasp._native import InvalidInputError
from trigrasp.env import GraspEnv, GraspVectorEnv
from trigrasp.pool import GraspEnvPool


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


def _random_actions(steps: int, num_envs: int, seed: int) -> np.ndarray:
    """The random actions of the throughput runs, shape [steps, num_envs, 4].

    The batch's and the pool's runs of one seed share them, so both do the same work.
    """
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, size=(steps, num_envs, 4)).astype(np.float32)


def _run(envs: Any, num_envs: int, steps: int, seed: int) -> dict[str, float]:
    """Steps ``envs`` with uniform random actions; returns rates."""
    envs.reset(seed=seed)
    actions = _random_actions(steps, num_envs, seed)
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


def _run_pool(pool: GraspEnvPool, steps: int, seed: int) -> dict[str, float]:
    """Steps every environment of ``pool`` exactly ``steps`` times; returns rates.

    The actions are the random ones ``_run`` gives a batch of the same size. The reset is not
    timed.
    """
    n = pool.num_envs
    actions = _random_actions(steps, n, seed)
    pool.async_reset(seed)
    while pool.in_flight() > 0:
        pool.recv()
    sent = np.zeros(n, dtype=np.int64)
    rows = episodes = grasps = 0
    sim_time = 0.0
    start = time.perf_counter()
    everyone = np.arange(n)
    pool.send(actions[0], everyone)
    sent[:] = 1
    while pool.in_flight() > 0:
        _, _, term, trunc, info = pool.recv()
        rows += len(term)
        done = term | trunc
        episodes += int(done.sum())
        sim_time += float(info["sim_time"][done].sum())
        grasps += int(info["grasp_attempted"].sum())
        ids = info["env_id"]
        ids = ids[sent[ids] < steps]
        if len(ids):
            pool.send(actions[sent[ids], ids], ids)
            sent[ids] += 1
    wall = time.perf_counter() - start
    return {
        "agent_steps": rows,
        "wall_s": wall,
        "steps_per_s": rows / wall,
        "episodes": episodes,
        "grasp_attempts": grasps,
        "sim_s_per_wall_s": sim_time / wall if wall > 0 else 0.0,
    }


def _solo_pool_job(
    num_envs: int,
    batch: int,
    steps: int,
    seed: int,
    config: dict[str, Any] | None,
    barrier: Any,
    results: Any,
) -> None:
    """A one-thread pool run in its own process, started together with its twin."""
    pool = GraspEnvPool(num_envs, batch, config, seed, threads=1)
    barrier.wait()
    results.put(_run_pool(pool, steps, seed))


def _two_processes(
    num_envs: int, batch: int, steps: int, seed: int, config: dict[str, Any] | None
) -> float:
    """Wall time of the slower of two one-thread pool runs in two processes at once, s."""
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(2)
    results = context.Queue()
    args = (num_envs, batch, steps, seed, config, barrier, results)
    processes = [context.Process(target=_solo_pool_job, args=args) for _ in range(2)]
    for process in processes:
        process.start()
    try:
        walls = [results.get(timeout=3600)["wall_s"] for _ in processes]
    finally:
        for process in processes:
            process.join(timeout=60)
    return max(walls)


def pool_scaling(
    num_envs: int = 64,
    batch_size: int | None = None,
    steps: int = 200,
    seed: int = 0,
    config: dict[str, Any] | None = None,
    repeats: int = 2,
    processes: bool = True,
) -> dict[str, Any]:
    """One worker thread against one per core for the asynchronous pool, random actions.

    ``batch_size`` defaults to half the environments (the other half steps meanwhile). Each
    of the ``repeats`` rounds runs the same work on both pools, in the order 1-all, all-1,
    1-all, ..., so that a drift of the machine's speed cancels; the rates are over all rounds.
    With ``processes``, each round also runs the one-thread job in two processes at once: the
    speed-up two independent processes get is what the machine's second core gives at that
    time, the ceiling of any in-process speed-up.
    """
    for name, value in (("repeats", repeats), ("steps", steps)):
        if value < 1:
            raise InvalidInputError(f"invalid input: {name} = {value}; expected an integer >= 1")
    batch = batch_size or max(1, num_envs // 2)
    pools = {
        "one": GraspEnvPool(num_envs, batch, config, seed, threads=1),
        "all": GraspEnvPool(num_envs, batch, config, seed),
    }
    runs: dict[str, list[dict[str, float]]] = {"one": [], "all": []}
    together: list[float] = []
    for r in range(repeats):
        order = ["one", "all", "two"] if r % 2 == 0 else ["two", "all", "one"]
        for name in order:
            if name == "two":
                if processes:
                    together.append(_two_processes(num_envs, batch, steps, seed, config))
            else:
                runs[name].append(_run_pool(pools[name], steps, seed))

    def rate(name: str) -> float:
        rows = sum(run["agent_steps"] for run in runs[name])
        return rows / sum(run["wall_s"] for run in runs[name])

    result: dict[str, Any] = {
        "num_envs": num_envs,
        "batch_size": batch,
        "steps_per_env": steps,
        "repeats": repeats,
        "grasp_attempts": runs["all"][0]["grasp_attempts"],
        "one_thread_steps_per_s": rate("one"),
        "all_threads_steps_per_s": rate("all"),
        "speedup": rate("all") / rate("one"),
        "round_speedups": [
            a["steps_per_s"] / o["steps_per_s"]
            for o, a in zip(runs["one"], runs["all"], strict=True)
        ],
        "threads": pools["all"].threads,
    }
    if together:
        alone = sum(run["wall_s"] for run in runs["one"])
        result["two_processes_speedup"] = 2.0 * alone / sum(together)
    return result


def bench_env(
    batch_sizes: tuple[int, ...] = (1, 4, 16, 64),
    steps: int = 200,
    seed: int = 0,
    config: dict[str, Any] | None = None,
    async_envs: int = 2,
    scripted_envs: int = 16,
    scripted_steps: int = 30,
    pool: bool = True,
) -> dict[str, Any]:
    """Measures the native batch, its thread scaling and the ``AsyncVectorEnv`` peer.

    The thread scaling is measured on random actions, (unless ``scripted_steps`` is 0) on the
    scripted planner's actions, and (unless ``pool`` is false) for the asynchronous pool on
    the same random actions as the batch.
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
    if pool:
        scaling = pool_scaling(scaling_n, None, steps, seed, config)
        scaling["over_batch"] = scaling["all_threads_steps_per_s"] / every["steps_per_s"]
        result["pool_thread_scaling"] = scaling
    if scripted_steps > 0 and scripted_envs > 0:
        result["scripted_thread_scaling"] = scripted_scaling(
            scripted_envs, scripted_steps, seed, config
        )
    if async_envs > 0:
        from gymnasium.vector import AsyncVectorEnv

        peer_envs = AsyncVectorEnv([lambda: GraspEnv(config=config) for _ in range(async_envs)])
        try:
            peer = _run(peer_envs, async_envs, steps, seed)
        finally:
            peer_envs.close()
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
