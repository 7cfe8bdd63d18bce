"""The trigrasp command line."""

import json
import subprocess
import sys

import click
import numpy as np
import pytest
from click.testing import CliRunner

from trigrasp.cli import main


def all_command_paths(group: click.Group, prefix: tuple[str, ...] = ()) -> list[list[str]]:
    """Every command and group below ``group``, as argument lists."""
    paths = [list(prefix)]
    for name, command in group.commands.items():
        if isinstance(command, click.Group):
            paths += all_command_paths(command, (*prefix, name))
        else:
            paths.append([*prefix, name])
    return paths


COMMANDS = all_command_paths(main)


def test_the_command_tree_is_complete():
    names = {" ".join(p) for p in COMMANDS}
    expected = {"validate arm", "validate gripper", "validate hold", "bench ik", "bench physics"}
    assert expected | {"objects list", "objects import"} <= names


@pytest.mark.parametrize("args", COMMANDS, ids=lambda a: " ".join(a) or "trigrasp")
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


def test_validate_gripper_empty_close_follows_the_reference():
    result = CliRunner().invoke(main, ["validate", "gripper", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert len(report["rmse_deg"]) == 3
    assert max(report["rmse_deg"]) <= 3.0
    cases = {c["case"]: c for c in report["closings"]}
    assert len(cases) == 3
    assert all(c["contacts_at_end"] >= 3 for c in cases.values())
    assert report["closing_time"] > 0


def test_bench_physics_reports_both_arm_modes():
    result = CliRunner().invoke(main, ["bench", "physics", "--json", "--steps", "200"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert [m["mode"] for m in report["modes"]] == ["dynamic", "kinematic"]
    assert all(m["us_per_step"] > 0 and m["real_time_factor"] > 0 for m in report["modes"])
    attempts = {a["mode"]: a for a in report["grasp_attempt"]}
    assert set(attempts) == {"dynamic", "kinematic"}
    kinematic = attempts["kinematic"]
    assert kinematic["success"] and kinematic["seconds"] > 0
    assert kinematic["physics_steps"] < kinematic["script_steps"]
    assert report["scripted"]["episodes"] == 24
    assert report["grasp_attempts_per_second"] == report["scripted"]["grasp_attempts_per_second"]
    assert report["grasp_attempts_per_second"] > 0


def test_physics_overrides_are_used_and_bad_ones_named():
    args = ["bench", "physics", "--json", "--steps", "200", "--physics", '{"substeps": 2}']
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert json.loads(result.output)["substeps"] == 2
    for command in (["validate", "hold"], ["bench", "physics", "--steps", "200"]):
        unknown = CliRunner().invoke(main, [*command, "--physics", '{"substep": 4}'])
        assert unknown.exit_code == 2
        assert "substep" in unknown.output and "physics" in unknown.output
        out_of_range = CliRunner().invoke(main, [*command, "--physics", '{"substeps": 0}'])
        assert out_of_range.exit_code == 2
        message = out_of_range.output
        assert "substeps" in message and "0" in message and "64" in message, message
        not_json = CliRunner().invoke(main, [*command, "--physics", "substeps=4"])
        assert not_json.exit_code == 2 and "physics" in not_json.output


def test_bench_env_measures_scaling_on_random_and_scripted_actions():
    args = ["bench", "env", "--batch-sizes", "2", "--steps", "3", "--async-envs", "0"]
    args += ["--scripted-envs", "2", "--scripted-steps", "14"]
    result = CliRunner().invoke(main, [*args, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert report["thread_scaling"]["num_envs"] == 2
    s = report["scripted_thread_scaling"]
    assert (s["num_envs"], s["steps_per_env"]) == (2, 14)
    # The scripted planner reaches its object and grasps within 14 steps.
    assert s["grasp_attempts"] >= 1, s
    assert s["one_thread_steps_per_s"] > 0 and s["all_threads_steps_per_s"] > 0
    assert abs(s["speedup"] - s["all_threads_steps_per_s"] / s["one_thread_steps_per_s"]) < 1e-9
    for scaling in (report["thread_scaling"], s):
        assert 1.0 <= scaling["scheduling_bound"] <= scaling["threads"], scaling
    pool = report["pool_thread_scaling"]
    assert (pool["num_envs"], pool["batch_size"], pool["steps_per_env"]) == (2, 1, 3)
    assert pool["grasp_attempts"] == report["native"][0]["grasp_attempts"]
    assert pool["two_processes_speedup"] > 0 and len(pool["round_speedups"]) == 2
    text = CliRunner().invoke(main, [*args[:-2], "--scripted-steps", "0"])
    assert text.exit_code == 0, text.output
    assert "scripted planner" not in text.output
    assert "asynchronous pool" in text.output and "two processes" in text.output
    no_pool = CliRunner().invoke(main, [*args[:-2], "--scripted-steps", "0", "--no-pool"])
    assert no_pool.exit_code == 0 and "asynchronous pool" not in no_pool.output
    bad = CliRunner().invoke(main, [*args[:-2], "--scripted-steps", "-1"])
    assert bad.exit_code == 2 and "--scripted-steps" in bad.output


def test_scheduling_bound_is_work_over_the_longest_or_shared_step():
    from trigrasp.benchmarks import SchedulingBound

    bound = SchedulingBound(threads=2)
    assert bound.speedup() == 1.0
    bound.add_seconds(np.array([1.0, 1.0]))  # splits evenly: 2 s of work in 1 s
    assert bound.speedup() == 2.0
    bound.add_seconds(np.array([3.0, 1.0]))  # the 3 s environment sets the pace
    assert abs(bound.speedup() - 6.0 / 4.0) < 1e-12
    one = SchedulingBound(threads=1)
    one.add_seconds(np.array([0.5, 0.25, 0.25]))
    assert one.speedup() == 1.0
    with pytest.raises(ValueError, match="threads = 0; expected an integer >= 1"):
        SchedulingBound(threads=0)


def test_validate_hold_reports_every_object():
    result = CliRunner().invoke(main, ["validate", "hold", "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert len(report["rows"]) == 24
    assert report["held"] == sum(row["held"] for row in report["rows"])
    for row in report["rows"]:
        assert row["held"] or row["failure"], row
