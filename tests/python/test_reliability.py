"""Reliability of the environment API: random call sequences never crash or corrupt
the process, and a soak of random steps stays finite with a bounded fault rate and memory.

The CI soaks are short; the full ones (1,000,000 steps across 16 environments, through the
synchronous batch and through the asynchronous pool) run by hand:
``TRIGRASP_SOAK_STEPS=1000000 .venv/bin/pytest -m slow tests/python/test_reliability.py -s``.
"""

import json
import os
import time

import numpy as np
import psutil
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import trigrasp
from trigrasp.env import GraspVectorEnv
from trigrasp.pool import GraspEnvPool

CONFIG = {"objects": ["can", "cube_40", "procedural"], "max_steps": 6}

call = st.one_of(
    st.tuples(st.just("reset"), st.one_of(st.none(), st.integers(0, 2**32))),
    st.tuples(
        st.just("step"),
        st.lists(
            st.one_of(
                st.floats(-1.0, 1.0, width=32),
                st.sampled_from([np.nan, np.inf, -np.inf, 1.5, -7.0]),
            ),
            min_size=1,
            max_size=6,
        ),
    ),
    st.tuples(st.just("close"), st.none()),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(num_envs=st.integers(1, 3), calls=st.lists(call, min_size=1, max_size=12))
def test_random_call_sequences_never_crash(num_envs, calls):
    envs = GraspVectorEnv(num_envs=num_envs, config=CONFIG)
    reset_done = False
    closed = False
    for name, arg in calls:
        if closed and name != "close":
            # A closed environment refuses every call by name instead of crashing.
            with pytest.raises(trigrasp.TriGraspError, match="closed"):
                if name == "reset":
                    envs.reset(seed=arg)
                else:
                    envs.step(np.zeros((num_envs, 4), dtype=np.float32))
            continue
        if name == "reset":
            obs, _ = envs.reset(seed=arg)
            assert obs.shape == (num_envs, 78) and np.isfinite(obs).all()
            reset_done = True
        elif name == "step":
            row = (arg * 4)[:4] if len(arg) < 4 else arg
            actions = np.tile(np.asarray(row, dtype=np.float32), (num_envs, 1))
            valid = (
                actions.shape[1] == 4
                and np.isfinite(actions).all()
                and (np.abs(actions) <= 1.0).all()
            )
            if not valid:
                with pytest.raises(trigrasp.InvalidInputError):
                    envs.step(actions)
                continue
            if not reset_done:
                # Stepping before the first reset starts the episodes (next-step semantics).
                obs, r, *_ = envs.step(actions)
                reset_done = True
                continue
            obs, r, term, trunc, info = envs.step(actions)
            assert np.isfinite(obs).all() and np.isfinite(r).all()
            assert envs.observation_space.contains(obs)
        else:
            envs.close()
            closed = True


pool_call = st.one_of(
    st.tuples(st.just("reset"), st.one_of(st.none(), st.integers(0, 2**32))),
    st.tuples(
        st.just("send"),
        st.tuples(
            st.lists(st.integers(-1, 3), max_size=4),
            st.sampled_from([0.3, -1.0, np.nan, 2.0]),
        ),
    ),
    st.tuples(st.just("recv"), st.none()),
)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(batch=st.integers(1, 3), calls=st.lists(pool_call, min_size=1, max_size=14))
def test_random_pool_call_sequences_keep_the_pool_consistent(batch, calls):
    """Against a model of which environments are in flight: a refused call changes nothing,
    recv hands back only environments in flight, and dropping a busy pool does not hang."""
    n = 3
    pool = GraspEnvPool(num_envs=n, batch_size=batch, config=CONFIG, threads=2)
    in_flight: set[int] = set()
    for name, arg in calls:
        if name == "reset":
            pool.async_reset(arg)
            in_flight = set(range(n))
        elif name == "send":
            ids, value = arg
            valid = (
                all(0 <= i < n for i in ids)
                and len(set(ids)) == len(ids)
                and not in_flight & set(ids)
                and (not ids or abs(value) <= 1.0)
            )
            actions = np.full((len(ids), 4), value, dtype=np.float32)
            if valid:
                pool.send(actions, np.array(ids, dtype=np.int64))
                in_flight |= set(ids)
            else:
                with pytest.raises(trigrasp.InvalidInputError):
                    pool.send(actions, np.array(ids, dtype=np.int64))
        elif not in_flight:
            with pytest.raises(trigrasp.InvalidInputError, match="0 environments in flight"):
                pool.recv()
        else:
            obs, reward, *_, info = pool.recv()
            ids = set(info["env_id"].tolist())
            assert len(ids) == len(info["env_id"]) == min(batch, len(in_flight))
            assert ids <= in_flight
            assert np.isfinite(obs).all() and np.isfinite(reward).all()
            in_flight -= ids
        assert pool.in_flight() == len(in_flight)


def _soak(steps: int, num_envs: int) -> dict:
    envs = GraspVectorEnv(num_envs=num_envs, config={"objects": [], "max_steps": 30})
    rng = np.random.default_rng(1)
    envs.reset(seed=1)
    proc = psutil.Process()
    faults = episodes = grasps = successes = 0
    rss = []
    rounds = steps // num_envs
    start = time.perf_counter()
    for k in range(rounds):
        a = rng.uniform(-1, 1, size=(num_envs, 4)).astype(np.float32)
        obs, r, term, trunc, info = envs.step(a)
        assert np.isfinite(obs).all() and np.isfinite(r).all()
        faults += int((info["failure"] == "sim_fault").sum())
        episodes += int((term | trunc).sum())
        grasps += int(info["grasp_attempted"].sum())
        successes += int(info["success"].sum())
        if k == rounds // 10 or k == rounds - 1:
            rss.append(proc.memory_info().rss)
    wall = time.perf_counter() - start
    return {
        "steps": rounds * num_envs,
        "num_envs": num_envs,
        "episodes": episodes,
        "grasp_attempts": grasps,
        "successes": successes,
        "sim_faults": faults,
        "fault_rate": faults / (rounds * num_envs),
        "rss_mib_at_10pct": round(rss[0] / 2**20, 1),
        "rss_mib_at_end": round(rss[-1] / 2**20, 1),
        "rss_growth": rss[-1] / rss[0] - 1.0,
        "wall_s": round(wall, 1),
        "steps_per_s": round(rounds * num_envs / wall, 1),
    }


def test_short_soak():
    s = _soak(3_000, 8)
    print(s)
    assert s["fault_rate"] < 1e-3
    assert s["rss_growth"] < 0.10


def _soak_pool(steps: int, num_envs: int) -> dict:
    """The soak through the asynchronous pool: half the environments step while the agent
    acts on the other half."""
    pool = GraspEnvPool(
        num_envs=num_envs, batch_size=num_envs // 2, config={"objects": [], "max_steps": 30}
    )
    rng = np.random.default_rng(1)
    pool.async_reset(1)
    proc = psutil.Process()
    faults = episodes = grasps = rows = 0
    rss = []
    start = time.perf_counter()
    while rows < steps:
        obs, r, term, trunc, info = pool.recv()
        assert np.isfinite(obs).all() and np.isfinite(r).all()
        rows += len(r)
        faults += int((info["failure"] == "sim_fault").sum())
        episodes += int((term | trunc).sum())
        grasps += int(info["grasp_attempted"].sum())
        if not rss and rows >= steps // 10:
            rss.append(proc.memory_info().rss)
        ids = info["env_id"]
        pool.send(rng.uniform(-1, 1, size=(len(ids), 4)).astype(np.float32), ids)
    rss.append(proc.memory_info().rss)
    wall = time.perf_counter() - start
    return {
        "steps": rows,
        "num_envs": num_envs,
        "episodes": episodes,
        "grasp_attempts": grasps,
        "sim_faults": faults,
        "fault_rate": faults / rows,
        "rss_growth": rss[-1] / rss[0] - 1.0,
        "wall_s": round(wall, 1),
        "steps_per_s": round(rows / wall, 1),
    }


def test_short_pool_soak():
    s = _soak_pool(3_000, 8)
    print(s)
    assert s["episodes"] > 0
    assert s["fault_rate"] < 1e-3
    assert s["rss_growth"] < 0.10


@pytest.mark.slow
@pytest.mark.parametrize("soak", [_soak, _soak_pool], ids=["batch", "pool"])
def test_full_soak(soak):
    steps = int(os.environ.get("TRIGRASP_SOAK_STEPS", "1000000"))
    s = soak(steps, 16)
    print(json.dumps(s))
    assert s["fault_rate"] < 1e-4
    assert s["rss_growth"] < 0.05


def test_snapshot_restore_continues_identically():
    """A batch restored from a snapshot (JSON, as checkpoints store it) steps exactly like the
    batch it was taken from; a snapshot of another batch size is refused, naming the field."""
    from trigrasp import _native

    config = '{"objects": ["cube_40", "procedural"], "max_steps": 8}'
    live = _native.GraspBatch(config, 2, 4, "same_step", 1)
    live.reset(4)
    rng = np.random.default_rng(4)
    for _ in range(5):
        live.step(rng.uniform(-1, 1, size=(2, 4)).astype(np.float32))
    snapshot = live.snapshot()
    other = _native.GraspBatch(config, 2, 77, "same_step", 1)
    obs = other.restore(snapshot)
    for _ in range(8):
        a = rng.uniform(-1, 1, size=(2, 4)).astype(np.float32)
        x, y = live.step(a), other.step(a)
        np.testing.assert_array_equal(x[0], y[0])
        np.testing.assert_array_equal(x[1], y[1])
        np.testing.assert_array_equal(x[2] | x[3], y[2] | y[3])
        obs = x[0]
    assert obs.shape == (2, live.observation_dim)
    wrong = _native.GraspBatch(config, 3, 4, "same_step", 1)
    with pytest.raises(trigrasp.InvalidInputError, match="snapshot.envs"):
        wrong.restore(snapshot)
    with pytest.raises(trigrasp.InvalidInputError, match="snapshot"):
        wrong.restore("{not json")
