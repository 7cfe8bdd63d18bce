//! Python bindings of grasp-core (`trigrasp._native`): a thin layer that checks array shapes,
//! releases the GIL while the core computes, maps core errors to Python exceptions and hands
//! results back as numpy arrays (without a copy) and plain Python objects.
//!
//! One file per domain - `kinematics` (the `Arm` class), `task` (the batch and its base
//! class), `pool`, `policy`, `rerun`, `validation`, `benchmarks`, `objects`, `log`, `camera`,
//! `gripper` (the Modbus server of the simulated gripper) - over `errors` (exception classes and error mapping), `interrupt` (long work that Ctrl-C
//! stops and that reports its progress), `convert` (numpy arrays) and `to_python` (reports
//! as Python objects). This file only registers them.

mod benchmarks;
mod camera;
mod convert;
mod errors;
mod gripper;
mod interrupt;
mod kinematics;
mod log;
mod objects;
mod policy;
mod pool;
mod rerun;
mod task;
mod to_python;
mod validation;

use pyo3::prelude::*;

/// Native core of trigrasp.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The arm.
    m.add_class::<kinematics::Arm>()?;
    m.add_function(wrap_pyfunction!(kinematics::tool_down_pose, m)?)?;
    // The grasping task: environments, evaluation, re-runs and replays.
    m.add_class::<task::PyTaskEnvironments>()?;
    m.add_class::<task::PyGraspBatch>()?;
    m.add_class::<pool::PyGraspPool>()?;
    m.add_function(wrap_pyfunction!(task::task_config, m)?)?;
    m.add_function(wrap_pyfunction!(task::evaluate_scripted, m)?)?;
    m.add_function(wrap_pyfunction!(task::replay, m)?)?;
    m.add_function(wrap_pyfunction!(rerun::render_episodes, m)?)?;
    // Native policies.
    m.add_class::<policy::PyNativePolicy>()?;
    m.add_function(wrap_pyfunction!(policy::evaluate_policy, m)?)?;
    m.add_function(wrap_pyfunction!(policy::scripted_actions, m)?)?;
    m.add_function(wrap_pyfunction!(policy::zero_action_is_planner, m)?)?;
    // Validation reports and benchmarks.
    m.add_function(wrap_pyfunction!(validation::validate_arm, m)?)?;
    m.add_function(wrap_pyfunction!(validation::validate_hold, m)?)?;
    m.add_function(wrap_pyfunction!(validation::validate_gripper, m)?)?;
    m.add_function(wrap_pyfunction!(benchmarks::bench_ik, m)?)?;
    m.add_function(wrap_pyfunction!(benchmarks::bench_physics, m)?)?;
    m.add_function(wrap_pyfunction!(benchmarks::bench_camera, m)?)?;
    // Objects, episode logs, the camera.
    m.add_function(wrap_pyfunction!(objects::objects_list, m)?)?;
    m.add_function(wrap_pyfunction!(objects::objects_import, m)?)?;
    m.add_function(wrap_pyfunction!(objects::vhacd_params, m)?)?;
    m.add_function(wrap_pyfunction!(objects::resolve_objects, m)?)?;
    m.add_function(wrap_pyfunction!(objects::check_object_split, m)?)?;
    m.add_function(wrap_pyfunction!(objects::objects_import_sources, m)?)?;
    m.add_function(wrap_pyfunction!(log::mcap_summary, m)?)?;
    m.add_function(wrap_pyfunction!(camera::render_depth, m)?)?;
    m.add_function(wrap_pyfunction!(camera::perceive, m)?)?;
    // The simulated gripper on Modbus TCP.
    m.add_class::<gripper::PyGripperServer>()?;
    errors::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
