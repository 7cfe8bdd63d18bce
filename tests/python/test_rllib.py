"""RLlib: the environment seeded from the runner's worker and vector indices, and a stock
RLlib algorithm (PPO) training on it for a couple of iterations on a local Ray (torch)."""

import importlib.util

import numpy as np
import pytest

from trigrasp.env import GraspEnv
from trigrasp.rllib import ENV_NAME, env_seed, make_env

TASK = {"objects": ["cube_40", "mug"], "grasp": {"hold_time": 0.5}}


class Context(dict):
    """What RLlib's EnvContext adds to the env_config: where the environment runs."""

    def __init__(self, config: dict, worker_index: int, vector_index: int = 0) -> None:
        super().__init__(config)
        self.worker_index, self.vector_index = worker_index, vector_index


def first_observation(env: GraspEnv) -> np.ndarray:
    obs, _ = env.reset()
    env.close()
    return obs


def test_each_runner_and_slot_starts_its_own_stream():
    assert env_seed(7, 2, 3) == 7 + 2000 + 3
    made = [make_env(Context({**TASK, "seed": 7}, w, v)) for w, v in ((1, 0), (1, 0), (2, 0))]
    # The second environment of runner 1's context is its slot 1; runner 2 starts 1000 on.
    expected = [env_seed(7, 1, 0), env_seed(7, 1, 1), env_seed(7, 2, 0)]
    for env, seed in zip(made, expected, strict=True):
        np.testing.assert_array_equal(
            first_observation(env), first_observation(GraspEnv(TASK, seed=seed))
        )
    obs = [first_observation(make_env(Context({**TASK, "seed": 7}, 3, v))) for v in (4, 5)]
    assert not np.array_equal(obs[0], obs[1])


def test_an_explicit_reset_seed_is_honoured():
    env = make_env(Context(TASK, 1))
    a, _ = env.reset(seed=11)
    b, _ = GraspEnv(TASK).reset(seed=11)
    np.testing.assert_array_equal(a, b)


@pytest.mark.torch
def test_ppo_trains_on_the_task_on_a_local_ray():
    pytest.importorskip("torch")
    if importlib.util.find_spec("ray") is None:
        pytest.skip("needs the cluster extra")
    try:
        import ray.rllib.algorithms.ppo  # noqa: F401
    except ImportError as e:
        # RLlib's own dependencies (dm-tree, ...) come with the rllib extra, not the train one.
        pytest.skip(f"needs the rllib extra (pip install '.[rllib]'): {e}")
    from trigrasp.cluster import ray_session
    from trigrasp.rllib import register

    with ray_session(None, 2, "the tests"):
        from ray.rllib.algorithms.ppo import PPOConfig

        name = register()
        assert name == ENV_NAME
        config = (
            PPOConfig()
            .environment(name, env_config={**TASK, "seed": 3})
            .env_runners(num_env_runners=1, num_envs_per_env_runner=2, rollout_fragment_length=16)
            .training(train_batch_size_per_learner=32, minibatch_size=16, num_epochs=1)
            .rl_module(model_config={"fcnet_hiddens": [32, 32]})
            .debugging(seed=3)
        )
        algo = config.build_algo()
        try:
            results = [algo.train() for _ in range(2)]
        finally:
            algo.stop()
    sampled = [r["env_runners"]["num_env_steps_sampled_lifetime"] for r in results]
    assert sampled[0] >= 32 and sampled[1] > sampled[0]
    assert "learners" in results[-1]
