"""Depth camera and perception through the Python bindings."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from trigrasp import InvalidInputError
from trigrasp.cli import main
from trigrasp.perception import DEGENERATE_STATUSES, Perception, depth_image, perceive

D = 1.02


def test_depth_image_is_float32_with_the_table_at_camera_height():
    image = depth_image("cube_60", 0.6, 0.0)
    assert image.shape == (256, 256)
    assert image.dtype == np.float32
    assert abs(float(image[0, 0]) - D) < 1e-5
    assert abs(float(image[128, 128]) - (D - 0.06)) < 1e-5


def test_noise_is_seeded():
    a = depth_image("cube_60", noise_seed=3)
    b = depth_image("cube_60", noise_seed=3)
    np.testing.assert_array_equal(a, b)
    assert np.isnan(a).any()
    assert not np.array_equal(a, depth_image("cube_60", noise_seed=4))


def test_perception_of_a_cylinder():
    p = perceive("cylinder", 0.62, -0.1, 0.3)
    assert isinstance(p, Perception)
    assert p.ok and p.blobs == 1
    assert p.height == pytest.approx(0.10, abs=0.002)
    assert p.position is not None and p.outline is not None
    assert np.hypot(*(p.position - [0.62, -0.1])) < 0.003
    assert p.outline.shape == (32, 2)
    radii = np.hypot(p.outline[:, 0] - 0.62, p.outline[:, 1] + 0.1)
    assert np.all(np.abs(radii - 0.03) < 0.003)


def test_yaw_of_a_bar():
    p = perceive("bar", 0.6, 0.05, 0.4, points=16)
    assert p.ok and p.outline is not None and p.yaw is not None
    assert p.outline.shape == (16, 2)
    assert abs(p.yaw - 0.4) < np.deg2rad(2)


def test_degenerate_scene_is_explicit():
    p = perceive("cube_80", 0.96, 0.0)
    assert p.status == "cut_by_border"
    assert p.status in DEGENERATE_STATUSES
    assert not p.ok


def test_bad_input_is_a_typed_error():
    with pytest.raises(InvalidInputError, match="object"):
        perceive("no_such_object")
    with pytest.raises(InvalidInputError, match="points"):
        perceive("cube_40", points=1)


def test_bench_camera_json():
    result = CliRunner().invoke(main, ["bench", "camera", "--frames", "3", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["width"] == 256 and report["frames"] == 3
    for key in ("render_one_thread_ms", "render_all_cores_ms", "perception_ms"):
        assert report[key] > 0
    text = CliRunner().invoke(main, ["bench", "camera", "--frames", "2"])
    assert text.exit_code == 0 and "one thread / all cores" in text.output


def test_objects_touching_is_a_listed_degeneracy():
    assert "objects_touching" in DEGENERATE_STATUSES
    p = Perception.from_dict({"status": "objects_touching", "blobs": 1, "estimate": None})
    assert not p.ok and p.status in DEGENERATE_STATUSES and p.height is None
