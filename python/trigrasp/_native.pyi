"""Type stubs of the native core (built from crates/grasp-py).

Reports and records come back as plain Python objects (dicts, lists, floats, ints, strings,
``None``), shaped like the Rust types they are built from: the TypedDicts below. A float the
core computed as NaN or infinite comes back as ``None``. Task and physics configurations are
``dict[str, Any]``: they follow the Rust configuration structs and are handed back as JSON
overrides, so callers treat them as open mappings.
"""

import os
from collections.abc import Callable, Sequence
from typing import Any, Literal, TypedDict

import numpy as np
from numpy.typing import NDArray

__version__: str

#: ``progress(done, total)`` of the long calls, called about every 100 ms from the calling
#: thread; an exception it raises (or Ctrl-C's ``KeyboardInterrupt``) stops the call.
_Progress = Callable[[int, int], None] | None

class TriGraspError(ValueError): ...
class KinematicsError(TriGraspError): ...
class InvalidInputError(KinematicsError): ...
class OutOfReachError(KinematicsError): ...
class SingularityError(KinematicsError): ...
class JointLimitError(KinematicsError): ...
class NoFeasiblePsiError(KinematicsError): ...
class ObjectError(TriGraspError): ...
class SimulationError(TriGraspError): ...
class LogError(TriGraspError): ...
class PolicyFileError(TriGraspError): ...
class GripperServerError(TriGraspError): ...
class InternalError(RuntimeError): ...

# --- The arm ---

class Arm:
    def __init__(self, tool_offset: float = ..., tool_rotation: float = ...) -> None: ...
    @property
    def joint_limits(self) -> NDArray[np.float64]: ...
    @property
    def max_joint_speed(self) -> NDArray[np.float64]: ...
    def home(self) -> NDArray[np.float64]: ...
    def fk(self, joints: NDArray[np.float64]) -> NDArray[np.float64]: ...
    def arm_angle(
        self, joints: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    def ik(
        self,
        poses: NDArray[np.float64],
        cs: NDArray[np.float64],
        psi: NDArray[np.float64],
        check_limits: bool = ...,
    ) -> NDArray[np.float64]: ...
    def feasible_psi(
        self,
        poses: NDArray[np.float64],
        cs: NDArray[np.float64],
        joint_limit_margin: float = ...,
        singularity_margin: float = ...,
    ) -> list[NDArray[np.float64]]: ...
    def solve(
        self,
        poses: NDArray[np.float64],
        previous: NDArray[np.float64],
        policy: str = ...,
        allow_cs_switch: bool = ...,
        joint_limit_margin: float = ...,
        singularity_margin: float = ...,
    ) -> dict[str, NDArray[Any]]:
        """The solutions as arrays.

        joints (N, 7), psi (N,), cs (N, 3) and previous_psi (N,) are float64; psi_changed (N,)
        and cs_switched (N,) are bool.
        """

    def ptp(
        self,
        start: NDArray[np.float64],
        end: NDArray[np.float64],
        rate_hz: float,
        speed_scale: float = ...,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...

def tool_down_pose(x: float, y: float, z: float, yaw: float = ...) -> NDArray[np.float64]: ...

# --- Validation reports ---

PsiPolicyName = Literal["Midpoint", "NearestFeasible"]

class Margins(TypedDict):
    joint_limit: float
    singularity: float

class SolveOptions(TypedDict):
    policy: PsiPolicyName
    margins: Margins
    allow_cs_switch: bool

class TrajectoryLimits(TypedDict):
    speed_scale: float
    max_acceleration: float | None
    min_duration: float

class Workspace(TypedDict):
    x: list[float]
    y: list[float]
    z: list[float]

class ValidationConfig(TypedDict):
    home: list[float]
    solve: SolveOptions
    trajectory: TrajectoryLimits
    sample_rate_hz: float
    workspace: Workspace
    grid: list[int]
    circle_centre: list[float]
    circle_radius: float
    circle_points: int
    yaw: float

class QuantityError(TypedDict):
    name: str
    unit: Literal["rad", "m"]
    rmse: float
    max_abs: float

class PathReport(TypedDict):
    path: str
    replay: str
    waypoints: int
    unsolved: list[list[int | str]]
    """Unsolved waypoints as ``[index, reason]`` pairs."""
    samples: int
    duration_s: float
    quantities: list[QuantityError]
    psi_change_share: float
    cs_switch_share: float
    waypoint_position_error_m: float
    waypoint_rotation_error_rad: float
    max_deviation_from_line_m: float

class ArmValidationReport(TypedDict):
    config: ValidationConfig
    paths: list[PathReport]

class HoldRow(TypedDict):
    """One object of the hold validation.

    The measured figures are ``None`` for an object whose run faulted (``failure`` says why).
    """

    name: str
    mass: float | None
    held: bool
    max_displacement: float | None
    slip: float | None
    lifted: float | None
    contacts_at_end: int
    closing_time: float | None
    failure: str | None
    physics_steps: int
    settled_at: float | None
    """Time into the lift and hold at which the hold ended early, the object at rest in the
    hand (``None``: the whole hold ran)."""

class HoldReport(TypedDict):
    rows: list[HoldRow]
    held: int
    options: dict[str, Any]
    physics: dict[str, Any]
    step_time_s: float | None

class ClosingReport(TypedDict):
    case: str
    closing_time: float | None
    contacts_at_end: int
    contact_times: list[list[float | None]]
    """Per finger and link, the time of its first contact, s (``None``: never)."""
    sequence: list[str]
    distal_links_kept_closing: bool
    joint_curves: list[list[float | list[list[float]]]]
    """``[time s, joint angles per finger and link (rad)]`` samples."""

class GripperValidationReport(TypedDict):
    rmse_deg: list[float]
    max_error_deg: list[float]
    closing_time: float | None
    samples: int
    closings: list[ClosingReport]

def validate_arm(
    sample_rate_hz: float = ...,
    policy: str = ...,
    speed_scale: float = ...,
    replay: str = ...,
    progress: _Progress = ...,
) -> ArmValidationReport: ...
def validate_hold(physics_json: str | None = ..., progress: _Progress = ...) -> HoldReport: ...
def validate_gripper(
    speed: int = ..., force: int = ..., progress: _Progress = ...
) -> GripperValidationReport: ...

# --- Benchmarks ---

class LmOptions(TypedDict):
    tolerance: float
    max_iterations: int
    initial_damping: float

class IkBenchmarkConfig(TypedDict):
    poses: int
    seed: int
    repeats: int
    home: list[float]
    solve: SolveOptions
    lm: LmOptions
    warm_start_perturbation: float
    analytic_sweeps: int

class MethodReport(TypedDict):
    name: str
    description: str
    mean_ns_per_pose: float
    mean_us_per_pose: float
    worst_pass_ns_per_pose: float
    median_pass_ns_per_pose: float
    successes: int
    failures: int
    success_rate: float
    mean_iterations: float | None

class IkBenchmarkReport(TypedDict):
    config: IkBenchmarkConfig
    pose_count: int
    analytic: MethodReport
    numerical: MethodReport
    numerical_warm_start: MethodReport
    ratio_numerical_over_analytic: float
    ratio_warm_start_over_analytic: float
    ratio_of_median_passes: float
    analytic_max_position_error_m: float
    analytic_max_rotation_error_rad: float
    analytic_cs_switches: int
    meets_targets: bool

class ModeTiming(TypedDict):
    mode: Literal["dynamic", "kinematic"]
    us_per_step: float
    steps_per_second: float
    real_time_factor: float

class GraspSceneTiming(TypedDict):
    mode: Literal["dynamic", "kinematic"]
    steps: int
    close_steps: int
    us_per_step: float
    real_time_factor: float
    mean_phalanx_contacts: float
    final_phalanx_contacts: int
    object_lift_m: float
    squeezed_up_m: float
    start_joints: list[float]
    top_joints: list[float]
    finger_torques_n_m: list[float]

class GraspAttemptTiming(TypedDict):
    """One grasp attempt of the grasp scene (the task's close, squeeze, lift and hold)."""

    mode: Literal["dynamic", "kinematic"]
    attempts: int
    seconds: float
    """Wall-clock time of one attempt in the built scene, s (the median of ``attempts``)."""
    seconds_range: list[float]
    physics_steps: int
    script_steps: int
    """Physics steps of the whole script, what a step-by-step replay runs."""
    close_steps: int
    squeeze_steps: int
    lift_steps: int
    hold_steps: int
    free_air_steps: int
    held_steps: int
    hold_steps_skipped: int
    squeeze_steps_skipped: int
    lift_steps_skipped: int
    success: bool
    lifted_m: float
    start_joints: list[float]
    lift_joints: list[float]
    top_joints: list[float]
    finger_torques_n_m: list[float]

class ScriptedAttempts(TypedDict):
    """The scripted planner over the built-in objects, one episode each, one thread."""

    episodes: int
    grasp_attempts: int
    successes: int
    seconds: float
    physics_steps: int
    grasp_attempts_per_second: float

class PhysicsBenchReport(TypedDict):
    timestep_s: float
    substeps: int
    pgs_iterations: int
    stabilization_iterations: int
    steps: int
    modes: list[ModeTiming]
    grasp_scene: list[GraspSceneTiming]
    grasp_attempt: list[GraspAttemptTiming]
    scripted: ScriptedAttempts
    grasp_attempts_per_second: float

class CameraBenchReport(TypedDict):
    width: int
    height: int
    frames: int
    threads: int
    colliders: int
    render_one_thread_ms: float
    render_all_cores_ms: float
    speedup: float
    render_uncached_all_cores_ms: float
    perception_ms: float
    frame_and_perception_ms: float
    perception_single_object_ms: float
    perception_single_object_status: str
    shaded_all_cores_ms: float
    otsu_hand_us: float
    otsu_imageproc_us: float
    perception_status: str

def bench_ik(
    poses: int = ..., seed: int = ..., repeats: int = ..., progress: _Progress = ...
) -> tuple[IkBenchmarkReport, str]: ...
def bench_physics(
    steps: int = ..., physics_json: str | None = ..., progress: _Progress = ...
) -> PhysicsBenchReport: ...
def bench_camera(frames: int = ..., progress: _Progress = ...) -> CameraBenchReport: ...

# --- Objects ---

class Graspability(TypedDict):
    graspable: bool
    reasons: list[str]
    grasp_width_m: float
    open_hand_m: float
    grip_holds_n: float
    lift_needs_n: float

class ObjectSummary(TypedDict):
    name: str
    family: str
    description: str
    mass_kg: float
    size_m: list[float]
    grasp_width_m: float
    low: bool
    pieces: int
    volume_m3: float
    material: str
    friction: float
    graspability: Graspability

class VhacdParams(TypedDict):
    resolution: int
    concavity: float
    max_convex_hulls: int
    alpha: float
    beta: float
    plane_downsampling: int
    convex_hull_downsampling: int
    convex_hull_approximation: bool
    fill: Literal["flood_fill", "flood_fill_with_cavities", "surface_only"]
    exact_hulls: bool

class ImportSource(TypedDict):
    origin: str
    digest: str

class RepairReport(TypedDict):
    repaired: bool
    welded_vertices: int
    unused_vertices: int
    dropped_degenerate: int
    dropped_duplicate: int
    flipped: int
    orientation_conflicts: int
    holes: int
    filled_holes: int
    added_triangles: int
    boundary_edges: int
    non_manifold_edges: int
    parts: int
    closed_parts: int
    watertight: bool

class DecompositionBudget(TypedDict):
    max_seconds: float
    max_memory_mb: float

class Fallback(TypedDict):
    kind: Literal["voxel_hulls", "coarser_voxels", "convex_hull"]
    planned: bool
    note: str

class ImportReport(TypedDict):
    file: str
    source: ImportSource | None
    object: ObjectSummary
    vertices: int
    triangles: int
    watertight: bool
    repair: RepairReport
    repairs: list[str]
    mesh_volume_m3: float
    volume_error: float
    cache: str
    build_seconds: float
    params: VhacdParams
    budget: DecompositionBudget
    fallback: Fallback | None
    envelope_problem: str | None
    warnings: list[str]

def objects_list(cache_dir: str | None = ...) -> list[ObjectSummary]: ...
def objects_import(
    path: str,
    unit_scale: float = ...,
    material: str = ...,
    params_json: str | None = ...,
    cache_dir: str | None = ...,
    repair: bool = ...,
    max_seconds: float | None = ...,
    max_memory_mb: float | None = ...,
) -> ImportReport: ...
def vhacd_params(overrides: str) -> VhacdParams: ...
def resolve_objects(
    entries_json: str, base_dir: str | None = ..., field: str = ...
) -> list[Any]: ...
def check_object_split(train_json: str, eval_json: str, base_dir: str | None = ...) -> None: ...
def objects_import_sources(
    entries_json: str,
    params_json: str | None = ...,
    cache_dir: str | None = ...,
    base_dir: str | None = ...,
    repair: bool = ...,
    max_seconds: float | None = ...,
    max_memory_mb: float | None = ...,
) -> list[ImportReport]: ...

# --- Episode logs ---

class ChannelSummary(TypedDict):
    topic: str
    schema: str
    message_encoding: str
    messages: int
    first_ns: int | None
    last_ns: int | None

class EpisodeHeader(TypedDict):
    seed: int
    config_json: str
    object_id: str
    trigrasp_version: str

class LogSummary(TypedDict):
    file: str
    library: str
    channels: list[ChannelSummary]
    messages: int
    start_ns: int | None
    end_ns: int | None
    duration_s: float
    metadata: dict[str, dict[str, str]]
    episode: EpisodeHeader | None

def mcap_summary(path: str) -> LogSummary: ...

# --- Camera and perception ---

class ObjectEstimate(TypedDict):
    height_m: float
    position: list[float]
    yaw_rad: float
    elongation: float
    area_m2: float
    outline: list[list[float]]
    pixels: int
    threshold_m: float

class PerceptionResult(TypedDict):
    status: str
    """``ok`` or the degeneracy (``nothing_in_view``, ``cut_by_border``, ...)."""
    blobs: int
    estimate: ObjectEstimate | None

def render_depth(
    object: str,
    x: float = ...,
    y: float = ...,
    yaw: float = ...,
    noise_seed: int | None = ...,
) -> NDArray[np.float32]: ...
def perceive(
    object: str,
    x: float = ...,
    y: float = ...,
    yaw: float = ...,
    noise_seed: int | None = ...,
    points: int = ...,
) -> PerceptionResult: ...

# --- The grasping task ---

FailureName = Literal[
    "none", "missed", "collision", "slipped", "timeout", "ik_infeasible", "sim_fault"
]

class EpisodeRecord(TypedDict):
    object: str
    seed: int
    success: bool
    failure: FailureName
    episode_return: float
    length: int
    quality: float
    epsilon: float
    lifted: float
    contacts: int
    sim_time: float
    physics_steps: int
    ungraspable: list[str]

class RerunReport(TypedDict):
    record: EpisodeRecord
    episode_seed: int
    image: str | None
    mcap: str | None

class ReplayReport(TypedDict):
    file: str
    summary: LogSummary
    episode_seed: int
    object: int
    steps: int
    observations_compared: int
    identical: bool
    first_mismatch: str | None
    success: bool
    failure: FailureName

class NativePolicy:
    def __init__(self, path: str) -> None: ...
    @property
    def path(self) -> str: ...
    @property
    def observation_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def widths(self) -> list[int]: ...
    def act(self, obs: NDArray[np.float32]) -> NDArray[np.float32]: ...

def task_config(config_json: str = ...) -> dict[str, Any]: ...
def evaluate_scripted(
    config_json: str = ...,
    episodes: int = ...,
    seed: int = ...,
    progress: _Progress = ...,
    indices: Sequence[int] | None = ...,
) -> list[EpisodeRecord]: ...
def evaluate_policy(
    config_json: str,
    policy_path: str,
    episodes: int = ...,
    seed: int = ...,
    progress: _Progress = ...,
    indices: Sequence[int] | None = ...,
) -> list[EpisodeRecord]: ...
def replay(path: str | os.PathLike[str]) -> ReplayReport: ...
def scripted_actions(config_json: str, obs: NDArray[np.float32]) -> NDArray[np.float32]: ...
def zero_action_is_planner(config_json: str) -> bool: ...
def render_episodes(
    config_json: str,
    policy: str,
    requests_json: str,
    width: int = ...,
    height: int = ...,
    progress: _Progress = ...,
) -> list[RerunReport]: ...

_Infos = dict[str, Any]
_Step = tuple[
    NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], _Infos
]

class TaskEnvironments:
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_dim(self) -> int: ...
    @property
    def action_dim(self) -> int: ...
    @property
    def config(self) -> dict[str, Any]: ...
    @property
    def object_names(self) -> list[str]: ...
    @staticmethod
    def failure_names() -> list[str]: ...
    def observation_bounds(self) -> tuple[NDArray[np.float32], NDArray[np.float32]]: ...

class GraspBatch(TaskEnvironments):
    def __init__(
        self,
        config_json: str = ...,
        num_envs: int = ...,
        seed: int = ...,
        autoreset: str = ...,
        threads: int = ...,
    ) -> None: ...
    def record(self, dir: str | os.PathLike[str] | None, every: int = ...) -> None: ...
    def last_step_seconds(self) -> NDArray[np.float64]: ...
    def snapshot(self) -> str: ...
    def restore(self, snapshot_json: str) -> NDArray[np.float32]: ...
    def reset(self, seed: int | None = ...) -> tuple[NDArray[np.float32], _Infos]: ...
    def step(self, actions: NDArray[np.float32]) -> _Step: ...
    def close(self) -> None: ...
    @property
    def closed(self) -> bool: ...

class GraspPool(TaskEnvironments):
    def __init__(
        self,
        config_json: str = ...,
        num_envs: int = ...,
        batch_size: int = ...,
        seed: int = ...,
        threads: int = ...,
    ) -> None: ...
    @property
    def batch_size(self) -> int: ...
    @property
    def threads(self) -> int: ...
    def in_flight(self) -> int: ...
    def record(self, dir: str | os.PathLike[str] | None, every: int = ...) -> None: ...
    def async_reset(self, seed: int | None = ...) -> None: ...
    def send(self, actions: NDArray[np.float32], env_ids: NDArray[np.int64]) -> None: ...
    def recv(self) -> _Step: ...
    def close(self) -> None: ...
    @property
    def closed(self) -> bool: ...

# The simulated gripper on Modbus TCP.

class GripperServerStats(TypedDict):
    connections_open: int
    connections_accepted: int
    connections_refused: int
    requests: int
    exceptions: int
    answered_by_guard: int
    closed_malformed: int
    closed_timed_out: int
    steps: int
    sim_time_s: float
    wall_time_s: float
    realtime_factor: float | None
    step_work_s: float | None
    max_lag_s: float
    clock_resets: int
    record_dropped: int

class GripperServer:
    def __init__(
        self,
        host: str = ...,
        port: int = ...,
        object: str | None = ...,
        object_mesh: str | None = ...,
        mode: str = ...,
        interval: float = ...,
        record: str | None = ...,
        max_connections: int = ...,
        idle_timeout: float = ...,
        activation_time: float | None = ...,
    ) -> None: ...
    @property
    def address(self) -> tuple[str, int]: ...
    @property
    def closed(self) -> bool: ...
    def stats(self) -> GripperServerStats: ...
    def fault(self) -> str | None: ...
    def close(self) -> GripperServerStats | None: ...
