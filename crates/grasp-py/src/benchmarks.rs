//! Benchmarks of the native core (`grasp_tools::benchmark`): the IK solvers, physics steps and
//! depth frames with perception, each report returned as Python objects.

use grasp_core::arm::ArmModel;
use grasp_tools::benchmark::{camera, ik, physics};
use pyo3::prelude::*;

use crate::convert::physics_config;
use crate::errors::{compute, kinematics_err, sim_err};
use crate::to_python::to_python;

/// Times the analytic full solve against a numerical Levenberg-Marquardt IK on the same
/// reachable poses, in the same run. Returns the report and its text rendering.
#[pyfunction]
#[pyo3(signature = (poses = 10_000, seed = ik::DEFAULT_SEED, repeats = 5))]
pub(crate) fn bench_ik<'py>(
    py: Python<'py>,
    poses: usize,
    seed: u64,
    repeats: usize,
) -> PyResult<(Bound<'py, PyAny>, String)> {
    let report = compute(py, || {
        let model = ArmModel::iiwa14();
        let config = ik::IkBenchmarkConfig {
            poses,
            seed,
            repeats,
            ..ik::IkBenchmarkConfig::default()
        };
        ik::run_ik_benchmark(&model, &config).map_err(|e| kinematics_err(e, "bench ik"))
    })?;
    Ok((to_python(py, &report)?, report.to_string()))
}

/// Times the arm scene and the grasp scene (both arm modes) for `steps` physics steps.
/// `physics_json`: overrides of the physics parameters (a JSON object).
#[pyfunction]
#[pyo3(signature = (steps = 5000, physics_json = None))]
pub(crate) fn bench_physics<'py>(
    py: Python<'py>,
    steps: u64,
    physics_json: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let physics = physics_config(physics_json)?;
    let report = compute(py, || {
        physics::run_physics_benchmark(&physics, steps).map_err(sim_err)
    })?;
    to_python(py, &report)
}

/// Times the 256 x 256 depth frame of the grasp scene on one thread and on all cores, and
/// perception on it, over `frames` frames.
#[pyfunction]
#[pyo3(signature = (frames = 500))]
pub(crate) fn bench_camera(py: Python<'_>, frames: usize) -> PyResult<Bound<'_, PyAny>> {
    let report = compute(py, || camera::run_camera_benchmark(frames).map_err(sim_err))?;
    to_python(py, &report)
}
