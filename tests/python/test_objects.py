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


def cube_faces_obj(path, flip_top: bool = False, duplicate: bool = False) -> None:
    """Write a 40 mm cube with every face given its own corners (24 vertices, as exporters
    that split vertices by normal write it), optionally the top wound the wrong way and one
    side twice."""
    s = 0.04
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [1, 3, 7, 5], [3, 2, 6, 7], [2, 0, 4, 6]]
    lines, faces = [], []
    for q, quad in enumerate(quads):
        for c in quad:
            lines.append(f"v {(c & 1) * s} {((c >> 1) & 1) * s} {(c >> 2) * s}")
        b = 4 * q + 1
        tris = [(b, b + 1, b + 2), (b, b + 2, b + 3)]
        if flip_top and q == 1:
            tris = [(a, c, b_) for a, b_, c in tris]
        faces += [f"f {a} {b_} {c}" for a, b_, c in tris]
        if duplicate and q == 2:
            faces.append(faces[-2])
    path.write_text("\n".join(lines + faces) + "\n")


def test_import_repairs_and_counts_every_repair(tmp_path, cache_dir):
    mesh = tmp_path / "split_cube.obj"
    cube_faces_obj(mesh, flip_top=True, duplicate=True)
    result = CliRunner().invoke(
        main, ["objects", "import", str(mesh), "--json", "--cache-dir", cache_dir]
    )
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["watertight"] is True
    repair = report["repair"]
    assert repair["repaired"] is True
    assert (repair["welded_vertices"], repair["dropped_duplicate"], repair["flipped"]) == (16, 1, 2)
    assert report["repairs"] == [
        "welded 16 vertices",
        "dropped 1 duplicate triangle",
        "flipped 2 triangles",
    ]
    assert report["mesh_volume_m3"] == pytest.approx(6.4e-5, rel=1e-9)
    assert report["fallback"] is None
    assert report["budget"] == {"max_seconds": 120.0, "max_memory_mb": 1024.0}
    text = CliRunner().invoke(main, ["objects", "import", str(mesh), "--cache-dir", cache_dir])
    assert text.exit_code == 0, text.output
    assert (
        "  repaired: welded 16 vertices, dropped 1 duplicate triangle, flipped 2 triangles"
        in text.output
    )


def test_no_repair_refuses_what_the_repair_mends(tmp_path, cache_dir):
    mesh = tmp_path / "flipped.obj"
    cube_faces_obj(mesh, duplicate=True)
    result = CliRunner().invoke(
        main, ["objects", "import", str(mesh), "--no-repair", "--cache-dir", cache_dir]
    )
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "flipped.obj" in result.output and "non-manifold" in result.output
    with pytest.raises(trigrasp.ObjectError, match="non-manifold"):
        import_mesh(str(mesh), repair=False, cache_dir=cache_dir)
    # A clean mesh imports the same either way, and says the repair was off.
    clean = tmp_path / "l.obj"
    l_shape_obj(clean)
    off = import_mesh(str(clean), scale=0.001, repair=False, cache_dir=cache_dir)
    assert off["repair"]["repaired"] is False and off["repairs"] == []
    text = CliRunner().invoke(
        main,
        [
            "objects",
            "import",
            str(clean),
            "--scale",
            "0.001",
            "--no-repair",
            "--cache-dir",
            cache_dir,
        ],
    )
    assert "  repair: off" in text.output


def test_budget_options_plan_a_cheaper_decomposition_and_say_so(tmp_path, cache_dir):
    mesh = tmp_path / "l_shape.obj"
    l_shape_obj(mesh)
    args = ["objects", "import", str(mesh), "--scale", "0.001", "--resolution", "256"]
    args += ["--max-memory-mb", "16", "--cache-dir", cache_dir]
    result = CliRunner().invoke(main, [*args, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    fallback = report["fallback"]
    assert fallback["planned"] is True and fallback["kind"] == "coarser_voxels"
    assert fallback["note"].startswith("V-HACD at resolution 256 with exact hulls was estimated")
    assert "above the 16 MB budget" in fallback["note"]
    assert report["budget"]["max_memory_mb"] == 16.0
    text = CliRunner().invoke(main, args)
    assert f"  fallback: {fallback['note']}" in text.output
    bad = CliRunner().invoke(main, [*args[:4], "--max-memory-mb", "8"])
    assert bad.exit_code == 2 and "max-memory-mb" in bad.output
    with pytest.raises(trigrasp.InvalidInputError, match="max_seconds"):
        import_mesh(str(mesh), scale=0.001, max_seconds=-1.0, cache_dir=cache_dir)


def test_ply_files_import_like_obj(tmp_path, cache_dir):
    s = 0.04
    header = [
        "ply",
        "format ascii 1.0",
        "element vertex 8",
        "property float x",
        "property float y",
        "property float z",
        "property uchar red",
        "element face 6",
        "property list uchar int vertex_indices",
        "end_header",
    ]
    verts = [f"{(i & 1) * s} {((i >> 1) & 1) * s} {(i >> 2) * s} 200" for i in range(8)]
    quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [1, 3, 7, 5], [3, 2, 6, 7], [2, 0, 4, 6]]
    faces = ["4 " + " ".join(map(str, q)) for q in quads]
    mesh = tmp_path / "cube.ply"
    mesh.write_text("\n".join(header + verts + faces) + "\n")
    report = import_mesh(str(mesh), cache_dir=cache_dir)
    assert report["watertight"] is True and report["triangles"] == 12
    assert report["mesh_volume_m3"] == pytest.approx(6.4e-5, rel=1e-6)
    flat = tmp_path / "sheet.ply"
    flat.write_text(
        "\n".join(header[:3] + header[3:6] + ["element face 1", header[8], "end_header"]).replace(
            "element vertex 8", "element vertex 3"
        )
        + "\n0 0 0\n0.1 0 0\n0 0.1 0\n3 0 1 2\n"
    )
    with pytest.raises(trigrasp.ObjectError, match=r"sheet\.ply: the surface is flat"):
        import_mesh(str(flat), cache_dir=cache_dir)


def triangle_soup_obj(path, triangles: int, seed: int = 1) -> None:
    """Write large triangles with random corners in a 0.1 m box (costly for exact hulls)."""
    import random

    rng = random.Random(seed)
    lines = [
        f"v {rng.random() * 0.1} {rng.random() * 0.1} {rng.random() * 0.1}"
        for _ in range(3 * triangles)
    ]
    lines += [f"f {3 * i + 1} {3 * i + 2} {3 * i + 3}" for i in range(triangles)]
    path.write_text("\n".join(lines) + "\n")


def test_ctrl_c_stops_a_long_decomposition(tmp_path):
    import signal
    import time
    from pathlib import Path

    soup = tmp_path / "soup.obj"
    triangle_soup_obj(soup, 1000)
    trigrasp_exe = str(Path(sys.executable).with_name("trigrasp"))
    args = [trigrasp_exe, "objects", "import", str(soup), "--cache-dir", str(tmp_path / "c")]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3.0)
    assert proc.poll() is None, f"ended before the signal: {proc.communicate()}"
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail("objects import ignored SIGINT for 30 s")
    seconds = time.monotonic() - sent
    assert proc.returncode == 130, err
    assert seconds < 3.0, f"took {seconds:.2f} s after SIGINT"
    assert "Traceback" not in err, err
    assert not list((tmp_path / "c").glob("*.json")), "nothing cached from a cancelled run"
