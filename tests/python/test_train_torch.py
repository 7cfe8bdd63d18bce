"""Training stack checks (torch marker): export parity with SB3, a short training smoke,
atomic checkpoints and resume."""

import json

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("stable_baselines3")

from trigrasp import _native  # noqa: E402
from trigrasp.sb3 import GraspSB3VecEnv  # noqa: E402
from trigrasp.training import load_config  # noqa: E402

pytestmark = pytest.mark.torch


@pytest.mark.parametrize("algo", ["td3", "ddpg", "sac"])
@pytest.mark.parametrize("norm", [False, True])
def test_export_parity_with_sb3_predict(tmp_path, algo, norm):
    from trigrasp.training import export_actor, load_model, make_model

    cfg = load_config(None, [f"algorithm.name={algo}", "algorithm.net_arch=[64, 48]"])
    env = GraspSB3VecEnv(2, {"objects": ["cube_40"]}, threads=1)
    rng = np.random.default_rng(0)
    stats = None
    if norm:
        stats = {
            "mean": rng.normal(size=78).tolist(),
            "scale": rng.uniform(0.5, 3, size=78).tolist(),
        }
    model = make_model(cfg, env, stats)
    # Random weights of a realistic scale so the tanh is not saturated everywhere.
    import torch as th

    with th.no_grad():
        for p in model.policy.actor.parameters():
            p.normal_(0, 0.2)
    model.save(tmp_path / "m.zip")
    loaded = load_model(tmp_path / "m.zip")
    path = export_actor(loaded, tmp_path / "a.npz")
    native = _native.NativePolicy(str(path))
    obs = np.concatenate([env.reset(), rng.normal(0, 0.3, size=(62, 78)).astype(np.float32)])
    expected, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_allclose(native.act(obs), expected, atol=1e-5)
    assert np.abs(expected).max() > 0.05


def test_model_file_naming_a_moved_module_loads(tmp_path, monkeypatch):
    """SB3 pickles the feature extractor class by its import path: a model file that names
    the module the class was defined in before (``trigrasp.train_loop``) loads and exports
    the same actor."""
    import base64
    import sys
    import types
    import zipfile

    from trigrasp.training import actor_arrays, load_model, make_model
    from trigrasp.training.features import NormalizedFlatten

    cfg = load_config(None, ["algorithm.net_arch=[16, 16]"])
    env = GraspSB3VecEnv(1, {"objects": ["cube_40"]}, threads=1)
    model = make_model(cfg, env, {"mean": [0.1] * 78, "scale": [2.0] * 78})
    with monkeypatch.context() as m:
        old = types.ModuleType("trigrasp.train_loop")
        old.NormalizedFlatten = NormalizedFlatten
        m.setitem(sys.modules, "trigrasp.train_loop", old)
        m.setattr(NormalizedFlatten, "__module__", "trigrasp.train_loop")
        model.save(tmp_path / "old.zip")
    assert "trigrasp.train_loop" not in sys.modules
    with zipfile.ZipFile(tmp_path / "old.zip") as z:
        kwargs = json.loads(z.read("data"))["policy_kwargs"][":serialized:"]
    assert b"trigrasp.train_loop" in base64.b64decode(kwargs)
    loaded = load_model(tmp_path / "old.zip")
    assert isinstance(loaded.policy.actor.features_extractor, NormalizedFlatten)
    expected, got = actor_arrays(model), actor_arrays(loaded)
    assert sorted(expected) == sorted(got)
    for key, value in expected.items():
        np.testing.assert_array_equal(got[key], value, err_msg=key)


def test_training_smoke_checkpoint_and_resume(tmp_path):
    from trigrasp.training import latest_checkpoint, train, verify_checkpoint

    out = tmp_path / "run"
    overrides = [
        f"run.out={out}",
        "run.num_envs=2",
        "run.total_timesteps=200",
        "run.eval_every=100",
        "run.checkpoint_every=100",
        "run.eval_episodes=1",
        "run.progress_bar=false",
        "algorithm.net_arch=[32, 32]",
        "algorithm.batch_size=32",
        "demos.episodes=6",
        "demos.bc_epochs=2",
        "demos.critic_warmup_steps=5",
        "run.seed=1",
    ]
    cfg = load_config(None, [*overrides, 'objects.eval=["cube_40", "mug"]'])
    state = train(cfg, log=lambda *_: None)
    assert state["num_timesteps"] >= 200
    assert [p["timesteps"] for p in state["curve"]][:2] == [0, 100]
    assert (out / "best" / "actor.npz").is_file()
    assert json.loads((out / "config.json").read_text())["run"]["total_timesteps"] == 200
    assert (out / "curve.png").is_file()
    assert any((out / "tb").iterdir())
    # Training plots (thesis Figs. 5.14-5.16) from SB3's log and the held-out curve.
    from trigrasp.plots import PLOTS, read_progress

    for name in PLOTS:
        assert (out / name).stat().st_size > 10_000, name
    rows = read_progress(out)
    assert any("rollout/ep_rew_mean" in r and "rollout/ep_len_mean" in r for r in rows)
    assert any("train/critic_loss" in r for r in rows)
    assert all("time/run_wall_s" in r for r in rows)
    assert all({"mean_return", "mean_length", "std_length"} <= set(p) for p in state["curve"])
    ck = latest_checkpoint(out)
    assert ck is not None and verify_checkpoint(ck)
    # A corrupted newest checkpoint is skipped, never loaded.
    (ck / "model.zip").write_bytes(b"half written")
    older = latest_checkpoint(out)
    assert older is not None and older != ck
    # Resume continues from the newest complete checkpoint to a larger budget.
    cfg2 = json.loads((out / "config.json").read_text())
    cfg2["run"]["total_timesteps"] = 300
    state2 = train(cfg2, resume=out, log=lambda *_: None)
    assert state2["num_timesteps"] >= 300
    assert len(state2["curve"]) > 2
    # The interrupted run's log is kept; `trigrasp report` regenerates the plots from both.
    assert (out / "tb" / "progress.1.csv").is_file()
    steps = [r["time/total_timesteps"] for r in read_progress(out)]
    assert steps == sorted(steps) and steps[-1] > 200
    for name in PLOTS:
        (out / name).unlink()
    from click.testing import CliRunner

    from trigrasp.cli import main

    r = CliRunner().invoke(main, ["report", str(out)])
    assert r.exit_code == 0, r.output
    assert all((out / name).is_file() for name in PLOTS)


def test_sb3_adapter_reports_episodes_like_monitor():
    """At an episode's end the adapter's info holds Monitor's "episode" entry: the sum of the
    native rewards and the steps of that environment's episode."""
    env = GraspSB3VecEnv(2, {"objects": ["cube_40"], "max_steps": 5}, threads=1, seed=3)
    env.reset()
    rng = np.random.default_rng(0)
    returns, lengths = np.zeros(2), np.zeros(2, int)
    ended = []
    for _ in range(12):
        _, rewards, dones, infos = env.step(rng.uniform(-1, 1, (2, 4)).astype(np.float32))
        returns += rewards
        lengths += 1
        for i, info in enumerate(infos):
            assert ("episode" in info) == bool(dones[i])
            if dones[i]:
                ep = info["episode"]
                assert ep["l"] == lengths[i] and ep["t"] >= 0
                assert ep["r"] == pytest.approx(returns[i], rel=1e-6)
                ended.append(ep)
                returns[i], lengths[i] = 0.0, 0
    assert len(ended) >= 4
    # Restored mid-episode, an adapter cannot know the return so far: that episode ends
    # without an entry; the next ones match the original adapter's exactly.
    env.step(np.zeros((2, 4), np.float32))
    twin = GraspSB3VecEnv(2, {"objects": ["cube_40"], "max_steps": 5}, threads=1, seed=3)
    twin.restore(env.snapshot())
    seen = [[], []]
    for _ in range(12):
        a = rng.uniform(-1, 1, (2, 4)).astype(np.float32)
        _, _, dones, infos = env.step(a)
        _, _, twin_dones, twin_infos = twin.step(a)
        assert np.array_equal(dones, twin_dones)
        for i in range(2):
            if dones[i]:
                seen[i].append((infos[i]["episode"], twin_infos[i].get("episode")))
    for per_env in seen:
        assert per_env[0][1] is None
        for ep, twin_ep in per_env[1:]:
            assert (ep["r"], ep["l"]) == (twin_ep["r"], twin_ep["l"])


def _train_cmd(out, total: int) -> list[str]:
    import sys
    from pathlib import Path

    exe = Path(sys.executable).with_name("trigrasp")
    settings = [
        f"run.out={out}",
        "run.num_envs=2",
        "run.threads=1",
        f"run.total_timesteps={total}",
        f"run.eval_every={10 * total}",
        "run.checkpoint_every=150",
        "run.eval_episodes=1",
        "run.progress_bar=false",
        "run.seed=5",
        "algorithm.net_arch=[32, 32]",
        "algorithm.batch_size=32",
        "algorithm.learning_starts=60",
        "demos.episodes=0",
        'objects.eval=["cube_40"]',
    ]
    return [str(exe), "train", *(a for s in settings for a in ("--set", s))]


def test_sigkill_resume_continues_exactly(tmp_path):
    """A run killed with SIGKILL mid-training and resumed from its newest checkpoint ends
    with the same actor, bit for bit, as the same run left alone: the checkpoint holds the
    model, optimisers, replay buffer, RNG states, counters and the episodes in flight."""
    import os
    import signal
    import subprocess
    import time

    total = 900
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    reference, killed = tmp_path / "reference", tmp_path / "killed"
    subprocess.run(_train_cmd(reference, total), check=True, env=env, capture_output=True)

    proc = subprocess.Popen(
        _train_cmd(killed, total), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.monotonic() + 600
    try:
        while not list((killed / "checkpoints").glob("step_*")):
            assert proc.poll() is None, proc.stderr.read().decode() if proc.stderr else ""
            assert time.monotonic() < deadline, "no checkpoint within 10 minutes"
            time.sleep(0.02)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not (killed / "final_actor.npz").exists(), "the run finished before the kill"
    resumed = subprocess.run(
        [_train_cmd(killed, total)[0], "train", "--resume", str(killed)],
        check=True,
        env=env,
        capture_output=True,
        text=True,
    )
    assert "resumed from" in resumed.stdout, resumed.stdout
    a = np.load(reference / "final_actor.npz")
    b = np.load(killed / "final_actor.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    ref_state = json.loads((reference / "state.json").read_text())
    res_state = json.loads((killed / "state.json").read_text())
    assert ref_state["num_timesteps"] == res_state["num_timesteps"]


@pytest.mark.parametrize(
    ("algo", "action"),
    [
        ("td3", {"residual_scale": 0.5, "grasp_now": True}),
        ("sac", {"residual_scale": 0.5, "grasp_now": True}),
        ("td3", {"kind": "grasp"}),
    ],
    ids=["residual-td3", "residual-sac", "grasp-choice-td3"],
)
def test_a_run_whose_zero_action_is_the_planner_starts_at_the_planner(tmp_path, algo, action):
    """Under residual actions and the grasp choice the fresh actor outputs zeros: exported
    and evaluated natively, it gives the scripted planner's episodes exactly."""
    from trigrasp.evaluation import evaluate_native, evaluate_scripted
    from trigrasp.training import export_actor, make_model
    from trigrasp.training.algorithms import zero_actor_output
    from trigrasp.training.config import zero_action_is_planner

    task = {"objects": ["cube_40", "can"], "action": action}
    assert zero_action_is_planner(task)
    cfg = load_config(None, [f"algorithm.name={algo}", "algorithm.net_arch=[32, 32]"])
    env = GraspSB3VecEnv(2, task, threads=1)
    model = make_model(cfg, env, None)
    zero_actor_output(model)
    native = _native.NativePolicy(str(export_actor(model, tmp_path / "a.npz")))
    obs = env.reset()
    assert np.all(native.act(obs) == 0.0)
    policy = evaluate_native(str(tmp_path / "a.npz"), task, episodes=2, seed=4)["records"]
    planner = evaluate_scripted(task, episodes=2, seed=4)["records"]
    keys = ("object", "seed", "success", "failure", "length", "episode_return", "lifted")
    assert [{k: r[k] for k in keys} for r in policy] == [{k: r[k] for k in keys} for r in planner]
    assert sum(r["success"] for r in planner) >= 3


def test_the_planner_prior_keeps_the_actor_near_the_planner():
    """On the same transitions, whose reward grows with one action value, TD3's actor goes
    there without the planner prior and stays near zero (the planner) with a strong one."""
    import torch
    from stable_baselines3.common.logger import configure

    from trigrasp.training import make_model
    from trigrasp.training.algorithms import set_planner_prior, zero_actor_output

    task = {"objects": ["cube_40"], "action": {"kind": "grasp"}}
    env = GraspSB3VecEnv(1, task, threads=1)
    dim = env.observation_space.shape[0]
    rng = np.random.default_rng(0)
    observations = rng.normal(0.0, 0.1, size=(256, 1, dim)).astype(np.float32)
    actions = rng.uniform(-1.0, 1.0, size=(256, 1, 4)).astype(np.float32)
    probe = torch.as_tensor(observations[:32, 0])
    reach = {}
    for prior in (0.0, 50.0):
        cfg = load_config(None, ["algorithm.net_arch=[32, 32]", f"algorithm.planner_prior={prior}"])
        model = make_model(cfg, env, None)
        zero_actor_output(model)
        set_planner_prior(model, prior)
        model.set_logger(configure(None, []))
        for o, a in zip(observations, actions, strict=True):
            reward = 5.0 * a[:, 2]
            model.replay_buffer.add(o, o, a, reward, np.array([True]), [{}])
        model.train(gradient_steps=300, batch_size=64)
        with torch.no_grad():
            reach[prior] = float(model.actor(probe)[:, 2].mean())
    assert reach[0.0] > 0.5, reach
    assert abs(reach[50.0]) < 0.35 * reach[0.0], reach
