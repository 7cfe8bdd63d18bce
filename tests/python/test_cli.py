"""The trigrasp command line."""

import json
import subprocess
import sys

import pytest
from click.testing import CliRunner

from trigrasp.cli import main


@pytest.mark.parametrize(
    "args",
    [
        [],
        ["validate"],
        ["validate", "arm"],
        ["bench"],
        ["bench", "ik"],
        ["objects"],
        ["objects", "list"],
        ["objects", "import"],
    ],
)
def test_every_command_has_help(args):
    result = CliRunner().invoke(main, [*args, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage" in result.output


def test_validate_arm_json_report():
    result = CliRunner().invoke(main, ["validate", "arm", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    names = [p["path"] for p in report["paths"]]
    assert names == ["action_space_grid", "planar_circle"]
    for path in report["paths"]:
        assert path["unsolved"] == []
        quantities = {q["name"]: q for q in path["quantities"]}
        assert list(quantities) == [
            "q1",
            "q2",
            "q3",
            "q4",
            "q5",
            "q6",
            "q7",
            "x",
            "y",
            "z",
            "roll",
            "pitch",
            "yaw",
        ]
        assert max(q["rmse"] for q in path["quantities"]) < 1e-9
        assert 0.0 <= path["psi_change_share"] <= 1.0
        assert 0.0 <= path["cs_switch_share"] <= 1.0
        assert path["samples"] > 100


def test_validate_arm_text_and_bad_option():
    runner = CliRunner()
    result = runner.invoke(main, ["validate", "arm", "--policy", "nearest", "--rate", "50"])
    assert result.exit_code == 0, result.output
    assert "planar_circle" in result.output and "RMSE" in result.output
    result = runner.invoke(main, ["validate", "arm", "--rate", "-1"])
    assert result.exit_code == 2
    assert "--rate" in result.output


def test_installed_entry_point_runs():
    exe = [sys.executable, "-m", "trigrasp.cli", "--version"]
    out = subprocess.run(exe, capture_output=True, text=True, check=True)
    assert "trigrasp" in out.stdout


def test_bench_ik_small_json():
    result = CliRunner().invoke(main, ["bench", "ik", "--json", "--poses", "200", "--repeats", "1"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["pose_count"] == 200
    assert report["analytic"]["success_rate"] == 1.0
    for method in ("analytic", "numerical", "numerical_warm_start"):
        assert report[method]["mean_ns_per_pose"] > 0
    assert report["ratio_numerical_over_analytic"] > 0


def test_bench_ik_rejects_bad_counts():
    result = CliRunner().invoke(main, ["bench", "ik", "--poses", "0"])
    assert result.exit_code == 2
    assert "--poses" in result.output


@pytest.mark.parametrize("replay", ["sim-dynamic", "sim-kinematic"])
def test_validate_arm_against_the_simulated_arm(replay):
    result = CliRunner().invoke(main, ["validate", "arm", "--json", "--replay", replay])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    for path in report["paths"]:
        assert "simulated" in path["replay"].lower() or "sim" in path["replay"].lower()
        joints = [q["rmse"] for q in path["quantities"] if q["unit"] == "rad"]
        positions = [q["rmse"] for q in path["quantities"] if q["unit"] == "m"]
        # The thesis's sim-versus-real figures are the bar: 0.003 rad and 0.002 m.
        assert max(joints) <= 0.003
        assert max(positions) <= 0.002
