//! Benchmarks of the native core (`grasp_tools::benchmark`): the IK solvers, physics steps and
//! depth frames with perception, each report returned as Python objects. Each runs
//! interruptibly (`crate::interrupt`): Ctrl-C stops it at its next check and is raised, and
//! `progress(done, total)`, when given, is called as it goes.

use grasp_core::arm::ArmModel;
use grasp_tools::benchmark::{camera, ik, physics};
use grasp_tools::Stopped;
use pyo3::prelude::*;

use crate::convert::physics_config;
use crate::errors::{cancelled_err, kinematics_err, sim_err};
use crate::interrupt::interruptible;
use crate::to_python::to_python;

/// Maps a stopped benchmark: its own error through `failed`, a cancel to the interrupt.
fn stopped_err<E: std::error::Error>(
    stopped: Stopped<E>,
    failed: impl FnOnce(E) -> PyErr,
) -> PyErr {
    match stopped {
        Stopped::Cancelled(c) => cancelled_err(c),
        Stopped::Failed(e) => failed(e),
    }
}

/// Times the analytic full solve against a numerical Levenberg-Marquardt IK on the same
/// reachable poses, in the same run. Returns the report and its text rendering.
#[pyfunction]
#[pyo3(signature = (poses = 10_000, seed = ik::DEFAULT_SEED, repeats = 5, progress = None))]
pub(crate) fn bench_ik<'py>(
    py: Python<'py>,
    poses: usize,
    seed: u64,
    repeats: usize,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<(Bound<'py, PyAny>, String)> {
    let report = interruptible(py, progress.as_ref(), |progress| {
        let model = ArmModel::iiwa14();
        let config = ik::IkBenchmarkConfig {
            poses,
            seed,
            repeats,
            ..ik::IkBenchmarkConfig::default()
        };
        ik::run_ik_benchmark_with_progress(&model, &config, progress)
            .map_err(|e| stopped_err(e, |e| kinematics_err(e, "bench ik")))
    })?;
    Ok((to_python(py, &report)?, report.to_string()))
}

/// Times the arm scene and the grasp scene (both arm modes) for `steps` physics steps.
/// `physics_json`: overrides of the physics parameters (a JSON object).
#[pyfunction]
#[pyo3(signature = (steps = 5000, physics_json = None, progress = None))]
pub(crate) fn bench_physics<'py>(
    py: Python<'py>,
    steps: u64,
    physics_json: Option<&str>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let physics = physics_config(physics_json)?;
    let report = interruptible(py, progress.as_ref(), |progress| {
        physics::run_physics_benchmark_with_progress(&physics, steps, progress)
            .map_err(|e| stopped_err(e, sim_err))
    })?;
    to_python(py, &report)
}

/// Times the 256 x 256 depth frame of the grasp scene on one thread and on all cores, and
/// perception on it, over `frames` frames.
#[pyfunction]
#[pyo3(signature = (frames = 500, progress = None))]
pub(crate) fn bench_camera<'py>(
    py: Python<'py>,
    frames: usize,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let report = interruptible(py, progress.as_ref(), |progress| {
        camera::run_camera_benchmark_with_progress(frames, progress)
            .map_err(|e| stopped_err(e, sim_err))
    })?;
    to_python(py, &report)
}
