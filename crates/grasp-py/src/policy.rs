//! Binding of the native policies ([`grasp_core::policy`]): a trained actor loaded from a
//! `.npz` weight file, its evaluation, and the scripted planner's actions for demonstrations.

use grasp_core::policy::{self, MlpPolicy};
use grasp_core::task::{ScriptedPlanner, TaskConfig};
use numpy::ndarray::Array2;
use numpy::prelude::*;
use numpy::{PyArray2, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::errors::{compute, policy_err, task_err, InternalError, InvalidInputError};
use crate::interrupt::interruptible;
use crate::to_python::to_python;

/// Rows of a [N, D] or [D] float32 array as one flat buffer and N.
fn rows(
    array: &PyReadonlyArrayDyn<'_, f32>,
    dim: usize,
    name: &str,
) -> PyResult<(Vec<f32>, usize)> {
    let shape = array.shape().to_vec();
    let n = match shape.as_slice() {
        [d] if *d == dim => 1,
        [n, d] if *d == dim => *n,
        _ => {
            return Err(InvalidInputError::new_err(format!(
                "invalid input: {name}.shape = {shape:?}; expected ({dim},) or (N, {dim})"
            )))
        }
    };
    let flat: Vec<f32> = array.as_array().iter().copied().collect();
    if let Some(v) = flat.iter().find(|v| !v.is_finite()) {
        return Err(InvalidInputError::new_err(format!(
            "invalid input: {name} holds {v}; expected finite values"
        )));
    }
    Ok((flat, n))
}

/// A trained deterministic actor (SB3 TD3 / DDPG `mu`, SAC mean + tanh) run natively.
///
/// `path` is a `.npz` weight file written by `trigrasp export`.
#[pyclass(module = "trigrasp._native", name = "NativePolicy", frozen)]
pub(crate) struct PyNativePolicy {
    inner: MlpPolicy,
    path: String,
}

#[pymethods]
impl PyNativePolicy {
    #[new]
    fn new(path: &str) -> PyResult<Self> {
        let inner = MlpPolicy::load(path).map_err(policy_err)?;
        Ok(PyNativePolicy {
            inner,
            path: path.to_string(),
        })
    }

    /// The weight file.
    #[getter]
    fn path(&self) -> String {
        self.path.clone()
    }

    /// Observation length.
    #[getter]
    fn observation_dim(&self) -> usize {
        self.inner.observation_dim()
    }

    /// Action length.
    #[getter]
    fn action_dim(&self) -> usize {
        self.inner.action_dim()
    }

    /// Layer widths, input first.
    #[getter]
    fn widths(&self) -> Vec<usize> {
        self.inner.widths()
    }

    /// Actions for observations ([N, D] or [D] float32); returns [N, A] float32.
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (flat, n) = rows(&obs, self.inner.observation_dim(), "obs")?;
        let out = compute(py, || self.inner.act_batch(&flat).map_err(policy_err))?;
        let a = Array2::from_shape_vec((n, self.inner.action_dim()), out)
            .map_err(|e| InternalError::new_err(format!("action buffer: {e}")))?;
        Ok(a.into_pyarray(py))
    }
}

/// Evaluates the policy in `policy_path`: `episodes` episodes of every object of the
/// configuration's set, lift-verified; a list of episode records. `progress`, `indices` (some
/// of the episodes, seeded as in the whole evaluation) and Ctrl-C as for `evaluate_scripted`.
#[pyfunction]
#[pyo3(signature = (config_json, policy_path, episodes = 5, seed = 0, progress = None, indices = None))]
pub(crate) fn evaluate_policy<'py>(
    py: Python<'py>,
    config_json: &str,
    policy_path: &str,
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
    let actor = MlpPolicy::load(policy_path).map_err(policy_err)?;
    let records = interruptible(py, progress.as_ref(), move |progress| {
        policy::evaluate_policy_subset_with_progress(
            &config,
            &actor,
            episodes,
            seed,
            indices.as_deref(),
            progress,
        )
        .map_err(policy_err)
    })?;
    to_python(py, &records)
}

/// Whether zeros are the scripted planner's action under the task configuration
/// `config_json` (residual actions, the grasp choice): `TaskConfig::zero_action_is_planner`.
#[pyfunction]
#[pyo3(signature = (config_json))]
pub(crate) fn zero_action_is_planner(config_json: &str) -> PyResult<bool> {
    let config = TaskConfig::from_json(config_json).map_err(task_err)?;
    Ok(config.zero_action_is_planner())
}

/// The scripted planner's actions for observations ([N, D] float32) under `config_json`
/// (the demonstrations of a behaviour-cloning warm start); returns [N, A] float32.
#[pyfunction]
#[pyo3(signature = (config_json, obs))]
pub(crate) fn scripted_actions<'py>(
    py: Python<'py>,
    config_json: &str,
    obs: PyReadonlyArrayDyn<'py, f32>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let config = TaskConfig::from_json(config_json).map_err(task_err)?;
    let (dim, adim) = (config.observation_dim(), config.action_dim());
    let (flat, n) = rows(&obs, dim, "obs")?;
    let planner = ScriptedPlanner::default();
    let out: Vec<f32> = flat
        .chunks_exact(dim)
        .flat_map(|o| planner.act(&config, o))
        .collect();
    let a = Array2::from_shape_vec((n, adim), out)
        .map_err(|e| InternalError::new_err(format!("action buffer: {e}")))?;
    Ok(a.into_pyarray(py))
}
