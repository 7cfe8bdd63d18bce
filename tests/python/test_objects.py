"""trigrasp objects: the built-in set and mesh import."""

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

import trigrasp
from trigrasp.cli import main
from trigrasp.objects import import_mesh


def l_shape_obj(path, scale_mm: bool = True) -> None:
    """Write a closed L-shaped prism (60 x 60 x 30 mm) as OBJ."""
    base = [(0, 0), (60, 0), (60, 20), (20, 20), (20, 60), (0, 60)]
    verts = [(x, y, 0) for x, y in base] + [(x, y, 30) for x, y in base]
    faces = ["f 1 6 5 4", "f 1 4 3 2", "f 7 8 9 10", "f 7 10 11 12"]
    faces += [f"f {i + 1} {(i + 1) % 6 + 1} {(i + 1) % 6 + 7} {i + 7}" for i in range(6)]
    lines = [f"v {x} {y} {z}" for x, y, z in verts] + faces
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture()
def cache_dir(tmp_path):
    return str(tmp_path / "cache")


def test_list_builtin_objects(cache_dir):
    result = CliRunner().invoke(main, ["objects", "list", "--json", "--cache-dir", cache_dir])
    assert result.exit_code == 0, result.output
    listing = json.loads(result.output)
    assert len(listing) == 24
    names = [o["name"] for o in listing]
    assert len(set(names)) == 24
    assert all(o["mass_kg"] > 0 and o["pieces"] >= 1 for o in listing)
    assert all(o["grasp_width_m"] <= 0.14 for o in listing)
    assert sum(o["low"] for o in listing) >= 3
    text = CliRunner().invoke(main, ["objects", "list", "--cache-dir", cache_dir])
    assert "24 objects" in text.output


def test_import_decomposes_and_caches(tmp_path, cache_dir):
    mesh = tmp_path / "l_shape.obj"
    l_shape_obj(mesh)
    args = ["objects", "import", str(mesh), "--scale", "0.001", "--resolution", "32"]
    first = CliRunner().invoke(main, [*args, "--json", "--cache-dir", cache_dir])
    assert first.exit_code == 0, first.output
    report = json.loads(first.output)
    assert report["watertight"] is True
    assert report["mesh_volume_m3"] == pytest.approx(60e-6, rel=1e-9)
    assert report["object"]["pieces"] >= 2
    assert report["volume_error"] < 0.1
    assert report["cache"] == "miss"
    assert report["params"]["resolution"] == 32
    second = json.loads(
        CliRunner().invoke(main, [*args, "--json", "--cache-dir", cache_dir]).output
    )
    assert second["cache"] == "hit"
    assert second["object"]["pieces"] == report["object"]["pieces"]


def test_import_errors_name_the_problem(tmp_path, cache_dir):
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    result = CliRunner().invoke(main, ["objects", "import", str(broken), "--cache-dir", cache_dir])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert result.output.startswith("error: ") and "broken.obj" in result.output
    mesh = tmp_path / "l.obj"
    l_shape_obj(mesh)
    result = CliRunner().invoke(main, ["objects", "import", str(mesh), "--material", "unobtainium"])
    assert result.exit_code == 2 and "material" in result.output
    with pytest.raises(trigrasp.ObjectError, match="broken.obj"):
        import_mesh(str(broken), cache_dir=cache_dir)
    with pytest.raises(trigrasp.InvalidInputError, match="material"):
        import_mesh(str(mesh), material="unobtainium")


def test_cli_turns_errors_into_exit_code_2(tmp_path):
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    out = subprocess.run(
        [sys.executable, "-m", "trigrasp.cli", "objects", "import", str(empty)],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert out.stderr.startswith("error:") and "empty.stl" in out.stderr
