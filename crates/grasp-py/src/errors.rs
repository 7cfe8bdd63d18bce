//! The exception classes of the native core and the mapping of every core error onto them;
//! [`compute`], which runs native work without the GIL and turns a panic into
//! [`InternalError`] instead of aborting Python.

use std::panic::{catch_unwind, AssertUnwindSafe};

use grasp_core::arm::KinematicsError as CoreKinematicsError;
use grasp_core::camera::CameraError;
use grasp_core::objects;
use grasp_core::policy::PolicyError;
use grasp_core::sim::SimError;
use grasp_core::task::TaskError;
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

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
    GripperServerError,
    TriGraspError,
    "The gripper's Modbus server could not listen on its address, or was used after close()."
);
create_exception!(
    _native,
    InternalError,
    PyRuntimeError,
    "A bug inside the native core (a Rust panic), caught before it could abort Python."
);

/// Adds every exception class to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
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
    m.add("GripperServerError", py.get_type::<GripperServerError>())?;
    m.add("InternalError", py.get_type::<InternalError>())?;
    Ok(())
}

/// Maps a kinematics error to the matching Python exception, prefixed with where it happened.
pub(crate) fn kinematics_err(error: CoreKinematicsError, context: &str) -> PyErr {
    let message = if context.is_empty() {
        error.to_string()
    } else {
        format!("{context}: {error}")
    };
    match error {
        CoreKinematicsError::InvalidInput { .. } | CoreKinematicsError::Model(_) => {
            InvalidInputError::new_err(message)
        }
        CoreKinematicsError::OutOfReach { .. } => OutOfReachError::new_err(message),
        CoreKinematicsError::ShoulderSingularity { .. }
        | CoreKinematicsError::WristSingularity { .. } => SingularityError::new_err(message),
        CoreKinematicsError::JointLimit { .. } => JointLimitError::new_err(message),
        CoreKinematicsError::NoFeasiblePsi { .. } => NoFeasiblePsiError::new_err(message),
    }
}

/// Maps a simulation error: a parameter out of range is invalid input, the rest a fault.
pub(crate) fn sim_err(error: SimError) -> PyErr {
    match error {
        SimError::InvalidParameter { .. } => InvalidInputError::new_err(error.to_string()),
        other => SimulationError::new_err(other.to_string()),
    }
}

/// Maps an object error.
pub(crate) fn object_err(error: objects::ObjectError) -> PyErr {
    ObjectError::new_err(error.to_string())
}

/// Maps an object source error: a field out of range is invalid input, the rest (a file
/// that cannot be read, a clash, a changed file, a shared file) an object error.
pub(crate) fn source_err(error: objects::SourceError) -> PyErr {
    match error {
        objects::SourceError::Invalid { .. } => InvalidInputError::new_err(error.to_string()),
        other => ObjectError::new_err(other.to_string()),
    }
}

/// Maps a camera error: a parameter out of range is invalid input.
pub(crate) fn camera_err(error: CameraError) -> PyErr {
    match error {
        CameraError::InvalidParameter { .. } => InvalidInputError::new_err(error.to_string()),
        other => TriGraspError::new_err(other.to_string()),
    }
}

/// Maps a task error onto the exception of the layer it came from.
pub(crate) fn task_err(error: TaskError) -> PyErr {
    match error {
        TaskError::InvalidParameter { .. } | TaskError::Config(_) | TaskError::Snapshot(_) => {
            InvalidInputError::new_err(error.to_string())
        }
        TaskError::Object(e) => ObjectError::new_err(e.to_string()),
        TaskError::Source(e) => source_err(e),
        TaskError::Sim(e) => sim_err(e),
        TaskError::Kinematics(e) => kinematics_err(e, "task"),
        TaskError::Log(e) => LogError::new_err(e.to_string()),
        TaskError::Camera(e) => camera_err(e),
        TaskError::Internal(_) => InternalError::new_err(error.to_string()),
        TaskError::Cancelled(_) => cancelled_err(error),
    }
}

/// Maps a policy error: task errors as [`task_err`], bad observations as invalid input, the
/// rest as a problem of the weight file.
pub(crate) fn policy_err(error: PolicyError) -> PyErr {
    match error {
        PolicyError::Task(e) => task_err(e),
        PolicyError::Input(_) => InvalidInputError::new_err(error.to_string()),
        other => PolicyFileError::new_err(other.to_string()),
    }
}

/// The error of native work stopped by its `Progress`. [`interruptible`] raises the
/// interrupt that cancelled the work in its place, so this reaches Python only from work
/// cancelled some other way.
///
/// [`interruptible`]: crate::interrupt::interruptible
pub(crate) fn cancelled_err(error: impl std::fmt::Display) -> PyErr {
    pyo3::exceptions::PyKeyboardInterrupt::new_err(error.to_string())
}

/// `InvalidInputError` in the core's wording: `invalid input: <field> = <value>; expected ...`.
pub(crate) fn invalid(field: &str, value: impl std::fmt::Display, expected: &str) -> PyErr {
    InvalidInputError::new_err(format!(
        "invalid input: {field} = {value}; expected {expected}"
    ))
}

/// Runs `work` without the GIL and turns a panic into `InternalError`.
pub(crate) fn compute<T: Send>(
    py: Python<'_>,
    work: impl FnOnce() -> PyResult<T> + Send,
) -> PyResult<T> {
    py.detach(|| catch_unwind(AssertUnwindSafe(work)))
        .unwrap_or_else(|panic| Err(panic_error(&panic)))
}

/// The `InternalError` of a panic caught in native work, with the panic's message.
pub(crate) fn panic_error(panic: &Box<dyn std::any::Any + Send>) -> PyErr {
    let what = panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "unknown panic".into());
    InternalError::new_err(format!(
        "internal error in the native core (please report): {what}"
    ))
}
