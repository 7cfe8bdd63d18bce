//! Python bindings of grasp-core: a thin layer that checks array shapes, releases the GIL
//! while the core computes, and maps core errors to Python exceptions.

use std::panic::{catch_unwind, AssertUnwindSafe};

use grasp_core::arm::{
    self, validation, ArmModel, ConfigurationSet, Joints, KinematicsError as CoreError, Margins,
    PsiPolicy, SolveOptions, ToolTransform, TrajectoryLimits,
};
use grasp_core::objects;
use grasp_core::sim;
use grasp_tools::validation::gripper::{closing_cases, run_closing, run_empty_close};
use grasp_tools::validation::hold::{run_hold_validation, HoldOptions};
use nalgebra::{Isometry3, Matrix4};
use numpy::ndarray::{Array1, Array2, Array3, ArrayViewD};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

mod policy;
mod pool;
mod rerun;
mod task;

create_exception!(
    _native,
    TriGraspError,
    PyValueError,
    "Base class of every error raised by trigrasp's native core."
);
create_exception!(
    _native,
    KinematicsError,
    TriGraspError,
    "A kinematic computation has no valid result."
);
create_exception!(
    _native,
    InvalidInputError,
    KinematicsError,
    "An input is NaN, infinite, of the wrong shape or out of its allowed range."
);
create_exception!(
    _native,
    OutOfReachError,
    KinematicsError,
    "The target is farther from (or nearer to) the shoulder than the arm reaches."
);
create_exception!(
    _native,
    SingularityError,
    KinematicsError,
    "The requested arm angle puts the shoulder or the wrist in a singularity."
);
create_exception!(
    _native,
    JointLimitError,
    KinematicsError,
    "The solution needs a joint outside its limits."
);
create_exception!(
    _native,
    NoFeasiblePsiError,
    KinematicsError,
    "No arm angle keeps every joint inside its limits."
);
create_exception!(
    _native,
    ObjectError,
    TriGraspError,
    "An object or mesh file could not be loaded, decomposed or used."
);
create_exception!(
    _native,
    SimulationError,
    TriGraspError,
    "The physics simulation faulted (non-finite state, explosion, engine panic)."
);
create_exception!(
    _native,
    LogError,
    TriGraspError,
    "An episode log (MCAP) could not be read or written: missing, truncated, corrupt or not MCAP."
);
create_exception!(
    _native,
    PolicyFileError,
    TriGraspError,
    "A policy weight file (.npz) is missing, truncated, corrupt or of the wrong shape."
);
create_exception!(
    _native,
    InternalError,
    PyRuntimeError,
    "A bug inside the native core (a Rust panic), caught before it could abort Python."
);

/// Maps a core error to the matching Python exception, prefixed with where it happened.
fn to_py(error: CoreError, context: &str) -> PyErr {
    let message = if context.is_empty() {
        error.to_string()
    } else {
        format!("{context}: {error}")
    };
    match error {
        CoreError::InvalidInput { .. } | CoreError::Model(_) => InvalidInputError::new_err(message),
        CoreError::OutOfReach { .. } => OutOfReachError::new_err(message),
        CoreError::ShoulderSingularity { .. } | CoreError::WristSingularity { .. } => {
            SingularityError::new_err(message)
        }
        CoreError::JointLimit { .. } => JointLimitError::new_err(message),
        CoreError::NoFeasiblePsi { .. } => NoFeasiblePsiError::new_err(message),
    }
}

fn invalid(field: &str, value: impl std::fmt::Display, expected: &str) -> PyErr {
    InvalidInputError::new_err(format!(
        "invalid input: {field} = {value}; expected {expected}"
    ))
}

/// Runs `work` without the GIL and turns a panic into `InternalError`.
fn compute<T: Send>(py: Python<'_>, work: impl FnOnce() -> PyResult<T> + Send) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(work)))
        .unwrap_or_else(|panic| {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(InternalError::new_err(format!(
                "internal error in the native core (please report): {what}"
            )))
        })
}

/// Checks that `array` has shape `(n, tail...)` and returns `n`.
fn batch_len(name: &str, array: &ArrayViewD<'_, f64>, tail: &[usize]) -> PyResult<usize> {
    let shape = array.shape();
    if shape.len() != tail.len() + 1 || shape[1..] != *tail {
        let expected = tail
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        return Err(invalid(
            &format!("{name}.shape"),
            format!("{shape:?}"),
            &format!("(N, {expected})"),
        ));
    }
    Ok(shape[0])
}

/// Checks that `array` has shape `(n, tail...)` for the batch size `n` of the poses.
fn same_batch(name: &str, array: &ArrayViewD<'_, f64>, tail: &[usize], n: usize) -> PyResult<()> {
    if batch_len(name, array, tail)? != n {
        let dims: Vec<String> = std::iter::once(n)
            .chain(tail.iter().copied())
            .map(|d| d.to_string())
            .collect();
        return Err(invalid(
            &format!("{name}.shape"),
            format!("{:?}", array.shape()),
            &format!("({})", dims.join(", ")),
        ));
    }
    Ok(())
}

/// Pose and configuration set of batch item `i`, with errors naming the item.
fn pose_and_cs(
    poses: &ArrayViewD<'_, f64>,
    cs: &ArrayViewD<'_, f64>,
    i: usize,
) -> PyResult<(Isometry3<f64>, ConfigurationSet, String)> {
    let context = format!("item {i}");
    let set = configuration_set([cs[[i, 0]], cs[[i, 1]], cs[[i, 2]]], &context)?;
    let pose = pose_at(poses, i).map_err(|e| to_py(e, &context))?;
    Ok((pose, set, context))
}

fn joints_row(array: &ArrayViewD<'_, f64>, i: usize) -> Joints {
    std::array::from_fn(|j| array[[i, j]])
}

fn pose_at(array: &ArrayViewD<'_, f64>, i: usize) -> Result<Isometry3<f64>, CoreError> {
    let m = Matrix4::from_fn(|r, c| array[[i, r, c]]);
    arm::pose_from_matrix(&m)
}

fn policy_from(name: &str) -> PyResult<PsiPolicy> {
    match name {
        "midpoint" => Ok(PsiPolicy::Midpoint),
        "nearest" => Ok(PsiPolicy::NearestFeasible),
        other => Err(invalid(
            "policy",
            format!("{other:?}"),
            "\"midpoint\" or \"nearest\"",
        )),
    }
}

fn configuration_set(signs: [f64; 3], context: &str) -> PyResult<ConfigurationSet> {
    let as_sign = |v: f64| {
        if v == 1.0 {
            1
        } else if v == -1.0 {
            -1
        } else {
            0
        }
    };
    let [a, b, c] = signs.map(as_sign);
    ConfigurationSet::new(a, b, c).map_err(|e| to_py(e, context))
}

fn cs_row(cs: &ConfigurationSet) -> [f64; 3] {
    cs.signs().map(f64::from)
}

/// A (N, k) array with a (N,) array.
type MatrixAndVector<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>);
/// A (M,) array with a (M, k) array.
type VectorAndMatrix<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// The iiwa 14 R820 with a tool on its flange: forward and inverse kinematics, batched.
#[pyclass(frozen, module = "trigrasp._native")]
struct Arm {
    model: ArmModel,
}

#[pymethods]
impl Arm {
    /// Builds the arm with the flange-to-tool transform of thesis eq. 4.8.1.
    #[new]
    #[pyo3(signature = (tool_offset = ToolTransform::THESIS_TOOL_POINT.offset_z, tool_rotation = 0.0))]
    fn new(tool_offset: f64, tool_rotation: f64) -> PyResult<Self> {
        let model = ArmModel::iiwa14()
            .with_tool(ToolTransform {
                rotation_about_x: tool_rotation,
                offset_z: tool_offset,
            })
            .map_err(|e| to_py(e, ""))?;
        Ok(Arm { model })
    }

    /// Joint limits as an array of shape (7, 2), radians.
    #[getter]
    fn joint_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let limits = self.model.joint_limits();
        Array2::from_shape_fn((7, 2), |(i, k)| {
            if k == 0 {
                limits[i].lower
            } else {
                limits[i].upper
            }
        })
        .into_pyarray(py)
    }

    /// Maximum joint speeds, rad/s.
    #[getter]
    fn max_joint_speed<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        Array1::from(self.model.max_joint_speed().to_vec()).into_pyarray(py)
    }

    /// Tool poses (N, 4, 4) of joint vectors (N, 7).
    fn fk<'py>(
        &self,
        py: Python<'py>,
        joints: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let q = joints.as_array();
        let n = batch_len("joints", &q, &[7])?;
        let out = compute(py, || {
            let mut out = Array3::<f64>::zeros((n, 4, 4));
            for i in 0..n {
                let pose = self
                    .model
                    .tool_pose(&joints_row(&q, i))
                    .map_err(|e| to_py(e, &format!("item {i}")))?;
                let m = pose.to_homogeneous();
                for r in 0..4 {
                    for c in 0..4 {
                        out[[i, r, c]] = m[(r, c)];
                    }
                }
            }
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// Configuration sets (N, 3) of signs and arm angles (N,) of joint vectors (N, 7).
    fn arm_angle<'py>(
        &self,
        py: Python<'py>,
        joints: PyReadonlyArrayDyn<'py, f64>,
    ) -> PyResult<MatrixAndVector<'py>> {
        let q = joints.as_array();
        let n = batch_len("joints", &q, &[7])?;
        let (cs, psi) = compute(py, || {
            let mut cs = Array2::<f64>::zeros((n, 3));
            let mut psi = Array1::<f64>::zeros(n);
            for i in 0..n {
                let (set, angle) = self
                    .model
                    .arm_angle(&joints_row(&q, i))
                    .map_err(|e| to_py(e, &format!("item {i}")))?;
                for (k, s) in cs_row(&set).into_iter().enumerate() {
                    cs[[i, k]] = s;
                }
                psi[i] = angle;
            }
            Ok((cs, psi))
        })?;
        Ok((cs.into_pyarray(py), psi.into_pyarray(py)))
    }

    /// Joints (N, 7) for tool poses (N, 4, 4), configuration sets (N, 3) and arm angles (N,).
    #[pyo3(signature = (poses, cs, psi, check_limits = true))]
    fn ik<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArrayDyn<'py, f64>,
        cs: PyReadonlyArrayDyn<'py, f64>,
        psi: PyReadonlyArrayDyn<'py, f64>,
        check_limits: bool,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let poses = poses.as_array();
        let cs = cs.as_array();
        let psi = psi.as_array();
        let n = batch_len("poses", &poses, &[4, 4])?;
        same_batch("cs", &cs, &[3], n)?;
        if psi.shape() != [n] {
            return Err(invalid(
                "psi.shape",
                format!("{:?}", psi.shape()),
                &format!("({n},)"),
            ));
        }
        let out = compute(py, || {
            let mut out = Array2::<f64>::zeros((n, 7));
            for i in 0..n {
                let (pose, set, context) = pose_and_cs(&poses, &cs, i)?;
                let q = if check_limits {
                    self.model.ik(&pose, set, psi[[i]])
                } else {
                    self.model.ik_unbounded(&pose, set, psi[[i]])
                }
                .map_err(|e| to_py(e, &context))?;
                for (j, v) in q.into_iter().enumerate() {
                    out[[i, j]] = v;
                }
            }
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// Feasible arm-angle arcs for each tool pose (N, 4, 4) and configuration set (N, 3):
    /// a list of (K, 2) arrays of [lower, upper] (upper may exceed pi for an arc across pi).
    #[pyo3(signature = (poses, cs, joint_limit_margin = 0.0, singularity_margin = Margins::DEFAULT_SINGULARITY))]
    fn feasible_psi<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArrayDyn<'py, f64>,
        cs: PyReadonlyArrayDyn<'py, f64>,
        joint_limit_margin: f64,
        singularity_margin: f64,
    ) -> PyResult<Vec<Bound<'py, PyArray2<f64>>>> {
        let poses = poses.as_array();
        let cs = cs.as_array();
        let n = batch_len("poses", &poses, &[4, 4])?;
        same_batch("cs", &cs, &[3], n)?;
        let margins = Margins {
            joint_limit: joint_limit_margin,
            singularity: singularity_margin,
        };
        let arcs = compute(py, || {
            (0..n)
                .map(|i| {
                    let (pose, set, context) = pose_and_cs(&poses, &cs, i)?;
                    let feasible = self
                        .model
                        .feasible_psi(&pose, set, &margins)
                        .map_err(|e| to_py(e, &context))?;
                    Ok(Array2::from_shape_fn(
                        (feasible.intervals.len(), 2),
                        |(k, e)| {
                            let arc = feasible.intervals[k];
                            if e == 0 {
                                arc.lower
                            } else {
                                arc.upper
                            }
                        },
                    ))
                })
                .collect::<PyResult<Vec<_>>>()
        })?;
        Ok(arcs.into_iter().map(|a| a.into_pyarray(py)).collect())
    }

    /// Redundancy-resolved IK: for each tool pose (N, 4, 4) and the joints it starts from
    /// (N, 7), the joints to command. Returns a dict of arrays: joints (N, 7), psi (N,),
    /// cs (N, 3), previous_psi (N,), psi_changed (N,), cs_switched (N,).
    #[pyo3(signature = (poses, previous, policy = "midpoint", allow_cs_switch = true, joint_limit_margin = 0.0, singularity_margin = Margins::DEFAULT_SINGULARITY))]
    #[allow(clippy::too_many_arguments)]
    fn solve<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArrayDyn<'py, f64>,
        previous: PyReadonlyArrayDyn<'py, f64>,
        policy: &str,
        allow_cs_switch: bool,
        joint_limit_margin: f64,
        singularity_margin: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let poses = poses.as_array();
        let previous = previous.as_array();
        let n = batch_len("poses", &poses, &[4, 4])?;
        same_batch("previous", &previous, &[7], n)?;
        let options = SolveOptions {
            policy: policy_from(policy)?,
            margins: Margins {
                joint_limit: joint_limit_margin,
                singularity: singularity_margin,
            },
            allow_cs_switch,
        };
        let solutions = compute(py, || {
            (0..n)
                .map(|i| {
                    let context = format!("item {i}");
                    let pose = pose_at(&poses, i).map_err(|e| to_py(e, &context))?;
                    self.model
                        .solve(&pose, &joints_row(&previous, i), &options)
                        .map_err(|e| to_py(e, &context))
                })
                .collect::<PyResult<Vec<_>>>()
        })?;
        let joints = Array2::from_shape_fn((n, 7), |(i, j)| solutions[i].joints[j]);
        let cs = Array2::from_shape_fn((n, 3), |(i, k)| cs_row(&solutions[i].cs)[k]);
        let out = PyDict::new(py);
        out.set_item("joints", joints.into_pyarray(py))?;
        out.set_item(
            "psi",
            Array1::from_iter(solutions.iter().map(|s| s.psi)).into_pyarray(py),
        )?;
        out.set_item("cs", cs.into_pyarray(py))?;
        out.set_item(
            "previous_psi",
            Array1::from_iter(solutions.iter().map(|s| s.previous_psi)).into_pyarray(py),
        )?;
        out.set_item(
            "psi_changed",
            Array1::from_iter(solutions.iter().map(|s| s.psi_changed)).into_pyarray(py),
        )?;
        out.set_item(
            "cs_switched",
            Array1::from_iter(solutions.iter().map(|s| s.cs_switched)).into_pyarray(py),
        )?;
        Ok(out)
    }

    /// Cubic PTP motion from `start` (7,) to `end` (7,) within the joint speed limits scaled by
    /// `speed_scale`, sampled at `rate_hz`: returns times (M,) and joints (M, 7).
    #[pyo3(signature = (start, end, rate_hz, speed_scale = 1.0))]
    fn ptp<'py>(
        &self,
        py: Python<'py>,
        start: PyReadonlyArrayDyn<'py, f64>,
        end: PyReadonlyArrayDyn<'py, f64>,
        rate_hz: f64,
        speed_scale: f64,
    ) -> PyResult<VectorAndMatrix<'py>> {
        let read = |name: &str, a: &ArrayViewD<'_, f64>| -> PyResult<Joints> {
            if a.shape() != [7] {
                return Err(invalid(
                    &format!("{name}.shape"),
                    format!("{:?}", a.shape()),
                    "(7,)",
                ));
            }
            Ok(std::array::from_fn(|j| a[[j]]))
        };
        let start = read("start", &start.as_array())?;
        let end = read("end", &end.as_array())?;
        let limits = TrajectoryLimits {
            speed_scale,
            ..TrajectoryLimits::default()
        };
        let samples = compute(py, || {
            let segment = arm::JointTrajectory::ptp(&self.model, &start, &end, &limits)
                .map_err(|e| to_py(e, ""))?;
            arm::PtpPath {
                segments: vec![segment],
            }
            .sample(rate_hz)
            .map_err(|e| to_py(e, ""))
        })?;
        let times = Array1::from_iter(samples.iter().map(|s| s.0));
        let joints = Array2::from_shape_fn((samples.len(), 7), |(i, j)| samples[i].1[j]);
        Ok((times.into_pyarray(py), joints.into_pyarray(py)))
    }

    /// The home joints used by the validation paths (tool pointing down above the workspace).
    fn home<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let q = self.model.home().map_err(|e| to_py(e, "home"))?;
        Ok(Array1::from(q.to_vec()).into_pyarray(py))
    }
}

/// A tool pose (4, 4) pointing straight down at (x, y, z), turned by `yaw` about base Z.
#[pyfunction]
#[pyo3(signature = (x, y, z, yaw = 0.0))]
fn tool_down_pose<'py>(
    py: Python<'py>,
    x: f64,
    y: f64,
    z: f64,
    yaw: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    for (name, v) in [("x", x), ("y", y), ("z", z), ("yaw", yaw)] {
        if !v.is_finite() {
            return Err(invalid(name, v, "a finite number"));
        }
    }
    let m = arm::tool_down_pose(nalgebra::Vector3::new(x, y, z), yaw).to_homogeneous();
    Ok(Array2::from_shape_fn((4, 4), |(r, c)| m[(r, c)]).into_pyarray(py))
}

/// Runs the arm validation (both thesis paths) and returns the report as JSON. `replay`
/// chooses the second model: `kinematic` (URDF forward kinematics and IK read-back),
/// `sim-dynamic` (the simulated arm with joint motors) or `sim-kinematic` (the simulated arm
/// driven exactly along the plan).
#[pyfunction]
#[pyo3(signature = (sample_rate_hz = 100.0, policy = "midpoint", speed_scale = 1.0, replay = "kinematic"))]
fn validate_arm_json(
    py: Python<'_>,
    sample_rate_hz: f64,
    policy: &str,
    speed_scale: f64,
    replay: &str,
) -> PyResult<String> {
    let policy = policy_from(policy)?;
    let mode = match replay {
        "kinematic" => None,
        "sim-dynamic" => Some(sim::ArmMode::Dynamic),
        "sim-kinematic" => Some(sim::ArmMode::Kinematic),
        other => {
            return Err(invalid(
                "replay",
                format!("{other:?}"),
                "\"kinematic\", \"sim-dynamic\" or \"sim-kinematic\"",
            ))
        }
    };
    compute(py, || {
        let model = ArmModel::iiwa14();
        let mut config =
            validation::ValidationConfig::for_arm(&model).map_err(|e| to_py(e, "config"))?;
        config.sample_rate_hz = sample_rate_hz;
        config.solve.policy = policy;
        config.trajectory.speed_scale = speed_scale;
        let report = match mode {
            None => {
                let mut replay =
                    validation::KinematicReplay::urdf(&model).map_err(|e| to_py(e, "replay"))?;
                validation::validate_arm(&model, &config, &mut replay)
            }
            Some(mode) => {
                let mut replay =
                    sim::SimulatedArmReplay::new(&model, &sim::PhysicsConfig::default(), mode)
                        .map_err(|e| InvalidInputError::new_err(e.to_string()))?;
                validation::validate_arm(&model, &config, &mut replay)
            }
        }
        .map_err(|e| to_py(e, "validation"))?;
        serde_json::to_string(&report)
            .map_err(|e| InternalError::new_err(format!("report serialisation: {e}")))
    })
}

/// Times the analytic full solve against a numerical Levenberg-Marquardt IK on the same
/// reachable poses, in the same run. Returns the report as JSON and as text.
#[pyfunction]
#[pyo3(signature = (poses = 10_000, seed = arm::benchmark::DEFAULT_SEED, repeats = 5))]
fn bench_ik(py: Python<'_>, poses: usize, seed: u64, repeats: usize) -> PyResult<(String, String)> {
    compute(py, || {
        let model = ArmModel::iiwa14();
        let config = arm::IkBenchmarkConfig {
            poses,
            seed,
            repeats,
            ..arm::IkBenchmarkConfig::default()
        };
        let report = arm::run_ik_benchmark(&model, &config).map_err(|e| to_py(e, "bench ik"))?;
        let json = serde_json::to_string(&report)
            .map_err(|e| InternalError::new_err(format!("report serialisation: {e}")))?;
        Ok((json, report.to_string()))
    })
}

fn object_cache(cache_dir: Option<&str>) -> objects::DecompositionCache {
    match cache_dir {
        Some(dir) => objects::DecompositionCache::new(dir),
        None => objects::DecompositionCache::default_location(),
    }
}

fn object_err(error: objects::ObjectError) -> PyErr {
    ObjectError::new_err(error.to_string())
}

/// The built-in objects as a JSON list of summaries (mesh objects go through the cache).
#[pyfunction]
#[pyo3(signature = (cache_dir = None))]
fn objects_list_json(py: Python<'_>, cache_dir: Option<&str>) -> PyResult<String> {
    compute(py, || {
        let cache = object_cache(cache_dir);
        let list = objects::report::list_builtin(Some(&cache)).map_err(object_err)?;
        serde_json::to_string(&list)
            .map_err(|e| InternalError::new_err(format!("report serialisation: {e}")))
    })
}

/// Imports a mesh file (OBJ or STL): load, validate, decompose (cached) and summarise.
/// `params_json` holds V-HACD parameters to override (unknown keys are refused).
#[pyfunction]
#[pyo3(signature = (path, unit_scale = 1.0, material = "plastic", params_json = None, cache_dir = None))]
fn objects_import_json(
    py: Python<'_>,
    path: &str,
    unit_scale: f64,
    material: &str,
    params_json: Option<&str>,
    cache_dir: Option<&str>,
) -> PyResult<String> {
    let material = objects::Material::by_name(material).ok_or_else(|| {
        let names: Vec<String> = objects::Material::presets()
            .into_iter()
            .map(|m| m.name)
            .collect();
        invalid(
            "material",
            format!("{material:?}"),
            &format!("one of {}", names.join(", ")),
        )
    })?;
    let params: objects::VhacdParams = match params_json {
        Some(text) => serde_json::from_str(text)
            .map_err(|e| invalid("vhacd parameters", text, &format!("valid parameters ({e})")))?,
        None => objects::VhacdParams::default(),
    };
    let options = objects::LoadOptions {
        unit_scale,
        ..objects::LoadOptions::default()
    };
    compute(py, || {
        let cache = object_cache(cache_dir);
        let report = objects::report::import_mesh(
            std::path::Path::new(path),
            &options,
            material,
            params,
            Some(&cache),
        )
        .map_err(object_err)?;
        serde_json::to_string(&report)
            .map_err(|e| InternalError::new_err(format!("report serialisation: {e}")))
    })
}

/// Complete V-HACD parameters from a JSON object of overrides (the defaults fill the rest);
/// unknown keys and out-of-range values are refused, naming the key.
#[pyfunction]
fn vhacd_params_json(overrides: &str) -> PyResult<String> {
    let mut value = serde_json::to_value(objects::VhacdParams::default())
        .map_err(|e| InternalError::new_err(e.to_string()))?;
    let given: serde_json::Map<String, serde_json::Value> = serde_json::from_str(overrides)
        .map_err(|e| {
            invalid(
                "vhacd parameters",
                overrides,
                &format!("a JSON object ({e})"),
            )
        })?;
    if let Some(target) = value.as_object_mut() {
        for (key, v) in given {
            if !target.contains_key(&key) {
                let known: Vec<&String> = target.keys().collect();
                return Err(invalid(
                    "vhacd parameter",
                    format!("{key:?}"),
                    &format!("one of {known:?}"),
                ));
            }
            target.insert(key, v);
        }
    }
    let params: objects::VhacdParams = serde_json::from_value(value).map_err(|e| {
        invalid(
            "vhacd parameters",
            overrides,
            &format!("valid values ({e})"),
        )
    })?;
    params
        .validate()
        .map_err(|e| invalid("vhacd parameters", overrides, &e.to_string()))?;
    serde_json::to_string(&params).map_err(|e| InternalError::new_err(e.to_string()))
}

fn sim_err(error: sim::SimError) -> PyErr {
    match error {
        sim::SimError::InvalidParameter { .. } => InvalidInputError::new_err(error.to_string()),
        other => SimulationError::new_err(other.to_string()),
    }
}

fn to_json<T: serde::Serialize>(value: &T) -> PyResult<String> {
    serde_json::to_string(value)
        .map_err(|e| InternalError::new_err(format!("report serialisation: {e}")))
}

/// Physics parameters from a JSON object of overrides ([`sim::PhysicsConfig::from_json`]);
/// `None`: the defaults.
fn physics_config(overrides: Option<&str>) -> PyResult<sim::PhysicsConfig> {
    overrides.map_or_else(
        || Ok(sim::PhysicsConfig::default()),
        |text| sim::PhysicsConfig::from_json(text).map_err(sim_err),
    )
}

/// Times the arm scene (both arm modes) for `steps` physics steps; JSON report.
/// `physics_json`: overrides of the physics parameters ([`physics_config`]).
#[pyfunction]
#[pyo3(signature = (steps = 5000, physics_json = None))]
fn bench_physics_json(py: Python<'_>, steps: u64, physics_json: Option<&str>) -> PyResult<String> {
    let physics = physics_config(physics_json)?;
    compute(py, || {
        let report = sim::benchmark::run_physics_benchmark(&physics, steps).map_err(sim_err)?;
        to_json(&report)
    })
}

/// The hold validation: scripted top-down grasp, lift and hold of every built-in object;
/// JSON report with one row per object. `physics_json`: overrides of the physics parameters
/// ([`physics_config`]), to check a setting against the report before adopting it.
#[pyfunction]
#[pyo3(signature = (physics_json = None))]
fn validate_hold_json(py: Python<'_>, physics_json: Option<&str>) -> PyResult<String> {
    let physics = physics_config(physics_json)?;
    compute(py, || {
        let report = run_hold_validation(&physics, &HoldOptions::default());
        to_json(&report)
    })
}

/// The empty close of the simulated gripper against the reference curve of thesis eq. 4.4.4;
/// JSON report with the RMSE per link.
#[pyfunction]
#[pyo3(signature = (speed = 255, force = 128))]
fn validate_gripper_json(py: Python<'_>, speed: u8, force: u8) -> PyResult<String> {
    compute(py, || {
        let physics = sim::PhysicsConfig::default();
        let gripper = sim::GripperBodyConfig::default();
        let empty = run_empty_close(&physics, &gripper, speed, force).map_err(sim_err)?;
        let specs = objects::builtin_objects();
        let mut closings = Vec::new();
        for (case, name, rotation) in closing_cases() {
            let spec = specs
                .iter()
                .find(|s| s.name == name)
                .ok_or_else(|| InternalError::new_err(format!("built-in object {name} missing")))?;
            let model = spec.build(None).map_err(object_err)?;
            let mut report =
                run_closing(&physics, &gripper, &case, &model, &rotation, speed, force)
                    .map_err(sim_err)?;
            // Every 50 ms is plenty for plots; the test keeps the 10 ms curves.
            report.joint_curves = report.joint_curves.into_iter().step_by(5).collect();
            closings.push(report);
        }
        let mut value =
            serde_json::to_value(&empty).map_err(|e| InternalError::new_err(e.to_string()))?;
        value["closings"] =
            serde_json::to_value(&closings).map_err(|e| InternalError::new_err(e.to_string()))?;
        to_json(&value)
    })
}

/// The summary of an episode log (MCAP file): channels, message counts, duration and
/// metadata, as JSON. A missing, truncated, corrupt or non-MCAP file raises `LogError`.
#[pyfunction]
fn mcap_summary_json(py: Python<'_>, path: &str) -> PyResult<String> {
    compute(py, || {
        let log = grasp_core::log::EpisodeLog::open(path)
            .map_err(|e| LogError::new_err(e.to_string()))?;
        to_json(&log.summary())
    })
}

// --- Camera and perception (issue 4) ---

/// A table with one built-in object at `(x, y, yaw)` and the default top-down camera (noise
/// from `noise_seed` when given).
fn camera_scene(
    object: &str,
    x: f64,
    y: f64,
    yaw: f64,
    noise_seed: Option<u64>,
) -> PyResult<(sim::World, grasp_core::camera::DepthCamera)> {
    use grasp_core::camera::{CameraConfig, DepthCamera, DepthNoise};
    for (name, v) in [("x", x), ("y", y), ("yaw", yaw)] {
        if !v.is_finite() {
            return Err(invalid(name, v, "finite"));
        }
    }
    let spec = objects::builtin_objects()
        .into_iter()
        .find(|s| s.name == object)
        .ok_or_else(|| invalid("object", object, "a built-in object name (objects list)"))?;
    let model = spec.build(None).map_err(object_err)?;
    let mut world = sim::World::new(&sim::PhysicsConfig::default()).map_err(sim_err)?;
    sim::Table::add(&mut world, [0.6, 0.0], [1.2, 1.0, 0.05], 0.0).map_err(sim_err)?;
    let pose = Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, 0.0),
        nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw),
    );
    sim::SimObject::add(&mut world, &model, &pose).map_err(sim_err)?;
    let mut config = CameraConfig::default();
    if let Some(seed) = noise_seed {
        config.noise = DepthNoise::kinect_like(seed);
    }
    let camera = DepthCamera::new(config).map_err(|e| InvalidInputError::new_err(e.to_string()))?;
    Ok((world, camera))
}

/// Depth image (256 x 256 float32, m along the optical axis, NaN = no reading) of the default
/// top-down camera over a table with built-in `object` at `(x, y, yaw)`; Kinect-like noise
/// when `noise_seed` is given.
#[pyfunction]
#[pyo3(signature = (object, x = 0.6, y = 0.0, yaw = 0.0, noise_seed = None))]
fn render_depth<'py>(
    py: Python<'py>,
    object: &str,
    x: f64,
    y: f64,
    yaw: f64,
    noise_seed: Option<u64>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let image = compute(py, || {
        let (world, mut camera) = camera_scene(object, x, y, yaw, noise_seed)?;
        Ok(camera.capture(&world))
    })?;
    let (w, h) = (image.width() as usize, image.height() as usize);
    let array = Array2::from_shape_vec((h, w), image.into_vec())
        .map_err(|e| InternalError::new_err(e.to_string()))?;
    Ok(array.into_pyarray(py))
}

/// Perception of the scene of `render_depth`: JSON with `status` (`ok` or the degeneracy),
/// `blobs` and `estimate` (height, position, yaw, outline, ...) or null.
#[pyfunction]
#[pyo3(signature = (object, x = 0.6, y = 0.0, yaw = 0.0, noise_seed = None, points = 32))]
fn perceive_json(
    py: Python<'_>,
    object: &str,
    x: f64,
    y: f64,
    yaw: f64,
    noise_seed: Option<u64>,
    points: usize,
) -> PyResult<String> {
    compute(py, || {
        let (world, mut camera) = camera_scene(object, x, y, yaw, noise_seed)?;
        let config = grasp_core::perception::PerceptionConfig {
            points,
            ..Default::default()
        };
        let image = camera.capture(&world);
        let p = grasp_core::perception::perceive(&camera, &image, &config)
            .map_err(|e| InvalidInputError::new_err(e.to_string()))?;
        to_json(&p)
    })
}

/// Times the 256 x 256 depth frame of the grasp scene on one thread and on all cores, and
/// perception on it, over `frames` frames; JSON report.
#[pyfunction]
#[pyo3(signature = (frames = 500))]
fn bench_camera_json(py: Python<'_>, frames: usize) -> PyResult<String> {
    compute(py, || {
        let report =
            grasp_core::camera::benchmark::run_camera_benchmark(frames).map_err(sim_err)?;
        to_json(&report)
    })
}

/// Native core of trigrasp.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_class::<Arm>()?;
    m.add_class::<task::PyTaskEnvironments>()?;
    m.add_class::<task::PyGraspBatch>()?;
    m.add_class::<pool::PyGraspPool>()?;
    m.add_function(wrap_pyfunction!(task::evaluate_scripted_json, m)?)?;
    m.add_function(wrap_pyfunction!(task::replay_json, m)?)?;
    m.add_function(wrap_pyfunction!(rerun::render_episodes_json, m)?)?;
    m.add_class::<policy::PyNativePolicy>()?;
    m.add_function(wrap_pyfunction!(policy::evaluate_policy_json, m)?)?;
    m.add_function(wrap_pyfunction!(policy::scripted_actions, m)?)?;
    m.add_function(wrap_pyfunction!(validate_arm_json, m)?)?;
    m.add_function(wrap_pyfunction!(tool_down_pose, m)?)?;
    m.add_function(wrap_pyfunction!(bench_ik, m)?)?;
    m.add_function(wrap_pyfunction!(objects_list_json, m)?)?;
    m.add_function(wrap_pyfunction!(objects_import_json, m)?)?;
    m.add_function(wrap_pyfunction!(vhacd_params_json, m)?)?;
    m.add_function(wrap_pyfunction!(bench_physics_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_hold_json, m)?)?;
    m.add_function(wrap_pyfunction!(validate_gripper_json, m)?)?;
    m.add_function(wrap_pyfunction!(mcap_summary_json, m)?)?;
    m.add_function(wrap_pyfunction!(render_depth, m)?)?;
    m.add_function(wrap_pyfunction!(perceive_json, m)?)?;
    m.add_function(wrap_pyfunction!(bench_camera_json, m)?)?;
    m.add("SimulationError", py.get_type::<SimulationError>())?;
    m.add("ObjectError", py.get_type::<ObjectError>())?;
    m.add("LogError", py.get_type::<LogError>())?;
    m.add("PolicyFileError", py.get_type::<PolicyFileError>())?;
    m.add("TriGraspError", py.get_type::<TriGraspError>())?;
    m.add("KinematicsError", py.get_type::<KinematicsError>())?;
    m.add("InvalidInputError", py.get_type::<InvalidInputError>())?;
    m.add("OutOfReachError", py.get_type::<OutOfReachError>())?;
    m.add("SingularityError", py.get_type::<SingularityError>())?;
    m.add("JointLimitError", py.get_type::<JointLimitError>())?;
    m.add("NoFeasiblePsiError", py.get_type::<NoFeasiblePsiError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
