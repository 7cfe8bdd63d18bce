//! Validation reports: the arm validation (plan against a replay), the hold validation in
//! physics and the gripper's empty and object closes, each returned as Python objects.
//! Each runs interruptibly (`crate::interrupt`): Ctrl-C stops it and is raised, and
//! `progress(done, total)`, when given, is called as it goes.

use grasp_core::arm::ArmModel;
use grasp_core::objects;
use grasp_core::sim;
use grasp_tools::validation::arm::{
    validate_arm as run_arm_validation, KinematicReplay, ValidationConfig,
};
use grasp_tools::validation::gripper::{closing_cases, run_closing, run_empty_close};
use grasp_tools::validation::hold::{run_hold_validation_with_progress, HoldOptions};
use pyo3::prelude::*;

use crate::convert::physics_config;
use crate::errors::{
    cancelled_err, invalid, kinematics_err, object_err, sim_err, InternalError, InvalidInputError,
};
use crate::interrupt::interruptible;
use crate::kinematics::policy_from;
use crate::to_python::to_python;

/// Runs the arm validation (both thesis paths) and returns the report. `replay` chooses the
/// second model: `kinematic` (URDF forward kinematics and IK read-back), `sim-dynamic` (the
/// simulated arm with joint motors) or `sim-kinematic` (the simulated arm driven exactly
/// along the plan).
#[pyfunction]
#[pyo3(signature = (sample_rate_hz = 100.0, policy = "midpoint", speed_scale = 1.0, replay = "kinematic", progress = None))]
pub(crate) fn validate_arm<'py>(
    py: Python<'py>,
    sample_rate_hz: f64,
    policy: &str,
    speed_scale: f64,
    replay: &str,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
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
    let report = interruptible(py, progress.as_ref(), |progress| {
        // One unit: the two paths are planned and replayed in well under a second.
        progress.add_total(1);
        let model = ArmModel::iiwa14();
        let mut config =
            ValidationConfig::for_arm(&model).map_err(|e| kinematics_err(e, "config"))?;
        config.sample_rate_hz = sample_rate_hz;
        config.solve.policy = policy;
        config.trajectory.speed_scale = speed_scale;
        match mode {
            None => {
                let mut replay =
                    KinematicReplay::urdf(&model).map_err(|e| kinematics_err(e, "replay"))?;
                run_arm_validation(&model, &config, &mut replay)
            }
            Some(mode) => {
                let mut replay =
                    sim::SimulatedArmReplay::new(&model, &sim::PhysicsConfig::default(), mode)
                        .map_err(|e| InvalidInputError::new_err(e.to_string()))?;
                run_arm_validation(&model, &config, &mut replay)
            }
        }
        .map_err(|e| kinematics_err(e, "validation"))
        .inspect(|_| progress.advance(1))
    })?;
    to_python(py, &report)
}

/// The hold validation: scripted top-down grasp, lift and hold of every built-in object;
/// the report has one row per object. `physics_json`: overrides of the physics parameters
/// (a JSON object, as `PhysicsConfig::from_json` takes it), to check a setting against the
/// report before adopting it.
#[pyfunction]
#[pyo3(signature = (physics_json = None, progress = None))]
pub(crate) fn validate_hold<'py>(
    py: Python<'py>,
    physics_json: Option<&str>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let physics = physics_config(physics_json)?;
    let report = interruptible(py, progress.as_ref(), |progress| {
        run_hold_validation_with_progress(&physics, &HoldOptions::default(), progress)
            .map_err(cancelled_err)
    })?;
    to_python(py, &report)
}

/// The empty close of the simulated gripper against the reference curve of thesis eq. 4.4.4
/// (the RMSE per link), with the closings on the objects of `closing_cases` under `closings`.
#[pyfunction]
#[pyo3(signature = (speed = 255, force = 128, progress = None))]
pub(crate) fn validate_gripper<'py>(
    py: Python<'py>,
    speed: u8,
    force: u8,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let report = interruptible(py, progress.as_ref(), |progress| {
        let cases = closing_cases();
        progress.add_total(1 + cases.len() as u64);
        let physics = sim::PhysicsConfig::default();
        let gripper = sim::GripperBodyConfig::default();
        let empty = run_empty_close(&physics, &gripper, speed, force).map_err(sim_err)?;
        progress.advance(1);
        let specs = objects::builtin_objects();
        let mut closings = Vec::new();
        for (case, name, rotation) in cases {
            progress.check().map_err(cancelled_err)?;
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
            progress.advance(1);
        }
        let mut value =
            serde_json::to_value(&empty).map_err(|e| InternalError::new_err(e.to_string()))?;
        value["closings"] =
            serde_json::to_value(&closings).map_err(|e| InternalError::new_err(e.to_string()))?;
        Ok(value)
    })?;
    to_python(py, &report)
}
