"""The ``trigrasp`` command line.

Every command that reports figures prints a readable summary, or the full result as JSON
with ``--json``.
"""

from __future__ import annotations

import json
import sys
from typing import Any

import click

from trigrasp import TriGraspError, __version__, reports

#: ``--json``: every command that reports figures can print its whole result as JSON.
json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the full result as JSON instead of text."
)


def _emit(result: dict[str, Any], as_json: bool, render: reports.Renderer) -> None:
    """Print ``result`` as JSON or through ``render``."""
    if as_json:
        click.echo(json.dumps(result, indent=2))
    else:
        click.echo(render(result))


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="trigrasp")
def main() -> None:
    """TriGrasp: learn to grasp unknown objects with a Robotiq 3F gripper on a KUKA iiwa."""


@main.group()
def validate() -> None:
    """Validation reports of the simulation models against their references."""


@validate.command("arm")
@json_option
@click.option(
    "--rate",
    "rate_hz",
    type=click.FloatRange(min=0.0, min_open=True, max=100_000.0),
    default=100.0,
    show_default=True,
    help="Rate at which plan and replay are compared, Hz.",
)
@click.option(
    "--policy",
    type=click.Choice(["midpoint", "nearest"]),
    default="midpoint",
    show_default=True,
    help="Arm-angle selection: the thesis's midpoint rule or the nearest feasible arm angle.",
)
@click.option(
    "--speed-scale",
    type=click.FloatRange(min=0.0, min_open=True, max=1.0),
    default=1.0,
    show_default=True,
    help="Fraction of the joint speed limits used by the PTP motions.",
)
@click.option(
    "--replay",
    type=click.Choice(["kinematic", "sim-dynamic", "sim-kinematic"]),
    default="kinematic",
    show_default=True,
    help="Second model: URDF kinematics, or the simulated arm with joint motors, or driven"
    " exactly along the plan.",
)
def validate_arm(
    as_json: bool, rate_hz: float, policy: str, speed_scale: float, replay: str
) -> None:
    """Plan the thesis's two validation paths and compare plan and replay (Tables 5.1, 5.2).

    The grid through the action space and the planar circle are planned through the
    redundancy-resolved analytic IK and cubic PTP motions; the report gives, for the 13
    quantities of Table 4.7, the RMSE and largest error between the plan and its replay at
    the sampled times, and the share of waypoints that needed an arm-angle change or a
    configuration-set switch.
    """
    from trigrasp import _native

    result = json.loads(_native.validate_arm_json(rate_hz, policy, speed_scale, replay))
    _emit(result, as_json, reports.render_arm_validation)


@validate.command("gripper")
@json_option
@click.option("--speed", type=click.IntRange(0, 255), default=255, show_default=True)
@click.option("--force", type=click.IntRange(0, 255), default=128, show_default=True)
def validate_gripper(as_json: bool, speed: int, force: int) -> None:
    """Close the simulated gripper empty (vs thesis eq. 4.4.4) and on a book and a bottle.

    The empty close gives the RMSE per link against the reference curve; the closings on the
    paperback book (lying flat, on its long edge) and on the bottle give the closing time, the
    contacts at the end and the order in which the links touched, with the joint curves in
    the JSON output.
    """
    from trigrasp import _native

    report = json.loads(_native.validate_gripper_json(speed, force))
    _emit(report, as_json, reports.render_empty_close)


@validate.command("hold")
@json_option
def validate_hold(as_json: bool) -> None:
    """Grasp, lift 0.20 m and hold 2 s each built-in object; report which stay in the hand."""
    from trigrasp import _native

    report = json.loads(_native.validate_hold_json())
    _emit(report, as_json, reports.render_hold)


@main.group()
def bench() -> None:
    """Benchmarks of the native core, each measured against its peer in the same run."""


@bench.command("ik")
@json_option
@click.option(
    "--poses",
    type=click.IntRange(1, 10_000_000),
    default=10_000,
    show_default=True,
    help="Number of random reachable tool poses.",
)
@click.option("--seed", type=click.IntRange(0, 2**64 - 1), default=None, help="Pose seed.")
@click.option(
    "--repeats",
    type=click.IntRange(1, 1000),
    default=5,
    show_default=True,
    help="Timed passes per method; the fastest is reported.",
)
def bench_ik(as_json: bool, poses: int, seed: int | None, repeats: int) -> None:
    """Time the analytic IK full solve against a numerical Levenberg-Marquardt IK.

    Both solve the same random reachable poses in the same run: the analytic solver does the
    feasible-psi analysis, the psi choice and the IK; the numerical one iterates to 1e-10
    from the same home configuration (and, as a second figure, from the true joints moved by
    0.1 rad). Reports time per pose, the ratio and each method's success rate.
    """
    from trigrasp import _native

    args = {"poses": poses, "repeats": repeats}
    if seed is not None:
        args["seed"] = seed
    report_json, report_text = _native.bench_ik(**args)
    if as_json:
        click.echo(json.dumps(json.loads(report_json), indent=2))
    else:
        click.echo(report_text)


@main.group()
def objects() -> None:
    """The objects to grasp: the built-in set and imported meshes."""


@objects.command("list")
@json_option
@click.option(
    "--cache-dir",
    type=click.Path(file_okay=False),
    default=None,
    help="Convex-decomposition cache (default: $TRIGRASP_CACHE_DIR or ~/.cache/trigrasp).",
)
def objects_list(as_json: bool, cache_dir: str | None) -> None:
    """List the 24 built-in objects with size, mass, collision pieces and material."""
    from trigrasp import _native

    listing = json.loads(_native.objects_list_json(cache_dir))
    if as_json:
        click.echo(json.dumps(listing, indent=2))
    else:
        click.echo(reports.render_object_list(listing))


@objects.command("import")
@click.argument("file", type=click.Path(exists=True, dir_okay=False))
@json_option
@click.option(
    "--scale",
    type=click.FloatRange(min=0.0, min_open=True),
    default=1.0,
    show_default=True,
    help="Unit scale applied to the file's coordinates (0.001 for millimetres).",
)
@click.option("--material", default="plastic", show_default=True, help="Material preset.")
@click.option("--resolution", type=click.IntRange(1, 1024), help="V-HACD voxel resolution.")
@click.option("--concavity", type=click.FloatRange(min=0.0), help="V-HACD concavity.")
@click.option("--max-hulls", type=click.IntRange(1, 1024), help="Most convex pieces.")
@click.option("--cache-dir", type=click.Path(file_okay=False), default=None, help="Cache dir.")
def objects_import(
    file: str,
    as_json: bool,
    scale: float,
    material: str,
    resolution: int | None,
    concavity: float | None,
    max_hulls: int | None,
    cache_dir: str | None,
) -> None:
    """Import an OBJ or STL mesh: validate, convex-decompose (cached), report.

    Reports the pieces, the volume error of the decomposition against the mesh, the mass
    from the material's density, and whether the object fits the gripper.
    """
    from trigrasp import _native

    overrides = {
        key: value
        for key, value in (
            ("resolution", resolution),
            ("concavity", concavity),
            ("max_convex_hulls", max_hulls),
        )
        if value is not None
    }
    params = json.dumps(overrides) if overrides else None
    if params is not None:
        # Fill in the defaults the core does not take partially.
        params = _native.vhacd_params_json(params)
    report = json.loads(_native.objects_import_json(file, scale, material, params, cache_dir))
    if as_json:
        click.echo(json.dumps(report, indent=2))
    else:
        click.echo(reports.render_object_import(report))


@bench.command("physics")
@json_option
@click.option(
    "--steps",
    type=click.IntRange(1, 10_000_000),
    default=5000,
    show_default=True,
    help="Physics steps timed per arm mode.",
)
def bench_physics(as_json: bool, steps: int) -> None:
    """Time the arm scene per physics step, dynamic and kinematic arm, one thread."""
    from trigrasp import _native

    report = json.loads(_native.bench_physics_json(steps))
    _emit(report, as_json, reports.render_physics_bench)


@bench.command("env")
@json_option
@click.option("--steps", type=click.IntRange(1, 1_000_000), default=200, show_default=True)
@click.option(
    "--batch-sizes",
    default="1,4,16,64",
    show_default=True,
    help="Comma-separated numbers of environments.",
)
@click.option(
    "--async-envs",
    type=click.IntRange(0, 64),
    default=2,
    show_default=True,
    help="Environments of the AsyncVectorEnv peer (0: skip it).",
)
def bench_env(as_json: bool, steps: int, batch_sizes: str, async_envs: int) -> None:
    """Agent steps per second of the native batch (random actions) and its peers."""
    from trigrasp.benchmarks import bench_env as run_bench

    try:
        sizes = tuple(int(x) for x in batch_sizes.split(",") if x.strip())
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="--batch-sizes") from e
    if not sizes or min(sizes) < 1:
        raise click.BadParameter("give positive integers", param_hint="--batch-sizes")
    _emit(run_bench(sizes, steps, async_envs=async_envs), as_json, reports.render_env_bench)


@main.command("evaluate")
@click.argument("policy", default="scripted")
@json_option
@click.option(
    "--objects",
    "object_names",
    multiple=True,
    help="Objects to evaluate (repeatable; default: the 24 built-ins).",
)
@click.option("--episodes", type=click.IntRange(1, 100_000), default=5, show_default=True)
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True)
@click.option(
    "--config",
    "config_json",
    default="{}",
    help="Task configuration overrides as JSON (keys of the native TaskConfig).",
)
def evaluate(
    policy: str,
    as_json: bool,
    object_names: tuple[str, ...],
    episodes: int,
    seed: int,
    config_json: str,
) -> None:
    """Evaluate POLICY on every object for the same number of lift-verified episodes.

    POLICY is ``scripted`` (the perception-driven top-down planner in the native core).
    """
    from trigrasp.evaluation import evaluate_scripted

    if policy != "scripted":
        raise click.BadParameter(
            f"unknown policy {policy!r}; available: scripted", param_hint="POLICY"
        )
    try:
        config = json.loads(config_json)
    except json.JSONDecodeError as e:
        raise click.BadParameter(f"not JSON: {e}", param_hint="--config") from e
    if object_names:
        config["objects"] = list(object_names)
    result = evaluate_scripted(config, episodes, seed)
    _emit(result, as_json, reports.render_evaluation)


@bench.command("camera")
@json_option
@click.option(
    "--frames",
    type=click.IntRange(1, 100_000),
    default=500,
    show_default=True,
    help="Frames timed per figure.",
)
def bench_camera(as_json: bool, frames: int) -> None:
    """Time the 256 x 256 depth frame (one thread, all cores) and perception on it.

    The grasp scene: table, arm at home with the gripper on its flange, a mug beside it. The
    figures are measured in the same run; the one-thread / all-core ratio is reported.
    """
    from trigrasp import _native

    report = json.loads(_native.bench_camera_json(frames))
    _emit(report, as_json, reports.render_camera_bench)


@main.command("replay")
@click.argument("file", type=click.Path(exists=True, dir_okay=False))
@json_option
@click.option(
    "--no-verify", is_flag=True, help="Only summarise the log; do not re-simulate the episode."
)
def replay(file: str, as_json: bool, no_verify: bool) -> None:
    """Summarise an episode log (MCAP) and re-simulate it, verifying bit-identical states.

    The episode is rebuilt from the log's header (configuration, episode seed, object) and
    driven by the recorded actions; every observation and reward must equal the logged ones
    bit for bit.
    """
    from trigrasp import _native

    if no_verify:
        result = {"summary": json.loads(_native.mcap_summary_json(file)), "verified": False}
    else:
        result = {**json.loads(_native.replay_json(file)), "verified": True}
    _emit(result, as_json, reports.render_replay)


def run() -> None:
    """Entry point that turns TriGrasp errors into a one-line message and exit code 2."""
    try:
        main(standalone_mode=True)
    except TriGraspError as error:
        click.echo(f"error: {error}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    run()
