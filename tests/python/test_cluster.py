"""Ray, local by default: no Ray on the core paths, distributed evaluation equal to a local
run bit for bit, the native subset of episodes it is built on."""

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from trigrasp import _native
from trigrasp.cli import main
from trigrasp.cluster import split
from trigrasp.evaluation import run_episodes

REPO = Path(__file__).resolve().parents[2]
ACTOR = str(REPO / "policies" / "td3_grasp" / "actor.npz")
#: Three objects of three episodes (nine), short holds: cheap, and more parts than workers.
CONFIG = {"objects": ["mug", "cube_40", "bottle"], "grasp": {"hold_time": 0.5}}


def _imports_after(code: str) -> set[str]:
    """The top-level modules imported once ``code`` ran in a fresh interpreter."""
    names = "sorted({m.split('.')[0] for m in sys.modules})"
    probe = f"{code}\nimport sys, json\nprint(json.dumps({names}))"
    out = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True
    ).stdout
    return set(json.loads(out.strip().splitlines()[-1]))


def test_help_and_the_core_modules_do_not_import_ray():
    help_run = (
        "from trigrasp.cli import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
        "for command in ('evaluate', 'sweep', 'train'):\n"
        "    try:\n        main([command, '--help'])\n    except SystemExit:\n        pass"
    )
    modules = _imports_after(help_run)
    assert "ray" not in modules and "optuna" not in modules
    core = (
        "import trigrasp, trigrasp.env, trigrasp.evaluation, trigrasp.cluster, trigrasp.sweep,"
        " trigrasp.rllib, trigrasp.training"
    )
    assert "ray" not in _imports_after(core)


_WITHOUT_RAY = (
    "import sys\n"
    "class Block:\n"
    "    def find_spec(self, name, path=None, target=None):\n"
    "        if name.split('.')[0] in ('ray', 'optuna'):\n"
    "            raise ImportError(f'No module named {name!r}')\n"
    "sys.meta_path.insert(0, Block())\n"
    "sys.argv = ['trigrasp'] + sys.argv[1:]\n"
    "from trigrasp.cli import run\n"
    "run()\n"
)


@pytest.mark.parametrize(
    "args",
    [
        ["sweep", "CONFIG", "--space", "SPACE"],
        ["evaluate", "scripted", "--objects", "cube_40", "--episodes", "1", "--workers", "2"],
    ],
    ids=["sweep", "evaluate --workers"],
)
def test_without_the_cluster_extra_the_commands_say_how_to_install_it(tmp_path, args):
    (tmp_path / "CONFIG").write_text("[run]\ntotal_timesteps = 100\n")
    (tmp_path / "SPACE").write_text("[algorithm]\nlearning_rate = { loguniform = [1e-4, 1e-2] }\n")
    out = subprocess.run(
        [sys.executable, "-c", _WITHOUT_RAY, *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(map(os.path.abspath, sys.path[1:]))},
    )
    assert out.returncode == 2, out.stderr
    assert "pip install 'trigrasp[cluster]'" in out.stderr
    assert "Traceback" not in out.stderr


def test_the_native_subset_is_the_whole_evaluations_episodes():
    config = json.dumps(CONFIG)
    whole = _native.evaluate_scripted(config, 3, 40)
    indices = [8, 0, 4, 3]
    part = _native.evaluate_scripted(config, 3, 40, None, indices)
    assert part == [whole[i] for i in indices]
    assert [r["object"] for r in part] == ["bottle", "mug", "cube_40", "cube_40"]
    policy = _native.evaluate_policy(config, ACTOR, 3, 40, None, [7])
    assert policy == [_native.evaluate_policy(config, ACTOR, 3, 40)[7]]
    with pytest.raises(_native.InvalidInputError, match=r"episode index = 9; allowed: 0\.\.9"):
        _native.evaluate_scripted(config, 3, 40, None, [9])


def test_split_deals_every_episode_out_once():
    parts = split(9, 4)
    assert parts == [[0, 4, 8], [1, 5], [2, 6], [3, 7]]
    assert split(2, 8) == [[0], [1]]
    assert split(0, 3) == []


def needs_ray() -> None:
    """Skips without the cluster extra; Ray itself is imported by the session (it reads its
    settings when imported)."""
    if importlib.util.find_spec("ray") is None:
        pytest.skip("needs the cluster extra (Ray)")


def _ray_servers() -> list[int]:
    psutil = pytest.importorskip("psutil")
    return sorted(
        p.pid for p in psutil.process_iter(["name"]) if p.info["name"] in ("gcs_server", "raylet")
    )


@pytest.mark.ray
def test_evaluate_workers_starts_a_local_ray_and_stops_it(monkeypatch):
    """Before the module's own Ray starts: the command's Ray is the only one, and gone after."""
    needs_ray()
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    before = _ray_servers()
    args = ["-m", "trigrasp.cli", "evaluate", "scripted", "--objects", "cube_40", "--json"]
    args += ["--episodes", "2", "--config", json.dumps({"grasp": {"hold_time": 0.5}})]
    shared = subprocess.run(
        [sys.executable, *args, "--workers", "2"], capture_output=True, text=True
    )
    assert shared.returncode == 0, shared.stderr
    local = subprocess.run([sys.executable, *args], capture_output=True, text=True, check=True)
    assert json.loads(shared.stdout)["records"] == json.loads(local.stdout)["records"]
    assert _ray_servers() == before


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray of 2 CPUs for the module's tests, stopped at its end."""
    needs_ray()
    from trigrasp.cluster import ray_session

    with ray_session(None, 2, "the tests") as ray:
        yield ray


@pytest.mark.ray
@pytest.mark.parametrize("policy", ["scripted", ACTOR], ids=["scripted", "native policy"])
def test_distributed_evaluation_equals_the_local_one_bit_for_bit(local_ray, policy):
    from trigrasp.cluster import evaluate_on_workers

    local = run_episodes(policy, CONFIG, 3, 17)
    seen = []
    shared = evaluate_on_workers(
        policy, CONFIG, 3, 17, lambda d, t: seen.append((d, t)), 2, local_ray
    )
    assert json.dumps(shared) == json.dumps(local)
    assert seen[0] == (0, 9) and seen[-1] == (9, 9)


@pytest.mark.ray
def test_the_local_ray_listens_on_the_loopback_interface_only(local_ray):
    assert {n["NodeManagerAddress"] for n in local_ray.nodes()} == {"127.0.0.1"}
    assert local_ray.cluster_resources()["CPU"] == 2


@pytest.mark.ray
def test_evaluate_workers_writes_the_local_report(local_ray, tmp_path):
    args = ["evaluate", ACTOR, "--objects", "mug", "--objects", "cube_40", "--episodes", "2"]
    args += ["--config", json.dumps({"grasp": {"hold_time": 0.5}}), "--examples", "1"]
    local = CliRunner().invoke(main, [*args, "--out", str(tmp_path / "local"), "--json"])
    shared = CliRunner().invoke(
        main, [*args, "--out", str(tmp_path / "shared"), "--json", "--workers", "2"]
    )
    assert local.exit_code == 0 and shared.exit_code == 0, shared.output
    assert json.loads(shared.output) == json.loads(local.output)
    a = json.loads((tmp_path / "local" / "summary.json").read_text())
    b = json.loads((tmp_path / "shared" / "summary.json").read_text())
    assert a["records"] == b["records"]
    assert a["scripted_baseline"] == b["scripted_baseline"] is not None


def test_address_without_workers_is_refused():
    result = CliRunner().invoke(main, ["evaluate", "scripted", "--address", "10.0.0.1:6379"])
    assert result.exit_code == 2
    assert "--address needs --workers" in result.output
