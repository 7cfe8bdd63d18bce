"""Configuration layering and configuration errors, through the Python API and the real CLI.

Layers merge deeply everywhere (a policy's config.toml, ``--config``, ``--set``, a resumed
run), the resolved configuration is shown (``--show-config``) and stored with results, and
every configuration error names the key path, the value and what is allowed - one line and
exit code 2 on the command line, never a traceback.
"""

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

import trigrasp
from trigrasp import _native
from trigrasp.cli import main
from trigrasp.config import ConfigError, check_values, merge, parse_object, to_json
from trigrasp.env import GraspEnv
from trigrasp.training.config import load_config, load_run_config

BUNDLED = Path(__file__).resolve().parents[2] / "policies" / "td3_grasp"


def cli(*args: str):
    return CliRunner().invoke(main, list(args))


def one_line_error(result, *fragments: str) -> str:
    """The CLI failed as for bad input: exit 2, one ``error:`` or usage line naming it all."""
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(
        result.exception
    )
    for fragment in fragments:
        assert fragment in result.output, result.output
    return result.output


@pytest.fixture
def policy_beside_config(tmp_path: Path) -> Path:
    """The bundled actor with a config.toml whose [env] sets two grasp keys."""
    actor = tmp_path / "policy" / "actor.npz"
    actor.parent.mkdir()
    shutil.copyfile(BUNDLED / "actor.npz", actor)
    (actor.parent / "config.toml").write_text("[env]\ngrasp = { hold_time = 0.5, force = 200 }\n")
    return actor


# --- the one merge --------------------------------------------------------------------------


def test_merge_is_deep_for_tables_and_replaces_lists_and_scalars():
    base = {"grasp": {"hold_time": 0.5, "force": 200}, "objects": ["mug"], "max_steps": 50}
    over = {"grasp": {"speed": 100}, "objects": ["cube_40"], "max_steps": 9}
    merged = merge(base, over, {"grasp": {"force": 100}})
    assert merged == {
        "grasp": {"hold_time": 0.5, "force": 100, "speed": 100},
        "objects": ["cube_40"],
        "max_steps": 9,
    }
    assert base == {"grasp": {"hold_time": 0.5, "force": 200}, "objects": ["mug"], "max_steps": 50}
    assert merge({"grasp": 3}, {"grasp": {"force": 1}}) == {"grasp": {"force": 1}}


# --- evaluate: sidecar config.toml, --config, --show-config, summary.json ------------------


def test_evaluate_merges_the_policy_config_and_config_deeply(policy_beside_config, tmp_path):
    """The issue's reproduction: [env] grasp = {hold_time, force} beside the actor and
    --config '{"grasp": {"speed": 100}}' evaluate with all three; summary.json says so."""
    out = tmp_path / "out"
    args = [
        "evaluate",
        str(policy_beside_config),
        "--config",
        '{"grasp": {"speed": 100}}',
        "--objects",
        "mug",
        "--episodes",
        "1",
        "--no-baseline",
        "--examples",
        "0",
    ]
    r = cli(*args, "--out", str(out), "--json")
    assert r.exit_code == 0, r.output
    summary = json.loads((out / "summary.json").read_text())
    grasp = summary["config"]["grasp"]
    assert (grasp["hold_time"], grasp["force"], grasp["speed"]) == (0.5, 200, 100)
    # The stored configuration is the resolved one: the defaults of the other keys are there.
    defaults = _native.GraspBatch("{}", 1, 0).config
    assert grasp["lift_travel"] == defaults["grasp"]["lift_travel"]
    assert summary["config"]["objects"] == ["mug"]
    assert summary["config"]["physics"] == defaults["physics"]
    # The --json result carries the same resolved configuration.
    printed = json.loads(r.output[r.output.index("{") :])
    assert printed["config"] == summary["config"]


def test_evaluate_show_config_prints_the_resolved_configuration_without_running(
    policy_beside_config, tmp_path
):
    out = tmp_path / "never"
    r = cli(
        "evaluate",
        str(policy_beside_config),
        "--config",
        '{"grasp": {"speed": 100}, "max_steps": 7}',
        "--objects",
        "mug",
        "--out",
        str(out),
        "--show-config",
    )
    assert r.exit_code == 0, r.output
    shown = json.loads(r.output)
    assert shown["grasp"]["hold_time"] == 0.5 and shown["grasp"]["force"] == 200
    assert shown["grasp"]["speed"] == 100 and shown["max_steps"] == 7
    assert shown["objects"] == ["mug"] and "reward" in shown and "physics" in shown
    assert not out.exists()
    scripted = json.loads(cli("evaluate", "--show-config").output)
    assert scripted == _native.GraspBatch("{}", 1, 0).config


def test_the_shown_configuration_evaluates_as_the_layers_it_came_from():
    """What --show-config prints, given back as --config, runs the same episodes."""
    args = ["evaluate", "--objects", "mug", "--episodes", "1", "--json"]
    layered = ["--config", '{"grasp": {"hold_time": 0.5}}']
    shown = cli("evaluate", "--objects", "mug", *layered, "--show-config").output
    first = json.loads(cli(*args, *layered).output)
    again = json.loads(cli(*args, "--config", shown).output)
    assert again["records"] == first["records"] and again["config"] == first["config"]
    assert first["config"] == _native.task_config(json.dumps(json.loads(shown)))


# --- train: --set, a resumed run, --show-config ----------------------------------------------


def test_train_set_merges_tables_deeply_and_show_config_prints_them(tmp_path):
    file = tmp_path / "c.toml"
    file.write_text("[env]\ngrasp = { hold_time = 0.5 }\n")
    r = cli("train", str(file), "--set", "env.grasp={force=200}", "--show-config")
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["env"]["grasp"] == {"hold_time": 0.5, "force": 200}
    r = cli(
        "train", str(file), "--set", "env.grasp.speed=100", "--set", "run.seed=3", "--show-config"
    )
    config = json.loads(r.output)
    assert config["env"]["grasp"] == {"hold_time": 0.5, "speed": 100}
    assert config["run"]["seed"] == 3 and config["run"]["num_envs"] == 4


def test_a_resumed_run_is_the_base_layer_of_its_overrides(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    first = load_config(None, ["env.grasp.hold_time=0.5", "run.total_timesteps=100"])
    (run / "config.json").write_text(json.dumps(first))
    r = cli("train", "--resume", str(run), "--set", "run.total_timesteps=300", "--show-config")
    assert r.exit_code == 0, r.output
    config = json.loads(r.output)
    assert config["run"]["total_timesteps"] == 300
    assert config["env"]["grasp"] == {"hold_time": 0.5}
    # A run configuration written before a key existed gets that key's default.
    older = json.loads(json.dumps(first))
    del older["demos"]["critic_warmup_steps"]
    (run / "config.json").write_text(json.dumps(older))
    assert load_run_config(run)["demos"]["critic_warmup_steps"] == 0


# --- configuration errors name the key path, the value and what is allowed ------------------


def test_non_finite_numbers_are_refused_by_key_path_before_serialising():
    with pytest.raises(ConfigError, match=r"^grasp\.force = nan: expected a finite number$"):
        to_json({"grasp": {"force": math.nan}})
    with pytest.raises(ConfigError, match=r"^scene\.home\[1\] = inf: expected a finite number$"):
        to_json({"scene": {"home": [0.6, math.inf, 0.3]}})
    with pytest.raises(ConfigError, match=r"objects\[0\] = .*object.*expected a number"):
        check_values({"objects": [object()]})
    assert json.loads(to_json({"grasp": {"force": 200}})) == {"grasp": {"force": 200}}
    with pytest.raises(ConfigError, match=r"env\.grasp\.hold_time = nan: expected a finite"):
        load_config(None, ["env.grasp.hold_time=nan"])
    with pytest.raises(ConfigError, match=r"algorithm\.noise_sigma = inf: expected a finite"):
        load_config(None, ["algorithm.noise_sigma=inf"])


def test_config_text_must_be_a_json_object():
    with pytest.raises(ConfigError, match="expected a JSON object, got a list"):
        parse_object("[1, 2]")
    with pytest.raises(ConfigError, match="expected a JSON object, got a number"):
        parse_object("NaN")
    with pytest.raises(ConfigError, match=r"grasp\.force = nan: expected a finite number"):
        parse_object('{"grasp": {"force": NaN}}')
    with pytest.raises(ConfigError, match="not JSON"):
        parse_object("{grasp: 1}")


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"grasp": {"force": -1}}, "grasp.force = -1; allowed: an integer in 0..=255"),
        ({"grasp": {"force": 2.5}}, "grasp.force = 2.5; allowed: an integer in 0..=255"),
        ({"max_steps": "many"}, 'max_steps = "many"; allowed: an integer in 0..=4294967295'),
        ({"grasp": {"mode": "claw"}}, 'grasp.mode = "claw"; allowed: one of Basic, Pinch'),
        ({"grasp": [200]}, "grasp = [200]; allowed: a JSON object, got a list"),
        ({"scene": {"home": [0.6, 0.0]}}, "scene.home = [0.6,0.0]; allowed: a list of 3 items"),
        ({"physics": {"substeps": -4}}, "physics.substeps = -4; allowed: a non-negative integer"),
    ],
)
def test_native_parse_errors_name_the_key_path(config, message):
    with pytest.raises(trigrasp.TriGraspError) as info:
        GraspEnv(config)
    assert message in str(info.value)


def test_native_errors_name_non_finite_numbers_given_as_json_text():
    """JSON text with NaN or Infinity (what json.dumps writes) is named by key path natively."""
    for text, message in [
        ('{"grasp": {"hold_time": 0.5, "force": NaN}}', "grasp.force = NaN; allowed: a finite"),
        ('{"scene": {"home": [0.6, -Infinity, 0.3]}}', "scene.home[1] = -Infinity; allowed"),
    ]:
        with pytest.raises(trigrasp.TriGraspError, match=message.replace("[", r"\[")):
            _native.GraspBatch(text, 1, 0)
    with pytest.raises(trigrasp.TriGraspError, match="friction = NaN; allowed: a finite number"):
        _native.validate_hold('{"friction": NaN}')
    with pytest.raises(trigrasp.TriGraspError, match="vhacd parameter resolution = -1"):
        _native.vhacd_params('{"resolution": -1}')


def test_cli_configuration_errors_are_one_line_with_exit_code_2(tmp_path):
    one_line_error(
        cli("evaluate", "--config", "[1,2]"), "--config", "expected a JSON object, got a list"
    )
    one_line_error(
        cli("evaluate", "--config", "NaN"), "--config", "expected a JSON object, got a number"
    )
    one_line_error(
        cli("evaluate", "--config", '{"grasp": {"force": NaN}}'),
        "grasp.force = nan: expected a finite number",
    )
    one_line_error(
        cli("evaluate", "--config", '{"grasp": {"force": -1}}'),
        "error: ",
        "grasp.force = -1; allowed: an integer in 0..=255",
    )
    one_line_error(cli("evaluate", "--show-config", "--config", '{"grasp": [1]}'), "grasp = [1]")
    one_line_error(
        cli("train", "--set", "env.grasp.hold_time=inf", "--show-config"),
        "env.grasp.hold_time = inf: expected a finite number",
    )
    one_line_error(
        cli("bench", "physics", "--steps", "10", "--physics", '{"friction": NaN}'),
        "friction = NaN; allowed: a finite number",
    )
    bad_sidecar = tmp_path / "p" / "actor.npz"
    bad_sidecar.parent.mkdir()
    shutil.copyfile(BUNDLED / "actor.npz", bad_sidecar)
    (bad_sidecar.parent / "config.toml").write_text("[env]\ngrasp = { force = nan }\n")
    one_line_error(
        cli("evaluate", str(bad_sidecar), "--show-config"),
        "env.grasp.force = nan: expected a finite number",
    )


def test_the_installed_command_shows_no_traceback_for_bad_configuration():
    for config in ("[1,2]", "NaN", '{"grasp": {"force": -1}}', '{"grasp": {"force": NaN}}'):
        out = subprocess.run(
            [sys.executable, "-m", "trigrasp.cli", "evaluate", "--config", config],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode == 2, (config, out.stderr)
        assert "Traceback" not in out.stderr, out.stderr
        lines = [line for line in out.stderr.splitlines() if line.strip()]
        assert lines and ("grasp.force" in lines[-1] or "JSON object" in lines[-1]), out.stderr


# --- bundle on a folder that is not a training run ------------------------------------------


def test_bundle_of_a_folder_that_is_not_a_run_names_what_is_missing_and_writes_nothing(tmp_path):
    not_a_run = tmp_path / "notes"
    not_a_run.mkdir()
    (not_a_run / "config.json").write_text("{}")
    out = tmp_path / "bundle"
    message = one_line_error(
        cli("bundle", str(not_a_run), str(out)),
        "not a training run",
        "state.json",
        "best/actor.npz",
    )
    assert "config.json" not in message.split("no ", 1)[1]
    assert not out.exists()
    one_line_error(cli("bundle", str(not_a_run), str(out), "--show-config"), "state.json")
    assert not out.exists()


def test_bundle_show_config_prints_the_run_s_evaluation_task(tmp_path):
    run = tmp_path / "run"
    (run / "best").mkdir(parents=True)
    shutil.copyfile(BUNDLED / "actor.npz", run / "best" / "actor.npz")
    config = load_config(BUNDLED / "config.toml", ["env.grasp.hold_time=1.5"])
    (run / "config.json").write_text(json.dumps(config))
    state = {"num_timesteps": 10, "wall_s": 1.0, "curve": [], "best": {"success_rate": 0.0}}
    (run / "state.json").write_text(json.dumps(state))
    out = tmp_path / "bundle"
    r = cli("bundle", str(run), str(out), "--show-config")
    assert r.exit_code == 0, r.output
    shown = json.loads(r.output)
    assert shown["grasp"]["hold_time"] == 1.5 and shown["max_steps"] == 50
    assert not out.exists()
    (run / "state.json").write_text("[]")
    one_line_error(cli("bundle", str(run), str(out)), "state.json", "num_timesteps")
    assert not out.exists()


def test_training_refuses_an_action_space_of_its_own():
    """The actor trained under [train_env] is evaluated and exported under [env]: an action
    table in [train_env] is refused, naming it."""
    with pytest.raises(ConfigError, match=r"train_env\.action"):
        load_config(None, ["train_env.action.residual_scale=0.5"], task=False)
    assert load_config(None, ["env.action.residual_scale=0.5"])["env"]["action"] == {
        "residual_scale": 0.5
    }


def test_the_planner_prior_is_checked():
    """``algorithm.planner_prior`` is a TD3 setting in [0, 100]: out of range or on another
    algorithm it is refused, naming the key and the value."""
    assert load_config(None, ["algorithm.planner_prior=0.25"])["algorithm"]["planner_prior"] == 0.25
    with pytest.raises(ConfigError, match=r"algorithm\.planner_prior = -1\.0"):
        load_config(None, ["algorithm.planner_prior=-1.0"], task=False)
    with pytest.raises(ConfigError, match=r"planner_prior = 0\.5 with algorithm\.name = 'sac'"):
        load_config(None, ["algorithm.planner_prior=0.5", "algorithm.name=sac"], task=False)
