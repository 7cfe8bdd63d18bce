"""The Gymnasium and SB3 interfaces of the native grasping task."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import trigrasp
from trigrasp.env import GraspEnv, GraspVectorEnv, default_config

SMALL = {"objects": ["cube_60", "can"], "max_steps": 12}


def test_single_env_passes_gymnasium_checker():
    env = gym.make("trigrasp/Grasp-v0", config=SMALL)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["object_name"] in ("cube_60", "can")


def test_make_vec_returns_the_native_vector_env():
    envs = gym.make_vec(
        "trigrasp/Grasp-v0", num_envs=3, vectorization_mode="vector_entry_point", config=SMALL
    )
    assert isinstance(envs.unwrapped, GraspVectorEnv)
    obs, infos = envs.reset(seed=5)
    assert obs.shape == (3, 14 + 64) and obs.dtype == np.float32
    assert envs.observation_space.contains(obs)
    assert set(infos["object_name"]) <= {"cube_60", "can"}


def _rollout(envs, seed, steps, rng_seed=0):
    rng = np.random.default_rng(rng_seed)
    obs, _ = envs.reset(seed=seed)
    trace = [obs.copy()]
    for _ in range(steps):
        a = rng.uniform(-1, 1, size=(envs.num_envs, 4)).astype(np.float32)
        obs, r, te, tr, info = envs.step(a)
        trace.append(np.concatenate([obs, r[:, None], te[:, None], tr[:, None]], axis=1))
    return trace


def test_next_step_autoreset_follows_gymnasium():
    envs = GraspVectorEnv(num_envs=2, config={**SMALL, "max_steps": 3})
    envs.reset(seed=0)
    a = np.zeros((2, 4), np.float32)
    for _ in range(3):
        _, _, te, tr, _ = envs.step(a)
    assert (te | tr).all()
    obs, r, te, tr, info = envs.step(a)
    assert info["reset"].all() and not (te | tr).any() and (r == 0).all()
    assert (info["steps"] == 0).all()


def test_last_step_seconds_times_each_environment():
    envs = GraspVectorEnv(num_envs=3, config={**SMALL, "max_steps": 3})
    assert envs.last_step_seconds().tolist() == [0.0, 0.0, 0.0]
    envs.reset(seed=0)
    envs.step(np.zeros((3, 4), np.float32))
    seconds = envs.last_step_seconds()
    assert seconds.shape == (3,) and seconds.dtype == np.float64
    # Each environment's step (IK, motion, observation) takes some time, well under a minute.
    assert ((seconds > 0) & (seconds < 60)).all(), seconds


def test_same_seed_same_episodes_and_independent_of_batch_size():
    a = _rollout(GraspVectorEnv(num_envs=3, config=SMALL), seed=11, steps=15)
    b = _rollout(GraspVectorEnv(num_envs=3, config=SMALL, threads=1), seed=11, steps=15)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    # Environment 0 of a batch of 1 sees the same episodes (its actions are the first row of
    # the same random stream only when the batch is 1 wide, so use zero actions here).
    one = GraspVectorEnv(num_envs=1, config=SMALL)
    three = GraspVectorEnv(num_envs=3, config=SMALL)
    o1, _ = one.reset(seed=21)
    o3, _ = three.reset(seed=21)
    np.testing.assert_array_equal(o1[0], o3[0])
    for _ in range(8):
        o1, r1, *_ = one.step(np.full((1, 4), -0.3, np.float32))
        o3, r3, *_ = three.step(np.full((3, 4), -0.3, np.float32))
        np.testing.assert_array_equal(o1[0], o3[0])
        assert r1[0] == r3[0]


@pytest.mark.parametrize(
    ("action", "needle"),
    [
        (np.array([[0.0, np.nan, 0.0, 0.0], [0, 0, 0, 0]], np.float32), "env[0].action[1]"),
        (np.array([[0.0, 0.0, 0.0, 0.0], [0, 0, 3.0, 0]], np.float32), "env[1].action[2]"),
        (np.zeros((2, 5), np.float32), "actions.shape"),
        (np.array([["a"] * 4] * 2), "actions.dtype"),
    ],
)
def test_bad_actions_are_refused_with_the_field_named(action, needle):
    envs = GraspVectorEnv(num_envs=2, config=SMALL)
    envs.reset(seed=0)
    with pytest.raises(trigrasp.InvalidInputError, match=needle.replace("[", r"\[")):
        envs.step(action)
    # The batch is still usable.
    envs.step(np.zeros((2, 4), np.float32))


def test_bad_configuration_names_the_key():
    with pytest.raises(trigrasp.InvalidInputError, match="max_step"):
        GraspEnv(config={"max_step": 3})
    with pytest.raises(trigrasp.InvalidInputError, match=r"reward\.distance_gain"):
        GraspEnv(config={"reward": {"distance_gain": -2}})
    assert default_config()["reward"]["distance_weight"] == 7.5


def test_domain_randomisation_is_configured_off_and_checked_by_field():
    assert default_config()["randomization"]["move_error_m"] == 0.0
    with pytest.raises(trigrasp.InvalidInputError, match=r"randomization\.pad_friction_scale"):
        GraspEnv(config={"randomization": {"pad_friction_scale": [2.0, 0.5]}})
    env = GraspEnv(config={**SMALL, "randomization": {"move_error_m": 0.005}})
    obs, info = env.reset(seed=4)
    assert info["object_mass_scale"] == info["pad_friction_scale"] == 1.0
    moved, *_ = env.step(np.zeros(4, np.float32))
    # A zero action still moves the tool: the move's error.
    assert np.abs(moved[:3] - obs[:3]).max() > 1e-4
    # The factors drawn are reported by every step of the episode.
    heavy = GraspEnv(config={**SMALL, "randomization": {"object_mass_scale": [1.5, 2.0]}})
    _, info = heavy.reset(seed=4)
    drawn = info["object_mass_scale"]
    assert 1.5 <= drawn <= 2.0 and info["object_friction_scale"] == 1.0
    *_, info = heavy.step(np.zeros(4, np.float32))
    assert info["object_mass_scale"] == drawn


def test_scripted_descent_grasps_and_reports_quality():
    env = GraspEnv(config={"objects": ["cube_60"]})
    obs, _ = env.reset(seed=2)
    for _ in range(40):
        dx, dy = obs[7], obs[8]
        aligned = np.hypot(dx, dy) < 0.01
        a = np.array(
            [np.clip(dx / 0.05, -1, 1), np.clip(dy / 0.05, -1, 1), -1.0 if aligned else 0.0, 0.0],
            np.float32,
        )
        obs, r, te, tr, info = env.step(a)
        if te or tr:
            break
    assert te and info["grasp_attempted"]
    assert info["success"], info
    assert info["lifted"] >= 0.10 and info["contacts"] >= 3
    assert 0.0 < info["quality"] <= 1.0 and info["epsilon"] > 0.0


@pytest.mark.torch
def test_sb3_vecenv_trains_td3_without_subprocesses():
    from stable_baselines3 import TD3
    from stable_baselines3.common.vec_env import VecCheckNan, VecMonitor

    from trigrasp.sb3 import GraspSB3VecEnv

    venv = VecCheckNan(VecMonitor(GraspSB3VecEnv(num_envs=2, config={**SMALL, "max_steps": 5})))
    obs = venv.reset()
    assert obs.shape == (2, 78)
    model = TD3("MlpPolicy", venv, learning_starts=20, train_freq=1, seed=0, verbose=0)
    model.learn(total_timesteps=60)
    # Finished environments report their terminal observation and reset in the same step.
    saw_done = False
    for _ in range(6):
        obs, r, dones, infos = venv.step(np.zeros((2, 4), np.float32))
        for d, info in zip(dones, infos, strict=True):
            if d:
                saw_done = True
                assert info["terminal_observation"].shape == (78,)
    assert saw_done


@pytest.mark.torch
@pytest.mark.parametrize(
    ("arguments", "field"),
    [
        ({"num_envs": -1}, "num_envs = -1"),
        ({"threads": -2}, "threads = -2"),
        ({"seed": -3}, "seed = -3"),
    ],
)
def test_sb3_vecenv_refuses_negative_counts_by_name(arguments: dict, field: str):
    from trigrasp import InvalidInputError
    from trigrasp.sb3 import GraspSB3VecEnv

    with pytest.raises(InvalidInputError, match=field):
        GraspSB3VecEnv(config=SMALL, **arguments)


def test_evaluate_scripted_summary_and_wilson():
    from trigrasp.evaluation import evaluate_scripted, wilson_interval

    lo, hi = wilson_interval(58, 100)
    assert abs(lo - 0.4825) < 1e-3 and abs(hi - 0.6719) < 1e-3
    result = evaluate_scripted({"objects": ["can", "bar"]}, episodes=2, seed=3)
    s = result["summary"]
    assert s["episodes"] == 4 and len(result["records"]) == 4
    assert {o["object"] for o in s["objects"]} == {"can", "bar"}
    assert s["successes"] >= 3


def test_per_step_vision_and_ground_truth_sources():
    for obs_cfg in ({"refresh": "per_step"}, {"object_source": "ground_truth"}):
        env = GraspEnv(config={"objects": ["bottle"], "observation": obs_cfg})
        obs, info = env.reset(seed=4)
        assert info["perception"] in ("ok", "ground_truth")
        for _ in range(3):
            obs, *_, info = env.step(np.array([0.2, 0.0, -0.5, 0.0], np.float32))
        assert np.isfinite(obs).all()
        assert isinstance(info["perception"], str)


def test_recorded_episode_replays_from_the_cli(tmp_path):
    import json
    import subprocess
    import sys

    envs = GraspVectorEnv(num_envs=1, config={"objects": ["can"], "max_steps": 4})
    envs.record(str(tmp_path))
    envs.reset(seed=8)
    for _ in range(4):
        envs.step(np.array([[0.5, -0.5, -0.2, 0.1]], np.float32))
    files = sorted(tmp_path.glob("*.mcap"))
    assert files, "no episode log written"
    cli = [sys.executable, "-c", "from trigrasp.cli import run; run()"]
    out = subprocess.run([*cli, "replay", str(files[0]), "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["identical"] and report["steps"] == 4
    topics = {c["topic"] for c in report["summary"]["channels"]}
    assert {"/tf", "/scene", "/action", "/observation", "/reward"} <= topics
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(files[0].read_bytes()[:200])
    out = subprocess.run([*cli, "replay", str(bad)], capture_output=True, text=True)
    assert out.returncode == 2 and "bad.mcap" in out.stderr


def test_the_grasp_choice_is_one_action_per_episode():
    """Under ``action.kind = "grasp"`` the action is the grasp (four values) and one step runs
    the planner's grasp to the episode's end; zeros are the planner's own grasp."""
    env = gym.make("trigrasp/Grasp-v0", config={**SMALL, "action": {"kind": "grasp"}})
    assert env.action_space.shape == (4,)
    for seed in (1, 2):
        env.reset(seed=seed)
        _, reward, terminated, truncated, info = env.step(np.zeros(4, dtype=np.float32))
        assert terminated or truncated
        assert info["steps"] > 1
    with pytest.raises(ValueError, match="action.grasp_now"):
        bad = {**SMALL, "action": {"kind": "grasp", "grasp_now": True}}
        gym.make("trigrasp/Grasp-v0", config=bad)
