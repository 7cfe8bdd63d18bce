//! Binding of the native batch of grasping environments ([`grasp_core::task::GraspBatch`]).
//!
//! The batch steps without the GIL; observations, rewards and flags come back as numpy
//! arrays that take over the buffers the core wrote (no copy).

use std::sync::{Mutex, MutexGuard};

use grasp_core::task::{
    AutoresetMode, BatchStep, Failure, GraspBatch, StepInfo, TaskConfig, TaskModels,
};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::PyClassInitializer;

use crate::convert::obs_array;
use crate::errors::{compute, task_err, InternalError, InvalidInputError, TriGraspError};
use crate::interrupt::interruptible;
use crate::to_python::to_python;

/// A batch of grasping environments stepped in parallel in native code.
///
/// `config_json` is a JSON task configuration (every key optional; unknown keys are refused);
/// environment i is seeded `seed + i`. `autoreset` is "next_step" (Gymnasium 1.x) or
/// "same_step" (SB3). `threads` 0 uses every core.
#[pyclass(module = "trigrasp._native", name = "GraspBatch", extends = PyTaskEnvironments)]
pub(crate) struct PyGraspBatch {
    /// `None` once closed.
    inner: Mutex<Option<GraspBatch>>,
    num_envs: usize,
    observation_dim: usize,
    action_dim: usize,
}

/// What every set of native environments of one configuration tells about itself (the base
/// class of `GraspBatch` and `GraspPool`): sizes, the resolved configuration, names.
#[pyclass(
    module = "trigrasp._native",
    name = "TaskEnvironments",
    subclass,
    frozen
)]
pub(crate) struct PyTaskEnvironments {
    num_envs: usize,
    observation_dim: usize,
    action_dim: usize,
    config: TaskConfig,
    object_names: Vec<String>,
}

impl PyTaskEnvironments {
    /// The description of `num_envs` environments of `config` over `models`.
    pub(crate) fn describe(config: &TaskConfig, models: &TaskModels, num_envs: usize) -> Self {
        PyTaskEnvironments {
            num_envs,
            observation_dim: config.observation_dim(),
            action_dim: config.action_dim(),
            config: config.clone(),
            object_names: models.object_names(),
        }
    }
}

#[pymethods]
impl PyTaskEnvironments {
    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.num_envs
    }

    /// Length of one observation.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.observation_dim
    }

    /// Length of one action.
    #[getter]
    fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The resolved configuration (every default filled in), as a dict.
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_python(py, &self.config)
    }

    /// Object names by index (the `object` info).
    #[getter]
    fn object_names(&self) -> Vec<String> {
        self.object_names.clone()
    }

    /// Failure reason names by code (the `failure_code` info).
    #[staticmethod]
    fn failure_names() -> Vec<&'static str> {
        Failure::ALL.iter().map(|f| f.name()).collect()
    }

    /// Lower and upper observation bounds.
    fn observation_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let (lo, hi) = grasp_core::task::observation::observation_bounds(self.observation_dim);
        (lo.into_pyarray(py), hi.into_pyarray(py))
    }
}

/// Refuses an episode-log folder that does not exist (`record(dir)` of a batch or a pool).
pub(crate) fn check_record_dir(dir: Option<&std::path::Path>) -> PyResult<()> {
    match dir {
        Some(d) if !d.is_dir() => Err(InvalidInputError::new_err(format!(
            "invalid input: record dir = {}; expected an existing folder",
            d.display()
        ))),
        _ => Ok(()),
    }
}

/// One f64 field of a step's info.
type FloatColumn = fn(&StepInfo) -> f64;

/// The infos of a step or reset as a dict of arrays (Gymnasium's vector info layout).
pub(crate) fn infos_dict<'py>(py: Python<'py>, infos: &[StepInfo]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let col_f = |f: &dyn Fn(&StepInfo) -> f64| infos.iter().map(f).collect::<Vec<f64>>();
    let col_b = |f: &dyn Fn(&StepInfo) -> bool| infos.iter().map(f).collect::<Vec<bool>>();
    let col_i = |f: &dyn Fn(&StepInfo) -> i64| infos.iter().map(f).collect::<Vec<i64>>();
    d.set_item("success", col_b(&|i| i.success).into_pyarray(py))?;
    d.set_item(
        "grasp_attempted",
        col_b(&|i| i.grasp_attempted).into_pyarray(py),
    )?;
    d.set_item("quality", col_f(&|i| i.quality).into_pyarray(py))?;
    d.set_item("epsilon", col_f(&|i| i.epsilon).into_pyarray(py))?;
    d.set_item(
        "contacts",
        col_i(&|i| i64::from(i.contacts)).into_pyarray(py),
    )?;
    d.set_item(
        "failure_code",
        col_i(&|i| i64::from(i.failure.code())).into_pyarray(py),
    )?;
    d.set_item("object", col_i(&|i| i64::from(i.object)).into_pyarray(py))?;
    d.set_item("ik_refused", col_b(&|i| i.ik_refused).into_pyarray(py))?;
    d.set_item("lifted", col_f(&|i| i.lifted).into_pyarray(py))?;
    d.set_item("sim_time", col_f(&|i| i.sim_time).into_pyarray(py))?;
    d.set_item("steps", col_i(&|i| i64::from(i.steps)).into_pyarray(py))?;
    d.set_item(
        "physics_steps",
        col_i(&|i| i.physics_steps as i64).into_pyarray(py),
    )?;
    // The reward by term and the episode's domain-randomisation draws, one f64 column each.
    let float_columns: [(&str, FloatColumn); 8] = [
        ("reward_distance", |i| i.reward.distance),
        ("reward_time", |i| i.reward.time),
        ("reward_collision", |i| i.reward.collision),
        ("reward_success", |i| i.reward.success),
        ("reward_quality", |i| i.reward.quality),
        ("object_mass_scale", |i| i.drawn.object_mass_scale),
        ("object_friction_scale", |i| i.drawn.object_friction_scale),
        ("pad_friction_scale", |i| i.drawn.pad_friction_scale),
    ];
    for (key, column) in float_columns {
        d.set_item(key, col_f(&column).into_pyarray(py))?;
    }
    let faults: Vec<String> = infos
        .iter()
        .map(|i| i.fault.clone().unwrap_or_default())
        .collect();
    d.set_item("fault", faults)?;
    let perception: Vec<&str> = infos.iter().map(|i| i.perception).collect();
    d.set_item("perception", perception)?;
    Ok(d)
}

/// The environments behind `mutex`, or an error when an earlier panic poisoned it (they are
/// then explicitly broken, never silently reused); `what` names them in the message.
pub(crate) fn lock<'a, T>(mutex: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    mutex
        .lock()
        .map_err(|_| InternalError::new_err(format!("the {what} is poisoned by an earlier panic")))
}

/// Runs `f` on the environments behind `mutex` while they are open; after `close()` an error
/// saying so (`what` names them).
pub(crate) fn with_open<T, R>(
    mutex: &Mutex<Option<T>>,
    what: &str,
    f: impl FnOnce(&mut T) -> PyResult<R>,
) -> PyResult<R> {
    match lock(mutex, what)?.as_mut() {
        Some(environments) => f(environments),
        None => Err(TriGraspError::new_err(format!(
            "the {what} is closed (close() released its environments and worker threads); \
             create a new environment"
        ))),
    }
}

/// Takes the environments out of `mutex` (also out of one an earlier panic poisoned) and drops
/// them without the GIL: dropping joins worker threads, which may be finishing a step.
pub(crate) fn close_environments<T: Send>(py: Python<'_>, mutex: &Mutex<Option<T>>) {
    let taken = mutex.lock().unwrap_or_else(|e| e.into_inner()).take();
    py.detach(move || drop(taken));
}

impl PyGraspBatch {
    /// Runs `f` on the open batch.
    fn with_batch<R>(&self, f: impl FnOnce(&mut GraspBatch) -> PyResult<R>) -> PyResult<R> {
        with_open(&self.inner, "batch", f)
    }
}

#[pymethods]
impl PyGraspBatch {
    #[new]
    #[pyo3(signature = (config_json = "{}", num_envs = 1, seed = 0, autoreset = "next_step", threads = 0))]
    fn new(
        py: Python<'_>,
        config_json: &str,
        num_envs: usize,
        seed: u64,
        autoreset: &str,
        threads: usize,
    ) -> PyResult<PyClassInitializer<Self>> {
        let mode = match autoreset {
            "next_step" => AutoresetMode::NextStep,
            "same_step" => AutoresetMode::SameStep,
            other => {
                return Err(InvalidInputError::new_err(format!(
                    "invalid input: autoreset = {other:?}; expected \"next_step\" or \"same_step\""
                )))
            }
        };
        let config = TaskConfig::from_json(config_json).map_err(task_err)?;
        let batch = compute(py, move || {
            GraspBatch::new(config, num_envs, seed, mode, threads).map_err(task_err)
        })?;
        let base = PyTaskEnvironments::describe(batch.config(), batch.models(), batch.len());
        let batch = PyGraspBatch {
            num_envs: batch.len(),
            observation_dim: batch.observation_dim(),
            action_dim: batch.action_dim(),
            inner: Mutex::new(Some(batch)),
        };
        Ok(PyClassInitializer::from(base).add_subclass(batch))
    }

    /// Records every `every`-th episode of each environment to the folder `dir` as MCAP
    /// (`env{i}_episode{n}.mcap`, Foxglove-readable, replayable); `None` stops.
    #[pyo3(signature = (dir, every = 1))]
    fn record(&self, dir: Option<std::path::PathBuf>, every: u64) -> PyResult<()> {
        check_record_dir(dir.as_deref())?;
        self.with_batch(|batch| {
            batch.record_episodes(dir, every);
            Ok(())
        })
    }

    /// Wall time of each environment's part of the last step (its step, and its reset where
    /// the step reset it), s; zeros before the first step. A step cannot end before its
    /// costliest environment has, whatever the thread count.
    fn last_step_seconds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let seconds = self.with_batch(|batch| Ok(batch.last_step_seconds().to_vec()))?;
        Ok(seconds.into_pyarray(py))
    }

    /// Every environment's state as JSON: its random stream and the episode in flight as
    /// (seed, object, actions so far). `restore` rebuilds it exactly by re-running the
    /// episodes (the simulation is deterministic); checkpoints store it.
    fn snapshot(&self, py: Python<'_>) -> PyResult<String> {
        compute(py, || {
            let snapshot = self.with_batch(|batch| batch.snapshot().map_err(task_err))?;
            serde_json::to_string(&snapshot)
                .map_err(|e| InternalError::new_err(format!("snapshot: {e}")))
        })
    }

    /// Restores a `snapshot` of a batch of the same configuration, size and autoreset
    /// mode; returns the current observations [N, D]. A snapshot that does not fit raises
    /// InvalidInputError naming the field (every environment then needs a reset).
    fn restore<'py>(
        &self,
        py: Python<'py>,
        snapshot_json: &str,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let obs = compute(py, || {
            let snapshot: grasp_core::task::BatchSnapshot = serde_json::from_str(snapshot_json)
                .map_err(|e| InvalidInputError::new_err(format!("invalid input: snapshot: {e}")))?;
            self.with_batch(|batch| batch.restore(&snapshot).map_err(task_err))
        })?;
        obs_array(py, obs, self.num_envs, self.observation_dim)
    }

    /// Releases the environments and the worker threads now rather than when the object is
    /// collected. Idempotent; every other call afterwards raises `TriGraspError`.
    fn close(&self, py: Python<'_>) {
        close_environments(py, &self.inner);
    }

    /// Whether `close()` has been called.
    #[getter]
    fn closed(&self) -> bool {
        self.inner.lock().is_ok_and(|g| g.is_none())
    }

    /// Resets every environment; returns (observations [N, D] float32, infos dict).
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray2<f32>>, Bound<'py, PyDict>)> {
        let (obs, infos) = compute(py, || {
            self.with_batch(|batch| batch.reset(seed).map_err(task_err))
        })?;
        let obs = obs_array(py, obs, self.num_envs, self.observation_dim)?;
        Ok((obs, infos_dict(py, &infos)?))
    }

    /// Steps every environment with `actions` ([N, action_dim] float32 in [-1, 1]); returns
    /// (observations, rewards, terminated, truncated, infos).
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let shape = actions.shape().to_vec();
        if shape != [self.num_envs, self.action_dim] {
            return Err(InvalidInputError::new_err(format!(
                "invalid input: actions.shape = {shape:?}; expected ({}, {})",
                self.num_envs, self.action_dim
            )));
        }
        let view = actions.as_array();
        let flat: Vec<f32> = view.iter().copied().collect();
        let out: BatchStep = compute(py, || {
            self.with_batch(|batch| batch.step(&flat).map_err(task_err))
        })?;
        let infos = infos_dict(py, &out.infos)?;
        infos.set_item("reset", out.reset.clone().into_pyarray(py))?;
        if !out.final_observations.is_empty() {
            infos.set_item(
                "final_observation",
                obs_array(
                    py,
                    out.final_observations,
                    self.num_envs,
                    self.observation_dim,
                )?,
            )?;
            infos.set_item("_final_observation", out.has_final.into_pyarray(py))?;
        }
        Ok((
            obs_array(py, out.observations, self.num_envs, self.observation_dim)?,
            out.rewards.into_pyarray(py),
            out.terminated.into_pyarray(py),
            out.truncated.into_pyarray(py),
            infos,
        ))
    }
}

/// Evaluates the scripted top-down planner: `episodes` episodes of every object of the
/// configuration's set; a list of episode records.
///
/// `indices`, when given, runs only the episodes at those positions of the whole
/// evaluation's order (episode k of object j at `episodes * j + k`), each seeded as in the
/// whole evaluation, so its record is the one the whole evaluation gives it; the records come
/// in the order of `indices`.
///
/// `progress(done, total)`, when given, is called with the episodes done about every
/// 100 ms. Ctrl-C (or an exception raised by `progress` or a signal handler) stops the
/// evaluation within a step of each episode in flight and is raised; no records are kept.
#[pyfunction]
#[pyo3(signature = (config_json = "{}", episodes = 5, seed = 0, progress = None, indices = None))]
pub(crate) fn evaluate_scripted<'py>(
    py: Python<'py>,
    config_json: &str,
    episodes: usize,
    seed: u64,
    progress: Option<Bound<'py, PyAny>>,
    indices: Option<Vec<usize>>,
) -> PyResult<Bound<'py, PyAny>> {
    if !(1..=100_000).contains(&episodes) {
        return Err(InvalidInputError::new_err(format!(
            "invalid input: episodes = {episodes}; expected [1, 100000]"
        )));
    }
    let config = TaskConfig::from_json(config_json).map_err(task_err)?;
    let records = interruptible(py, progress.as_ref(), move |progress| {
        let planner = grasp_core::task::ScriptedPlanner::default();
        let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
        grasp_core::task::evaluate_subset_with_progress(
            &config,
            episodes,
            seed,
            indices.as_deref(),
            &act,
            progress,
        )
        .map_err(task_err)
    })?;
    to_python(py, &records)
}

/// The whole task configuration that the JSON overrides `config_json` stand for: parsed and
/// validated as the environments do, every default filled in, as a dict (what
/// `GraspBatch(config_json).config` holds, without building environments).
#[pyfunction]
#[pyo3(signature = (config_json = "{}"))]
pub(crate) fn task_config<'py>(py: Python<'py>, config_json: &str) -> PyResult<Bound<'py, PyAny>> {
    let config = TaskConfig::from_json(config_json).map_err(task_err)?;
    to_python(py, &config)
}

/// Re-simulates the episode log at `path` from its seed and actions and compares every
/// observation and reward bit for bit; the report.
#[pyfunction]
pub(crate) fn replay(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Bound<'_, PyAny>> {
    let report = compute(py, move || {
        grasp_core::task::replay(&path).map_err(task_err)
    })?;
    to_python(py, &report)
}
