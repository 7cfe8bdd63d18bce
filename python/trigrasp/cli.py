"""The ``trigrasp`` command line.

Every command that reports figures prints a readable summary, or the full result as JSON
with ``--json``. Long commands show their progress on a terminal (not with ``--json``) and
stop within about a second on Ctrl-C or SIGTERM, with a one-line message and the exit code
130 or 143; a command stopped so writes none of its output files.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Iterator, Mapping
from typing import Any

import click

from trigrasp import TriGraspError, __version__, reports
from trigrasp._interrupt import Stopped, handle_sigterm, noting, signal_of, signals_deferred
from trigrasp._progress import TerminalProgress
from trigrasp.config import ConfigError, parse_object

#: ``--json``: every command that reports figures can print its whole result as JSON.
json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print the full result as JSON instead of text."
)

#: ``--show-config``: every command that layers a configuration can print the resolved one.
show_config_option = click.option(
    "--show-config",
    is_flag=True,
    help="Print the resolved configuration (every layer merged, defaults filled) as JSON and"
    " exit without running.",
)


class InputError(click.ClickException):
    """An error in what the user gave (a configuration, a file, a value): one line, exit 2."""

    exit_code = 2

    def show(self, file: Any = None) -> None:
        """Prints ``error: <message>`` on standard error."""
        click.echo(f"error: {self.format_message()}", err=True)


class TriGraspGroup(click.Group):
    """The command group: errors caused by input reach the user as one line, not a traceback.

    The native core's errors (:class:`trigrasp.TriGraspError`) and configuration errors
    (:class:`trigrasp.config.ConfigError`) name what is wrong; a failed file operation names
    the file. Each becomes an :class:`InputError`.
    """

    def invoke(self, ctx: click.Context) -> Any:
        """Runs the command, turning input errors into :class:`InputError`.

        Click would turn a ``KeyboardInterrupt`` into "Aborted!" and exit code 1; it becomes
        :class:`Stopped` instead, which ``run`` prints as the stop's message, exiting with
        128 + the signal's number.
        """
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as interrupt:
            raise Stopped(interrupt) from None
        except (TriGraspError, ConfigError, OSError) as error:
            raise InputError(str(error)) from error


def _config_object(text: str) -> dict[str, Any]:
    """``--config`` JSON text as a configuration object, or a usage error naming the option."""
    try:
        return parse_object(text)
    except ConfigError as e:
        raise click.BadParameter(str(e), param_hint="'--config'") from e


def _show_config(config: Mapping[str, Any]) -> None:
    """Prints a resolved configuration for ``--show-config``."""
    click.echo(json.dumps(config, indent=2))


def _emit(result: Mapping[str, Any], as_json: bool, render: reports.Renderer) -> None:
    """Print ``result`` as JSON or through ``render``."""
    if as_json:
        click.echo(json.dumps(result, indent=2))
    else:
        click.echo(render(result))


@click.group(cls=TriGraspGroup, context_settings={"help_option_names": ["-h", "--help"]})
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

    with TerminalProgress(not as_json).stage("validating the arm", "report") as progress:
        result = _native.validate_arm(rate_hz, policy, speed_scale, replay, progress)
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

    with TerminalProgress(not as_json).stage("closing the gripper", "close") as progress:
        report = _native.validate_gripper(speed, force, progress)
    _emit(report, as_json, reports.render_empty_close)


physics_option = click.option(
    "--physics",
    "physics",
    default=None,
    metavar="JSON",
    help="Overrides of the physics parameters as a JSON object, e.g. '{\"substeps\": 4}'"
    " (unknown keys and out-of-range values are refused).",
)


@validate.command("hold")
@json_option
@physics_option
def validate_hold(as_json: bool, physics: str | None) -> None:
    """Grasp, lift 0.20 m and hold 2 s each built-in object; report which stay in the hand."""
    from trigrasp import _native

    with TerminalProgress(not as_json).stage("holding the objects", "object") as progress:
        report = _native.validate_hold(physics, progress)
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
    with TerminalProgress(not as_json).stage("timing the solvers", "pass") as progress:
        report, report_text = _native.bench_ik(**args, progress=progress)
    if as_json:
        click.echo(json.dumps(report, indent=2))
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

    listing = _native.objects_list(cache_dir)
    if as_json:
        click.echo(json.dumps(listing, indent=2))
    else:
        click.echo(reports.render_object_list(listing))


def objects_options(default_help: str) -> Any:
    """The ``--objects`` / ``--object-scale`` / ``--object-fit`` options of a command.

    ``--objects`` takes names and paths (a mesh, a folder, a manifest .toml, an object URDF),
    mixed; ``default_help`` ends its help text.
    """

    def apply(f: Any) -> Any:
        for option in reversed(
            [
                click.option(
                    "--objects",
                    "object_values",
                    multiple=True,
                    metavar="NAME|PATH",
                    help="An object name, or a mesh file (.obj, .stl, .ply), a folder of them"
                    " (recursively; dataset layouts with one folder per object are"
                    f" recognised), a manifest .toml or an object URDF; repeatable. {default_help}",
                ),
                click.option(
                    "--object-scale",
                    type=click.FloatRange(min=0.0, min_open=True),
                    default=None,
                    help="Scale of the files of --objects (0.001 for millimetres).",
                ),
                click.option(
                    "--object-fit",
                    type=click.FloatRange(min=0.0, min_open=True),
                    default=None,
                    metavar="M",
                    help="Scale each file of --objects so that its largest extent is M metres.",
                ),
            ]
        ):
            f = option(f)
        return f

    return apply


def _object_entries(
    values: tuple[str, ...], scale: float | None, fit: float | None
) -> list[str | dict[str, Any]]:
    """``--objects`` values as task ``objects`` entries (names stay names)."""
    from trigrasp.objects import object_entries

    if scale is not None and fit is not None:
        raise click.UsageError("give --object-scale or --object-fit, not both")
    entries = object_entries(values, scale, fit)
    if (scale is not None or fit is not None) and all(isinstance(e, str) for e in entries):
        raise click.UsageError(
            "--object-scale and --object-fit apply to files given with --objects; none given"
        )
    return entries


@objects.command("import")
@click.argument("file", type=click.Path(exists=True, dir_okay=False), required=False)
@json_option
@objects_options("")
@click.option(
    "--scale",
    type=click.FloatRange(min=0.0, min_open=True),
    default=1.0,
    show_default=True,
    help="Unit scale applied to FILE's coordinates (0.001 for millimetres).",
)
@click.option("--material", default=None, help="Material preset (default: plastic).")
@click.option("--resolution", type=click.IntRange(1, 1024), help="V-HACD voxel resolution.")
@click.option("--concavity", type=click.FloatRange(min=0.0), help="V-HACD concavity.")
@click.option("--max-hulls", type=click.IntRange(1, 1024), help="Most convex pieces.")
@click.option("--cache-dir", type=click.Path(file_okay=False), default=None, help="Cache dir.")
@click.option(
    "--max-seconds",
    type=click.FloatRange(min=0.0, max=86400.0, min_open=True),
    default=None,
    help="Time budget of the decomposition (default 120 s); past it a coarser one, then a hull.",
)
@click.option(
    "--max-memory-mb",
    type=click.FloatRange(min=16.0, max=1048576.0),
    default=None,
    help="Memory budget of the decomposition, estimated before it runs (default 1024 MB).",
)
@click.option(
    "--no-repair",
    "no_repair",
    is_flag=True,
    help="Refuse a defective mesh instead of repairing it (welding, winding, holes).",
)
def objects_import(
    file: str | None,
    as_json: bool,
    object_values: tuple[str, ...],
    object_scale: float | None,
    object_fit: float | None,
    scale: float,
    material: str | None,
    resolution: int | None,
    concavity: float | None,
    max_hulls: int | None,
    cache_dir: str | None,
    max_seconds: float | None,
    max_memory_mb: float | None,
    no_repair: bool,
) -> None:
    """Import meshes: repair, convex-decompose (cached), report.

    FILE is one OBJ, STL or PLY mesh; ``--objects PATH`` (repeatable) takes a mesh, a
    folder, a manifest .toml or an object URDF, as ``trigrasp evaluate --objects`` does.
    Reports every repair (welded vertices, dropped triangles, flipped triangles, holes), any
    fallback the time or memory budget forced, the pieces, the volume error of the
    decomposition against the mesh, the mass from the material's density (or the URDF's or
    the given mass), and whether the hand can grasp the object ("ungraspable: wider than the
    open hand", ...). Ctrl-C stops the decomposition.
    """
    from trigrasp.objects import import_mesh, import_objects

    if file is not None and object_values:
        raise click.UsageError("give FILE or --objects, not both")
    if file is None and not object_values:
        raise click.UsageError("give a mesh FILE or --objects PATH")
    budget: dict[str, Any] = {
        "repair": not no_repair,
        "max_seconds": max_seconds,
        "max_memory_mb": max_memory_mb,
    }
    if file is not None:
        report = import_mesh(
            file,
            scale,
            material or "plastic",
            resolution,
            concavity,
            max_hulls,
            cache_dir,
            **budget,
        )
        if as_json:
            click.echo(json.dumps(report, indent=2))
        else:
            click.echo(reports.render_object_import(report))
        return
    entries = _object_entries(object_values, object_scale, object_fit)
    names = [e for e in entries if isinstance(e, str)]
    if names:
        raise click.BadParameter(
            f"{names[0]!r} is not a file or folder (built-in objects are listed by"
            " `trigrasp objects list`)",
            param_hint="'--objects'",
        )
    if material is not None:
        entries = [{**e, "material": material} for e in entries if isinstance(e, dict)]
    imported = import_objects(entries, resolution, concavity, max_hulls, cache_dir, **budget)
    if as_json:
        click.echo(json.dumps(imported, indent=2))
    else:
        click.echo(reports.render_object_imports(imported))


@bench.command("physics")
@json_option
@click.option(
    "--steps",
    type=click.IntRange(1, 10_000_000),
    default=5000,
    show_default=True,
    help="Physics steps timed per arm mode (arm scene; the grasp scene holds steps - 1000).",
)
@physics_option
def bench_physics(as_json: bool, steps: int, physics: str | None) -> None:
    """Time the physics on one thread: per step, per grasp attempt, attempts per second.

    The arm and grasp scenes per physics step and one grasp attempt of the grasp scene in
    both arm modes, and the scripted planner's grasp attempts per second over the built-ins.
    """
    from trigrasp import _native

    with TerminalProgress(not as_json).stage("timing physics steps", "step") as progress:
        report = _native.bench_physics(steps, physics, progress)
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
@click.option(
    "--scripted-envs",
    type=click.IntRange(1, 4096),
    default=16,
    show_default=True,
    help="Environments of the thread-scaling run on the scripted planner's actions.",
)
@click.option(
    "--scripted-steps",
    type=click.IntRange(0, 100_000),
    default=30,
    show_default=True,
    help="Steps per environment of that run (0: skip it).",
)
@click.option(
    "--pool/--no-pool",
    default=True,
    show_default=True,
    help="Also measure the asynchronous pool's thread scaling on the same random actions.",
)
def bench_env(
    as_json: bool,
    steps: int,
    batch_sizes: str,
    async_envs: int,
    scripted_envs: int,
    scripted_steps: int,
    pool: bool,
) -> None:
    """Agent steps per second of the native batch (random actions) and its peers.

    The one-thread to all-threads speed-up is measured on random actions, on the scripted
    planner's actions (grasp-heavy, like a policy in training), and for the asynchronous pool
    (trigrasp.pool.GraspEnvPool, which hands back whichever environments are ready) on the
    same random actions as the batch.
    """
    from trigrasp.benchmarks import bench_env as run_bench

    try:
        sizes = tuple(int(x) for x in batch_sizes.split(",") if x.strip())
    except ValueError as e:
        raise click.BadParameter(str(e), param_hint="--batch-sizes") from e
    if not sizes or min(sizes) < 1:
        raise click.BadParameter("give positive integers", param_hint="--batch-sizes")
    result = run_bench(
        sizes,
        steps,
        async_envs=async_envs,
        scripted_envs=scripted_envs,
        scripted_steps=scripted_steps,
        pool=pool,
    )
    _emit(result, as_json, reports.render_env_bench)


@contextlib.contextmanager
def _episode_runner(workers: int | None, address: str | None) -> Iterator[Any]:
    """The runner of ``evaluate``'s episodes: None (here), or Ray workers for the command."""
    if workers is None:
        yield None
        return
    from trigrasp.cluster import ClusterExtraMissing, evaluate_on_workers, ray_session, require_ray

    what = "trigrasp evaluate --workers"
    try:
        require_ray(what)
    except ClusterExtraMissing as e:
        raise InputError(str(e)) from None
    with ray_session(address, workers, what) as ray:

        def runner(
            policy: str, config: Any, episodes: int, seed: int, progress: Any
        ) -> list[dict[str, Any]]:
            return evaluate_on_workers(policy, config, episodes, seed, progress, workers, ray)

        yield runner


@main.command("evaluate")
@click.argument("policy", default="scripted")
@json_option
@objects_options("Default: the 24 built-ins.")
@click.option("--episodes", type=click.IntRange(1, 100_000), default=5, show_default=True)
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True)
@click.option(
    "--config",
    "config_json",
    default="{}",
    help="Task configuration overrides as a JSON object (keys of the native TaskConfig),"
    " merged key by key over the policy's config.toml.",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default=None,
    help="Write report.html and summary.json (with the scripted baseline) into this folder"
    " (checked before the evaluation starts; all files are written once everything is"
    " computed, or none).",
)
@click.option(
    "--baseline/--no-baseline",
    default=True,
    show_default=True,
    help="With --out: evaluate the scripted planner on the same episodes beside the policy.",
)
@click.option(
    "--examples",
    type=click.IntRange(0, 100),
    default=3,
    show_default=True,
    help="With --out: re-run the first N successful and N failed episodes with a shaded"
    " picture and an MCAP log each (in episodes/, shown in report.html).",
)
@click.option(
    "--workers",
    type=click.IntRange(1, 4096),
    default=None,
    help="Share the episodes out to this many Ray workers (the cluster extra); the records"
    " equal those of a local run bit for bit. Without --address (or RAY_ADDRESS) Ray starts"
    " on this machine for the command.",
)
@click.option(
    "--address",
    default=None,
    metavar="ADDR",
    help="With --workers: the Ray cluster to join (HOST:PORT of its head; default:"
    " $RAY_ADDRESS, else a local Ray).",
)
@show_config_option
def evaluate(
    policy: str,
    as_json: bool,
    object_values: tuple[str, ...],
    object_scale: float | None,
    object_fit: float | None,
    episodes: int,
    seed: int,
    config_json: str,
    out: str | None,
    baseline: bool,
    examples: int,
    workers: int | None,
    address: str | None,
    show_config: bool,
) -> None:
    """Evaluate POLICY on every object for the same number of lift-verified episodes.

    POLICY is ``scripted`` (the perception-driven top-down planner in the native core) or the
    path of a native policy file (``.npz``, from ``trigrasp export`` or ``trigrasp train``),
    run in the native core without torch. A ``.toml`` next to the policy file named
    ``config.toml`` supplies its ``[env]`` task settings; ``--config`` is merged over them
    key by key. The resolved task configuration is in the result (``config``) and in
    ``summary.json``. With ``--out`` the first successful and failed episodes are
    re-simulated exactly, pictured and logged to MCAP for the report.

    ``--objects`` takes names and files alike: ``--objects path/to/my_objects --object-fit
    0.08`` evaluates every mesh in the folder, each scaled to an 8 cm largest extent. The
    files are hashed first, so the re-runs of the report refuse a file that changed meanwhile.
    An object the hand cannot grasp (wider than the open hand, too heavy for the grip, too
    small for the fingers) still runs, flagged in the tables.

    ``--workers N`` runs the episodes (and the baseline's) as Ray tasks of one CPU each, N
    at a time, each with the seeds of the whole evaluation: the records are a local run's.

    Ctrl-C (or SIGTERM) stops the evaluation within about a second and writes nothing: no
    partial result, and a report already in the ``--out`` folder stays as it was.
    """
    from pathlib import Path

    from trigrasp._io import OutputError, prepare_output_dir, remove_if_empty
    from trigrasp.evaluation import (
        SCRIPTED,
        evaluate,
        policy_config,
        resolved_config,
        write_report,
    )

    overrides = _config_object(config_json)
    if policy != SCRIPTED and not Path(policy).is_file():
        raise click.BadParameter(
            f"{policy!r} is neither 'scripted' nor a policy file", param_hint="POLICY"
        )
    if address is not None and workers is None:
        raise click.UsageError("--address needs --workers (how many Ray workers to use)")
    config = policy_config(
        policy, overrides, _object_entries(object_values, object_scale, object_fit)
    )
    if show_config:
        _show_config(resolved_config(config))
        return
    folder = None if out is None else Path(out)
    created = folder is not None and prepare_output_dir(folder)
    display = TerminalProgress(not as_json)
    name = "scripted planner" if policy == SCRIPTED else Path(policy).name
    try:
        with noting(f"nothing written to {folder}" if folder else "no result printed"):
            with _episode_runner(workers, address) as runner:
                with display.stage(f"evaluating {name}") as progress:
                    result = evaluate(policy, config, episodes, seed, progress, runner)
                if folder is not None:
                    try:
                        shown = write_report(
                            result,
                            config,
                            episodes,
                            seed,
                            folder,
                            baseline,
                            examples,
                            display,
                            runner,
                        )
                    except OSError as e:
                        raise OutputError(
                            f"could not write the report into {folder}: {e.strerror or e}"
                            " (no file there is left half-written)"
                        ) from e
    except BaseException:
        if created and folder is not None:
            remove_if_empty(folder)
        raise
    if folder is not None:
        for example in shown:
            if not example["reproduced"]:
                click.echo(
                    f"warning: the re-run of {example['object']} seed {example['seed']} did not"
                    " reproduce the evaluated record",
                    err=True,
                )
        if not as_json:
            extra = f" and {len(shown)} episodes in {folder / 'episodes'}" if shown else ""
            click.echo(f"wrote {folder / 'report.html'}, {folder / 'summary.json'}{extra}")
    _emit(result, as_json, reports.render_evaluation)


@main.command("train")
@click.argument("config_file", type=click.Path(exists=True, dir_okay=False), required=False)
@click.option(
    "--set",
    "overrides",
    multiple=True,
    metavar="TABLE.KEY=VALUE",
    help="Override a configuration value (TOML syntax; repeatable), e.g. run.seed=3.",
)
@click.option(
    "--resume",
    type=click.Path(exists=True, file_okay=False),
    default=None,
    help="Resume the run in this folder from its newest complete checkpoint.",
)
@click.option("--check", is_flag=True, help="Validate and print the resolved configuration only.")
@show_config_option
def train(
    config_file: str | None,
    overrides: tuple[str, ...],
    resume: str | None,
    check: bool,
    show_config: bool,
) -> None:
    """Train an agent (SB3 TD3 / SAC / DDPG on the native batch) from CONFIG_FILE (TOML).

    Tables: [env] (evaluation task), [train_env] (training-only task overrides), [objects]
    (train / eval sets, never overlapping), [algorithm], [demos], [run]. The layers merge key
    by key: the defaults, a resumed run's configuration (``--resume``), CONFIG_FILE, then each
    ``--set``. The resolved configuration, TensorBoard logs, checkpoints, the learning curve
    (held-out success against wall-clock) and the best actor (best/actor.npz) go to the run
    folder. Needs the ``train`` extra (torch, stable-baselines3, tensorboard, tqdm, rich,
    matplotlib).
    """
    from pathlib import Path

    from trigrasp.training import load_config, load_run_config

    try:
        if resume is not None and (config_file is None or (Path(resume) / "config.json").exists()):
            config = load_run_config(resume, config_file, overrides)
        else:
            config = load_config(config_file, overrides)
    except ConfigError as e:
        raise click.UsageError(str(e)) from e
    if check or show_config:
        _show_config(config)
        return
    try:
        from trigrasp.training.loop import train as run_training
    except ImportError as e:
        raise click.UsageError(
            f"training needs the train extra (pip install 'trigrasp[train]'): {e}"
        ) from e
    state = run_training(config, Path(resume) if resume else None, log=click.echo)
    click.echo(reports.render_training(state))


@main.command("sweep")
@click.argument("config_file", type=click.Path(exists=True, dir_okay=False))
@click.option(
    "--space",
    "space_file",
    required=True,
    type=click.Path(exists=True, dir_okay=False),
    help="The search space (TOML): configuration keys as --set names them, each with one"
    " distribution: uniform, loguniform, int (both ends included) or choice.",
)
@click.option(
    "--trials", type=click.IntRange(1, 100_000), default=8, show_default=True, help="Trials."
)
@click.option(
    "--address",
    default=None,
    metavar="ADDR",
    help="The Ray cluster to join (HOST:PORT of its head; default: $RAY_ADDRESS, else a Ray"
    " started on this machine for the sweep).",
)
@click.option(
    "--cpus-per-trial",
    type=click.IntRange(1, 1024),
    default=1,
    show_default=True,
    help="Ray CPUs of each trial (its native threads and torch's).",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default="runs/sweep",
    show_default=True,
    help="The sweep's folder: Tune's state, each trial's run, the results. The same command"
    " with the same folder resumes an interrupted sweep.",
)
@click.option(
    "--scheduler",
    type=click.Choice(["asha", "median", "none"]),
    default="asha",
    show_default=True,
    help="Early stopping of poor trials: ASHA, the median stopping rule, or none.",
)
@click.option(
    "--seed", type=click.IntRange(0, 2**31 - 1), default=0, show_default=True, help="Search seed."
)
def sweep_cmd(
    config_file: str,
    space_file: str,
    trials: int,
    address: str | None,
    cpus_per_trial: int,
    out: str,
    scheduler: str,
    seed: int,
) -> None:
    """Sweep training configurations: Ray Tune trials of ``trigrasp train`` over CONFIG_FILE.

    Each trial trains with the values an Optuna search picked from the --space file and
    reports its held-out success at every evaluation; poor trials are stopped early. A line
    per trial event shows the trials running, finished and stopped, and the best so far. The
    --out folder gets results.csv and results.json (a row per trial), best.toml (the best
    trial's configuration) and plots/ (held-out success against each searched parameter and
    against trial time). A bad space is refused, naming the key, before anything starts.
    Ctrl-C or SIGTERM stops the sweep once Tune has saved it; the same command resumes it.
    Needs the cluster and train extras (pip install 'trigrasp[train,cluster]').
    """
    from pathlib import Path

    from trigrasp.cluster import ClusterExtraMissing, ray_session, require_cluster_extra

    try:
        require_cluster_extra("trigrasp sweep")
    except ClusterExtraMissing as e:
        raise InputError(str(e)) from None
    from trigrasp.sweep import prepare, run_sweep

    plan = prepare(config_file, space_file, trials, out, cpus_per_trial, scheduler, seed)
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError as e:
        raise InputError(
            f"the trials of trigrasp sweep train, which needs the train extra ({e}):"
            " pip install 'trigrasp[train,cluster]'"
        ) from None
    saved = f"the sweep in {out} is saved; the same command resumes it"
    with noting(saved), ray_session(address, os.cpu_count() or 1, "trigrasp sweep") as ray:
        result = run_sweep(plan, ray, log=click.echo)
    click.echo(reports.render_sweep(result.rows, result.best, [p.key for p in plan.params]))
    for path in result.files:
        click.echo(f"wrote {path}")
    if not result.complete:
        interrupt = KeyboardInterrupt()
        interrupt.add_note(saved)
        raise Stopped(interrupt)
    failed = [r for r in result.rows if r["status"] == "failed"]
    if failed and result.best is None:
        raise click.ClickException(
            f"every trial failed; the first one's error is in {Path(failed[0]['run_dir']).parent}"
        )


@main.command("report")
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False))
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default=None,
    help="With several RUN_DIRS (one configuration, different seeds): write the pooled"
    " learning curve (seed_curves.png, seed_curves.json) into this folder.",
)
def report(run_dirs: tuple[str, ...], out: str | None) -> None:
    """Regenerate each RUN_DIR's training plots from its logs (needs matplotlib, not torch).

    Like the thesis's Figures 5.14 to 5.16: actor and critic loss, rollout reward and episode
    length (SB3's tb/progress.csv), held-out evaluation reward and length (curve.json), each
    against environment steps and wall-clock time, as training_*.png in RUN_DIR; the learning
    curve (held-out success against wall-clock) as curve.png. ``trigrasp train`` writes
    the same plots when it ends. With ``--out``, the runs' held-out curves pooled over their
    seeds (mean, spread, the first step above the start) go to seed_curves.png and
    seed_curves.json there.
    """
    import json
    from pathlib import Path

    from trigrasp._io import atomic_write_text, prepare_output_dir
    from trigrasp.plots import is_run_folder, plot_run, plot_seed_curves, seed_curves

    folders = [Path(d) for d in run_dirs]
    for folder in folders:
        if not is_run_folder(folder):
            raise click.UsageError(
                f"{folder}: no tb/progress.csv and no curve.json (not a run folder?)"
            )
    if len(folders) > 1 and out is None:
        raise click.UsageError("several RUN_DIRS: name --out for their pooled curve")
    try:
        import matplotlib  # noqa: F401
    except ImportError as e:
        raise click.UsageError(f"report needs matplotlib (pip install matplotlib): {e}") from e
    summary = None
    if out is not None:
        try:
            summary = seed_curves(folders)
        except ValueError as e:
            raise click.UsageError(str(e)) from e
    for folder in folders:
        prepare_output_dir(folder)
        for path in plot_run(folder):
            click.echo(f"wrote {path}")
    if summary is not None and out is not None:
        target = Path(out)
        prepare_output_dir(target)
        atomic_write_text(target / "seed_curves.json", json.dumps(summary, indent=1))
        click.echo(f"wrote {plot_seed_curves(summary, target / 'seed_curves.png')}")
        beat = summary["beats_start"]
        click.echo(
            "mean held-out success first above the start at "
            + (f"step {beat['timesteps']} ({beat['wall_s'] / 60:.1f} min)" if beat else "no step")
        )


@main.command("export")
@click.argument("model", type=click.Path(exists=True, dir_okay=False))
@click.argument("out", type=click.Path(dir_okay=False))
def export(model: str, out: str) -> None:
    """Export the actor of an SB3 MODEL zip (TD3, DDPG, SAC) to a native OUT.npz (needs torch).

    The file holds only arrays (no pickle); ``trigrasp evaluate OUT.npz`` runs it natively.
    """
    try:
        from trigrasp.training.algorithms import load_model
        from trigrasp.training.export import export_actor
    except ImportError as e:
        raise click.UsageError(f"export needs torch and stable-baselines3: {e}") from e
    path = export_actor(load_model(model), out)
    from trigrasp import _native

    p = _native.NativePolicy(str(path))
    click.echo(f"wrote {path}: MLP {p.widths}")


@main.command("bundle")
@click.argument("run_dir", type=click.Path(exists=True, file_okay=False))
@click.argument("out_dir", type=click.Path(file_okay=False))
@click.option("--config", "config_toml", type=click.Path(exists=True, dir_okay=False))
@click.option("--episodes", type=click.IntRange(1, 1000), default=4, show_default=True)
@click.option("--seed", type=click.IntRange(0, 2**63 - 1), default=0, show_default=True)
@show_config_option
def bundle_cmd(
    run_dir: str,
    out_dir: str,
    config_toml: str | None,
    episodes: int,
    seed: int,
    show_config: bool,
) -> None:
    """Bundle RUN_DIR's best actor into OUT_DIR with its report (held-out evaluation).

    Writes actor.npz, curve.json/png, report.json and report.md; the evaluation runs the
    actor natively (no torch) beside the scripted planner on the same episodes, under the
    run's evaluation task configuration (``--show-config`` prints it resolved). ``--config``
    is the training configuration (TOML) bundled beside the actor as config.toml.
    Nothing is written when RUN_DIR is not a complete training run. OUT_DIR is checked before
    the evaluation starts, and the files are written once everything is computed: Ctrl-C (or
    SIGTERM) stops the bundle within about a second and writes none.
    """
    from pathlib import Path

    from trigrasp.bundle import builtin_test_task, bundle, check_run_folder
    from trigrasp.evaluation import resolved_config

    run_config, _ = check_run_folder(Path(run_dir))
    if show_config:
        _show_config(resolved_config(builtin_test_task(run_config)))
        return

    command = " ".join(["trigrasp", "bundle", *sys.argv[2:]])
    with noting(f"nothing written to {out_dir}"):
        r = bundle(
            Path(run_dir),
            Path(out_dir),
            Path(config_toml) if config_toml else None,
            episodes,
            seed,
            command,
            TerminalProgress(),
        )
    click.echo(reports.render_bundle(r))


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

    with TerminalProgress(not as_json).stage("timing frames", "frame") as progress:
        report = _native.bench_camera(frames, progress)
    _emit(report, as_json, reports.render_camera_bench)


@main.group()
def gripper() -> None:
    """The simulated Robotiq 3F gripper as a device that Modbus clients drive."""


@gripper.command("serve")
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to listen on.")
@click.option(
    "--port",
    type=click.IntRange(0, 65535),
    default=5020,
    show_default=True,
    help="TCP port (0: a free one, printed).",
)
@click.option(
    "--object",
    "object_name",
    default=None,
    metavar="NAME",
    help="A built-in object under the palm (trigrasp objects list).",
)
@click.option(
    "--object-mesh",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    help="An OBJ or STL file under the palm instead.",
)
@click.option(
    "--mode",
    type=click.Choice(["realtime", "stepped"]),
    default="realtime",
    show_default=True,
    help="realtime: the simulation keeps the wall clock; stepped: a fixed simulated interval"
    " per request (deterministic).",
)
@click.option(
    "--interval",
    type=float,
    default=0.01,
    show_default=True,
    help="Simulated seconds per request in stepped mode (a multiple of the 2 ms timestep).",
)
@click.option(
    "--record",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="FILE.mcap",
    help="Record the session (commands, status, joint states) to MCAP for Foxglove.",
)
def gripper_serve(
    host: str,
    port: int,
    object_name: str | None,
    object_mesh: str | None,
    mode: str,
    interval: float,
    record: str | None,
) -> None:
    """Serve the simulated 3F over Modbus TCP until Ctrl-C or SIGTERM.

    Commands: FC16 at 0 or 0x03E8; status: FC03/FC04 at 0 or 0x07D0; any unit id. The hand
    hangs on a fixed mount above the table, with the object (if any) under it; the device
    starts in reset, so a client activates it first (rACT, then gIMC = 3). Ctrl-C or SIGTERM
    is how a server ends: it closes the connections, finishes the recording and exits 0.
    """
    from trigrasp.gripper import GripperServer

    if object_name is not None and object_mesh is not None:
        raise click.UsageError("--object and --object-mesh exclude each other")
    server = GripperServer(
        host,
        port,
        object=object_name,
        object_mesh=object_mesh,
        mode="stepped" if mode == "stepped" else "realtime",
        interval=interval,
        record=record,
    )
    bound = server.address
    what = object_name or object_mesh or "no object"
    click.echo(
        f"serving the simulated Robotiq 3F on {bound.host}:{bound.port} ({mode}, {what});"
        " Ctrl-C stops"
    )
    how = "closed"
    try:
        while True:
            time.sleep(0.25)
    except KeyboardInterrupt as interrupt:
        how = f"stopped by {signal_of(interrupt).name}"
    finally:
        # The recording is finished whole even if a second signal comes.
        with signals_deferred():
            stats = server.close()
    if stats is not None:
        click.echo(
            f"{how}: {stats['requests']} requests from {stats['connections_accepted']}"
            f" connections, {stats['sim_time_s']:.2f} s simulated in"
            f" {stats['wall_time_s']:.2f} s" + (f"; recorded to {record}" if record else "")
        )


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
        result = {"summary": _native.mcap_summary(file), "verified": False}
    else:
        result = {**_native.replay(file), "verified": True}
    _emit(result, as_json, reports.render_replay)


def run() -> None:
    """Entry point: one-line messages for TriGrasp errors (exit code 2) and stops.

    A command stopped by Ctrl-C or SIGTERM exits with 128 + the signal's number (130, 143).
    """
    handle_sigterm()
    try:
        main(standalone_mode=True)
    except TriGraspError as error:
        click.echo(f"error: {error}", err=True)
        sys.exit(2)
    except Stopped as stop:
        click.echo(f"trigrasp: {stop}", err=True)
        sys.exit(stop.exit_code)


if __name__ == "__main__":
    run()
