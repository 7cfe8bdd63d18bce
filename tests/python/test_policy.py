"""Native policies, the training configuration and the evaluate/train/export commands."""

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from trigrasp import PolicyFileError, _native
from trigrasp.cli import main
from trigrasp.evaluation import evaluate_native, policy_config
from trigrasp.training import ConfigError, load_config, parse_override

BUNDLED = Path(__file__).resolve().parents[2] / "policies" / "td3_grasp"


def _mlp(rng, widths, norm=False):
    arrays = {}
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
        arrays[f"layers.{i}.weight"] = (rng.normal(size=(b, a)) / np.sqrt(a)).astype(np.float32)
        arrays[f"layers.{i}.bias"] = rng.normal(size=b).astype(np.float32) * 0.1
    if norm:
        arrays["obs_mean"] = rng.normal(size=widths[0]).astype(np.float32)
        arrays["obs_scale"] = rng.uniform(0.5, 2, size=widths[0]).astype(np.float32)
        arrays["obs_clip"] = np.array(3.0, dtype=np.float32)
    return arrays


def _reference(arrays, obs):
    x = obs.astype(np.float64)
    if "obs_mean" in arrays:
        x = np.clip((x - arrays["obs_mean"]) * arrays["obs_scale"], -3, 3)
    n = sum(1 for k in arrays if k.endswith(".weight"))
    for i in range(n):
        x = x @ arrays[f"layers.{i}.weight"].T.astype(np.float64) + arrays[f"layers.{i}.bias"]
        x = np.maximum(x, 0) if i < n - 1 else np.tanh(x)
    return x


@pytest.mark.parametrize("compressed", [False, True])
@pytest.mark.parametrize("norm", [False, True])
def test_native_policy_matches_numpy(tmp_path, compressed, norm):
    rng = np.random.default_rng(3)
    arrays = _mlp(rng, [78, 32, 16, 4], norm)
    path = tmp_path / "p.npz"
    (np.savez_compressed if compressed else np.savez)(path, **arrays)
    p = _native.NativePolicy(str(path))
    assert p.widths == [78, 32, 16, 4]
    obs = rng.normal(size=(17, 78)).astype(np.float32)
    np.testing.assert_allclose(p.act(obs), _reference(arrays, obs), atol=2e-6)
    assert p.act(obs[0]).shape == (1, 4)
    with pytest.raises(_native.InvalidInputError):
        p.act(np.zeros((2, 5), np.float32))


def test_hostile_policy_files(tmp_path):
    rng = np.random.default_rng(0)
    arrays = _mlp(rng, [78, 8, 4])
    good = tmp_path / "good.npz"
    np.savez(good, **arrays)
    data = good.read_bytes()
    bad = tmp_path / "bad.npz"
    for n in range(0, len(data), max(1, len(data) // 40)):
        bad.write_bytes(data[:n])
        with pytest.raises(PolicyFileError, match="bad.npz"):
            _native.NativePolicy(str(bad))
    bad.write_bytes(b"not a zip file")
    with pytest.raises(PolicyFileError):
        _native.NativePolicy(str(bad))
    wrong = dict(arrays)
    wrong["layers.1.weight"] = np.zeros((4, 9), np.float32)
    np.savez(bad, **wrong)
    with pytest.raises(PolicyFileError, match="layers.1.weight"):
        _native.NativePolicy(str(bad))
    wrong = {k: v for k, v in arrays.items() if k != "layers.0.bias"}
    np.savez(bad, **wrong)
    with pytest.raises(PolicyFileError, match="layers.0.bias"):
        _native.NativePolicy(str(bad))
    # A pickle inside an npz (object array) is refused, never unpickled.
    np.savez(bad, **arrays, extra=np.array([{"a": 1}], dtype=object))
    with pytest.raises(PolicyFileError, match="extra"):
        _native.NativePolicy(str(bad))


def test_evaluate_native_policy_of_the_wrong_size(tmp_path):
    path = tmp_path / "p.npz"
    np.savez(path, **_mlp(np.random.default_rng(1), [10, 4, 4]))
    with pytest.raises(_native.InvalidInputError, match="perimeter_points"):
        evaluate_native(str(path), {"objects": ["cube_40"]}, 1, 0)


def test_scripted_actions_match_the_planner_shape():
    obs = np.zeros((3, 78), np.float32)
    obs[:, 7] = [0.1, -0.1, 0.0]
    a = _native.scripted_actions("{}", obs)
    assert a.shape == (3, 4)
    assert a[0, 0] > 0 > a[1, 0]


def test_config_validation(tmp_path):
    cfg = load_config(None)
    assert cfg["algorithm"]["batch_size"] == 512
    assert cfg["algorithm"]["net_arch"] == [400, 300]
    assert cfg["objects"]["train"] == ["procedural"]
    with pytest.raises(ConfigError, match="algorithm.batchsize"):
        load_config(None, ["algorithm.batchsize=3"])
    with pytest.raises(ConfigError, match="cube_40"):
        load_config(None, ['objects.train=["cube_40", "procedural"]'])
    with pytest.raises(ConfigError, match="unknown table"):
        load_config(None, ["nope.x=1"])
    with pytest.raises(ConfigError, match="algorithm.name"):
        load_config(None, ["algorithm.name=ppo"])
    with pytest.raises(ConfigError, match="train_env"):
        load_config(None, ["train_env.grasp.hold_tme=0.5"])
    with pytest.raises(ConfigError, match="expected an integer"):
        load_config(None, ["run.num_envs=2.5"])
    f = tmp_path / "c.toml"
    f.write_text("[run]\nseed = 4\n[train_env]\ngrasp = { hold_time = 0.5 }\n")
    cfg = load_config(f, ["run.out=elsewhere"])
    assert cfg["run"]["seed"] == 4 and cfg["run"]["out"] == "elsewhere"
    assert parse_override("a.b=[1, 2]") == (["a", "b"], [1, 2])
    assert parse_override("a.b=word") == (["a", "b"], "word")


def test_train_check_prints_resolved_config():
    r = CliRunner().invoke(main, ["train", "--check", "--set", "run.seed=9"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["run"]["seed"] == 9
    r = CliRunner().invoke(main, ["train", "--check", "--set", "run.sede=9"])
    assert r.exit_code != 0 and "run.sede" in r.output


def test_bundled_policy_config_is_valid():
    cfg = load_config(BUNDLED / "config.toml")
    assert cfg["algorithm"]["name"] == "td3"
    assert cfg["objects"]["eval"] == []


def test_policy_config_takes_the_bundled_task_settings(tmp_path):
    """A policy file's neighbour config.toml supplies its [env] settings, not its object set;
    the command line's overrides and objects win; the scripted planner has no neighbour."""
    actor = str(BUNDLED / "actor.npz")
    assert load_config(BUNDLED / "config.toml")["env"] == {"max_steps": 50}
    assert policy_config(actor, {}) == {"max_steps": 50}
    overrides = {"max_steps": 7, "grasp": {"hold_time": 0.5}}
    merged = policy_config(actor, overrides, ("mug",))
    assert merged == {"max_steps": 7, "grasp": {"hold_time": 0.5}, "objects": ["mug"]}
    assert overrides == {"max_steps": 7, "grasp": {"hold_time": 0.5}}
    assert policy_config("scripted", {}, ("mug", "cube_40")) == {"objects": ["mug", "cube_40"]}
    assert policy_config(str(tmp_path / "alone.npz"), {"max_steps": 9}) == {"max_steps": 9}


def test_evaluate_bundled_policy_writes_report(tmp_path):
    """The main job on a small set: native inference, HTML + JSON, no torch needed."""
    actor = BUNDLED / "actor.npz"
    r = CliRunner().invoke(
        main,
        [
            "evaluate",
            str(actor),
            "--objects",
            "cube_40",
            "--objects",
            "mug",
            "--episodes",
            "1",
            "--out",
            str(tmp_path),
        ],
    )
    assert r.exit_code == 0, r.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["summary"]["episodes"] == 2
    assert summary["scripted_baseline"]["episodes"] == 2
    assert "<table>" in (tmp_path / "report.html").read_text()
    # The bundled policy grasps (checked on objects it got right in its report).
    assert summary["summary"]["successes"] >= 1


def test_bundle_reports_the_test_sets_not_the_selection_set(tmp_path, training_run):
    """A run that chose its best actor on a validation set is bundled with the 24 built-ins
    and the other held-out sets as its test sets; the report names the selection set."""
    run = training_run(tmp_path / "run")
    config = load_config(BUNDLED / "config.toml", ['objects.eval=["irregular_validation"]'])
    (run / "config.json").write_text(json.dumps(config))
    out = tmp_path / "bundle"
    r = CliRunner().invoke(main, ["bundle", str(run), str(out), "--episodes", "1"])
    assert r.exit_code == 0, r.output
    report = json.loads((out / "report.json").read_text())
    assert report["held_out"] == "the 24 built-in objects (none seen in training)"
    assert report["selected_on"] == "irregular_validation"
    assert report["episodes"] == 24 and len(report["per_object"]) == 24
    sets = {e["set"]: e for e in report["other_held_out_sets"]}
    assert sets["held-out irregular meshes"]["episodes"] == 24
    assert sets["held-out procedural family"]["episodes"] == 24
    assert "picked its best actor on irregular_validation" in (out / "report.md").read_text()
