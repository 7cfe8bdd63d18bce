"""The asynchronous pool (trigrasp.pool.GraspEnvPool, EnvPool's send / recv model)."""

import math

import numpy as np
import pytest

from trigrasp import InvalidInputError
from trigrasp.env import GraspVectorEnv
from trigrasp.pool import GraspEnvPool

SMALL = {"objects": ["cube_60", "can"], "max_steps": 6}


def test_pool_rows_equal_the_vector_env_given_the_same_actions():
    n, steps, seed = 3, 14, 4
    actions = np.random.default_rng(1).uniform(-1, 1, size=(steps, n, 4)).astype(np.float32)
    envs = GraspVectorEnv(num_envs=n, config=SMALL, seed=seed)
    obs, _ = envs.reset(seed=seed)
    expected = [[(obs[i], 0.0, False, False)] for i in range(n)]
    for k in range(steps):
        obs, reward, term, trunc, _ = envs.step(actions[k])
        for i in range(n):
            expected[i].append((obs[i], reward[i], term[i], trunc[i]))

    pool = GraspEnvPool(num_envs=n, batch_size=2, config=SMALL, seed=seed, threads=2)
    assert (pool.num_envs, pool.batch_size, pool.threads) == (n, 2, 2)
    assert pool.single_observation_space.shape == (14 + 64,)
    got: list[list[tuple]] = [[] for _ in range(n)]
    pool.async_reset(seed)
    resets = 0
    while pool.in_flight() > 0:
        obs, reward, term, trunc, info = pool.recv()
        assert len(info["env_id"]) <= 2 and obs.dtype == np.float32
        assert set(info["object_name"]) <= {"cube_60", "can"}
        resets += int(info["reset"].sum())
        for row, i in enumerate(info["env_id"]):
            got[i].append((obs[row], reward[row], term[row], trunc[row]))
        ids = np.array([i for i in info["env_id"] if len(got[i]) <= steps], dtype=np.int64)
        if len(ids):
            pool.send(actions[[len(got[i]) - 1 for i in ids], ids], ids)
    for i in range(n):
        assert len(got[i]) == steps + 1
        for k, (a, b) in enumerate(zip(got[i], expected[i], strict=True)):
            np.testing.assert_array_equal(a[0], b[0], err_msg=f"env {i} row {k}")
            assert a[1:] == b[1:], (i, k)
    # 14 steps of 6-step episodes: the first resets plus two autoresets per environment.
    assert resets == 3 * n


def test_pool_refuses_bad_calls_and_names_the_field():
    pool = GraspEnvPool(num_envs=2, batch_size=2, config=SMALL, threads=1)
    with pytest.raises(InvalidInputError, match="0 environments in flight"):
        pool.recv()
    zero = np.zeros((1, 4), dtype=np.float32)
    for ids, message in [
        ([2], r"env_ids\[0\] = 2"),
        ([-1], r"env_ids\[0\] = -1"),
        ([0.0], "integer"),
    ]:
        with pytest.raises(InvalidInputError, match=message):
            pool.send(zero, ids)
    with pytest.raises(InvalidInputError, match=r"env_ids\[1\] = 0"):
        pool.send(np.zeros((2, 4)), [0, 0])
    with pytest.raises(InvalidInputError, match="actions.shape"):
        pool.send(np.zeros((2, 4)), [0])
    with pytest.raises(InvalidInputError, match=r"env\[1\]\.action\[2\]"):
        pool.send(np.array([[0, 0, np.nan, 0]]), [1])
    with pytest.raises(InvalidInputError, match="batch_size = 3"):
        GraspEnvPool(num_envs=2, batch_size=3, config=SMALL)
    for kw, message in [
        ({"num_envs": -1}, "num_envs = -1; expected an integer >= 0"),
        ({"seed": -3}, "seed = -3"),
        ({"threads": -1}, "threads = -1"),
        ({"threads": 5000}, r"threads = 5000; allowed: \[0, 1024\]"),
    ]:
        with pytest.raises(InvalidInputError, match=message):
            GraspEnvPool(**{"num_envs": 2, "config": SMALL, **kw})
        with pytest.raises(InvalidInputError, match=message):
            GraspVectorEnv(**{"num_envs": 2, "config": SMALL, **kw})
    assert pool.in_flight() == 0
    pool.send(zero, [1])
    with pytest.raises(InvalidInputError, match="record"):
        pool.record(None)
    # One in flight, batches of two: recv hands back what there is instead of waiting for ever.
    obs, reward, _, _, info = pool.recv()
    assert list(info["env_id"]) == [1] and bool(info["reset"][0]) and reward[0] == 0.0
    assert obs.shape == (1, 14 + 64)
    obs, info = pool.reset(seed=3)
    assert sorted(info["env_id"]) == [0, 1] and info["reset"].all()
    _, _, _, _, info = pool.step(np.zeros((2, 4)), [0, 1])
    assert not info["reset"].any() and (info["step_seconds"] > 0).all()


def test_bench_reports_the_pool_on_the_batch_actions():
    from trigrasp.benchmarks import pool_scaling

    scaling = pool_scaling(num_envs=2, steps=3, config=SMALL, repeats=3, processes=False)
    assert (scaling["num_envs"], scaling["batch_size"], scaling["steps_per_env"]) == (2, 1, 3)
    assert len(scaling["round_speedups"]) == 3 and "two_processes_speedup" not in scaling
    assert scaling["one_thread_steps_per_s"] > 0 and scaling["all_threads_steps_per_s"] > 0
    ratio = scaling["all_threads_steps_per_s"] / scaling["one_thread_steps_per_s"]
    assert abs(scaling["speedup"] - ratio) < 1e-9
    # The two-process figure is a timing, so only its presence and sign are checked here; a
    # loaded machine can put it anywhere.
    both = pool_scaling(num_envs=2, steps=3, config=SMALL, repeats=1)
    assert math.isfinite(both["two_processes_speedup"]) and both["two_processes_speedup"] > 0
    with pytest.raises(InvalidInputError, match="repeats = 0"):
        pool_scaling(num_envs=2, steps=1, config=SMALL, repeats=0)
    with pytest.raises(InvalidInputError, match="steps = 0; expected an integer >= 1"):
        pool_scaling(num_envs=2, steps=0, config=SMALL)
