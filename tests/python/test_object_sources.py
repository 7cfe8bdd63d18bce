"""A user's own objects: folders of meshes, manifests and object URDFs through the command
line, the evaluation and its report, and the training configuration. The tests write their
own meshes."""

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

import trigrasp
from trigrasp import _native
from trigrasp.cli import main
from trigrasp.config import ConfigError
from trigrasp.env import GraspVectorEnv
from trigrasp.evaluation import evaluate, file_stem, write_examples
from trigrasp.objects import object_entry
from trigrasp.training.config import eval_env, load_config, train_env


def box_obj(path: Path, x: float, y: float, z: float) -> Path:
    """A closed box (edges x, y, z in file units, centred on the origin) as OBJ."""
    hx, hy, hz = x / 2, y / 2, z / 2
    corners = [(sx * hx, sy * hy, sz * hz) for sz in (-1, 1) for sy in (-1, 1) for sx in (-1, 1)]
    quads = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (2, 4, 8, 6), (4, 3, 7, 8), (3, 1, 5, 7)]
    lines = [f"v {a} {b} {c}" for a, b, c in corners] + [
        f"f {a} {b} {c} {d}" for a, b, c, d in quads
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture()
def my_objects(tmp_path, monkeypatch):
    """A folder shaped like a dataset (one folder per object), in millimetres, and a private
    decomposition cache."""
    monkeypatch.setenv("TRIGRASP_CACHE_DIR", str(tmp_path / "cache"))
    root = tmp_path / "my_objects"
    box_obj(root / "block" / "google_16k" / "textured.obj", 60, 50, 40)
    box_obj(root / "block" / "poisson" / "textured.obj", 61, 50, 40)
    # Standing 20 mm x 20 mm: finger A would push it between fingers B and C.
    box_obj(root / "kitchen" / "peg.obj", 20, 20, 80)
    box_obj(root / "kitchen" / "tray.obj", 80, 70, 20)
    return root


def cli(*args: str):
    return CliRunner().invoke(main, list(args))


def test_evaluate_a_folder_of_meshes_end_to_end(my_objects, tmp_path):
    out = tmp_path / "report"
    result = cli(
        "evaluate",
        "scripted",
        "--objects",
        str(my_objects),
        "--object-fit",
        "0.08",
        "--episodes",
        "1",
        "--out",
        str(out),
        "--examples",
        "1",
        "--json",
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.output[result.output.index("{") :])
    rows = {o["object"]: o for o in report["summary"]["objects"]}
    assert list(rows) == ["block", "kitchen/peg", "kitchen/tray"]
    assert all(r["episodes"] == 1 for r in rows.values())
    assert rows["kitchen/peg"]["ungraspable"][0].startswith("too small for the fingers")
    assert rows["block"]["ungraspable"] == [] and rows["kitchen/tray"]["ungraspable"] == []
    # The configuration the evaluation ran on pins every file by its content.
    pinned = report["config"]["objects"]
    assert [p["name"] for p in pinned] == list(rows)
    assert all(p["digest"].startswith("sha256:") and p["fit_extent"] == 0.08 for p in pinned)
    assert pinned[0]["mesh"].endswith("block/google_16k/textured.obj")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["objects"] == pinned
    html = (out / "report.html").read_text()
    assert "kitchen/peg" in html and "ungraspable: too small for the fingers" in html
    # A name with a folder in it becomes a file name without one.
    files = [p.name for p in (out / "episodes").iterdir()]
    assert files and all("/" not in f for f in files)
    # The episode log records the pinned objects: it replays exactly, and refuses a file that
    # changed since, naming it.
    mcap = next((out / "episodes").glob("*.mcap"))
    replayed = cli("replay", str(mcap), "--json")
    assert replayed.exit_code == 0, replayed.output
    assert json.loads(replayed.output)["identical"] is True
    box_obj(my_objects / "block" / "google_16k" / "textured.obj", 60, 50, 41)
    refused = cli("replay", str(mcap))
    assert refused.exit_code == 2 and "textured.obj changed since it was recorded" in refused.output
    box_obj(my_objects / "block" / "google_16k" / "textured.obj", 60, 50, 40)
    text = cli(
        "evaluate", "--objects", str(my_objects), "--object-fit", "0.08", "--episodes", "1"
    ).output
    assert "kitchen/peg" in text and "ungraspable: too small for the fingers" in text


def test_a_rerun_refuses_a_file_that_changed_since_the_evaluation(my_objects):
    peg = my_objects / "kitchen" / "peg.obj"
    result = evaluate("scripted", {"objects": [{"mesh": str(peg), "scale": 0.001}]}, 1, 0)
    box_obj(peg, 21, 20, 80)
    with pytest.raises(trigrasp.ObjectError, match=r"peg\.obj changed since it was recorded"):
        write_examples("scripted", result["config"], result["records"], my_objects.parent, 1)


def test_names_and_paths_mix_and_bad_options_are_refused(my_objects):
    tray = str(my_objects / "kitchen" / "tray.obj")
    shown = cli(
        "evaluate",
        "--objects",
        "cube_40",
        "--objects",
        tray,
        "--object-scale",
        "0.001",
        "--show-config",
    )
    assert shown.exit_code == 0, shown.output
    assert json.loads(shown.output)["objects"] == ["cube_40", {"mesh": tray, "scale": 0.001}]
    both = cli("evaluate", "--objects", tray, "--object-scale", "1", "--object-fit", "0.1")
    assert both.exit_code == 2 and "not both" in both.output
    bad = cli("evaluate", "--objects", "cube_40", "--objects", tray, "--episodes", "1")
    assert bad.exit_code == 2 and "tray.obj" in bad.output and "check the unit scale" in bad.output
    assert object_entry("mug") == "mug"
    assert object_entry(str(my_objects)) == {"dir": str(my_objects)}
    assert object_entry("x/y.urdf", fit_extent=0.1)["urdf"].endswith("x/y.urdf")
    assert file_stem("kitchen/peg") == "kitchen_peg" and file_stem("../..") == "_.."


def test_objects_import_takes_folders_and_says_what_is_ungraspable(my_objects, tmp_path):
    result = cli(
        "objects",
        "import",
        "--objects",
        str(my_objects),
        "--object-scale",
        "0.001",
        "--json",
        "--cache-dir",
        str(tmp_path / "c"),
    )
    assert result.exit_code == 0, result.output
    reports = json.loads(result.output)
    assert [r["object"]["name"] for r in reports] == ["block", "kitchen/peg", "kitchen/tray"]
    assert [r["object"]["graspability"]["graspable"] for r in reports] == [True, False, True]
    assert reports[1]["source"]["digest"].startswith("sha256:")
    text = cli(
        "objects",
        "import",
        "--objects",
        str(my_objects),
        "--object-scale",
        "0.001",
        "--cache-dir",
        str(tmp_path / "c"),
    ).output
    assert (
        "ungraspable: too small for the fingers" in text
        and "3 objects imported, 1 ungraspable" in text
    )
    listing = cli("objects", "list", "--cache-dir", str(tmp_path / "c")).output
    assert "24 objects" in listing and "0 ungraspable" in listing
    refused = cli("objects", "import", "--objects", "mug")
    assert refused.exit_code == 2 and "not a file or folder" in refused.output


def test_an_object_urdf_and_a_manifest_through_the_command_line(my_objects, tmp_path):
    box_obj(tmp_path / "duck" / "meshes" / "duck.obj", 70, 50, 60)
    urdf = tmp_path / "duck" / "duck.urdf"
    urdf.write_text(
        '<robot name="duck"><link name="base"><inertial><mass value="0.2"/>'
        '<inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>'
        '<collision><geometry><mesh filename="meshes/duck.obj" scale="0.001 0.001 0.001"/>'
        "</geometry></collision></link></robot>"
    )
    manifest = tmp_path / "set.toml"
    manifest.write_text(
        '[[objects]]\nurdf = "duck/duck.urdf"\n\n'
        '[[objects]]\nmesh = "my_objects/kitchen/tray.obj"\nscale = 0.001\nname = "tray"\n'
    )
    result = cli("objects", "import", "--objects", str(manifest), "--json")
    assert result.exit_code == 0, result.output
    reports = json.loads(result.output)
    assert [r["object"]["name"] for r in reports] == ["duck", "tray"]
    assert reports[0]["object"]["mass_kg"] == pytest.approx(0.2)
    hostile = tmp_path / "evil.urdf"
    hostile.write_text(urdf.read_text().replace("meshes/duck.obj", "../../etc/passwd"))
    refused = cli("objects", "import", "--objects", str(hostile))
    assert refused.exit_code == 2 and "evil.urdf" in refused.output
    assert "inside its folder" in refused.output


def test_training_configuration_takes_folders_relative_to_the_toml(my_objects, tmp_path):
    run = tmp_path / "run.toml"
    run.write_text(
        '[objects]\ntrain = [{ dir = "my_objects", fit_extent = 0.08 }, "procedural"]\n'
        'eval = ["cube_40"]\n'
    )
    config = load_config(run)
    assert config["objects"]["train"][0] == {"dir": str(my_objects), "fit_extent": 0.08}
    assert train_env(config)["objects"][1] == "procedural"
    assert eval_env(config)["objects"] == ["cube_40"]
    # The training environments draw from the folder; infos name the objects.
    env = GraspVectorEnv(2, train_env(config), threads=1)
    assert env.object_names == ["block", "kitchen/peg", "kitchen/tray", "procedural"]
    _, infos = env.reset(seed=3)
    assert set(infos["object_name"]) <= set(env.object_names)
    env.close()
    # The same file (by content) in both sets is refused, naming it.
    box_obj(tmp_path / "held_out" / "copy_of_tray.obj", 80, 70, 20)
    run.write_text(
        '[objects]\ntrain = [{ dir = "my_objects", fit_extent = 0.08 }]\n'
        'eval = [{ dir = "held_out", fit_extent = 0.08 }]\n'
    )
    with pytest.raises(ConfigError, match=r"copy_of_tray\.obj is in both the training set"):
        load_config(run)
    run.write_text('[objects]\ntrain = [{ dir = "my_objects", fit_extnt = 0.08 }]\n')
    with pytest.raises(ConfigError, match=r"objects\[0\]\.fit_extnt"):
        load_config(run)
    run.write_text("[objects]\ntrain = [3]\n")
    with pytest.raises(ConfigError, match=r"objects.train\[0\] = 3"):
        load_config(run)
    with pytest.raises(trigrasp.TriGraspError, match="objects.eval"):
        _native.check_object_split("[]", '[{"dir": 3}]')


@pytest.mark.torch
def test_training_runs_a_few_steps_on_a_folder(my_objects, tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("stable_baselines3")
    from trigrasp.training import train

    run = tmp_path / "run.toml"
    run.write_text(
        '[objects]\ntrain = [{ dir = "my_objects", fit_extent = 0.08 }]\neval = ["cube_40"]\n'
        f'[run]\nout = "{tmp_path / "out"}"\nnum_envs = 2\ntotal_timesteps = 60\n'
        "eval_every = 60\ncheckpoint_every = 60\neval_episodes = 1\nprogress_bar = false\n"
        "[algorithm]\nnet_arch = [16, 16]\nbatch_size = 16\n"
    )
    state = train(load_config(run), log=lambda *_: None)
    assert state["num_timesteps"] >= 60
