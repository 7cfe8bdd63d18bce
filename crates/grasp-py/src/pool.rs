//! Binding of the asynchronous pool of grasping environments
//! ([`grasp_core::task::GraspPool`], EnvPool's send / recv model).
//!
//! `recv` waits without the GIL; its arrays take over the buffers the core wrote (no copy).

use std::sync::Mutex;

use grasp_core::task::{GraspPool, PoolStep, TaskConfig};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use pyo3::PyClassInitializer;

use crate::convert::obs_array;
use crate::errors::{compute, task_err, InvalidInputError};
use crate::task::{
    check_record_dir, close_environments, infos_dict, with_open, PyTaskEnvironments,
};

/// Grasping environments stepped asynchronously by native worker threads.
///
/// `send(actions, env_ids)` queues actions; `recv()` returns the first `batch_size`
/// environments to finish, as (observations, rewards, terminated, truncated, infos) with
/// `infos["env_id"]` naming each row's environment. Environment i is seeded `seed + i` and
/// follows exactly the trajectory it would in a `GraspBatch`; finished episodes reset on the
/// environment's next step (Gymnasium's next-step autoreset). `threads` 0 starts one worker
/// per core; `batch_size` 0 means `num_envs`.
#[pyclass(module = "trigrasp._native", name = "GraspPool", extends = PyTaskEnvironments)]
pub(crate) struct PyGraspPool {
    /// `None` once closed.
    inner: Mutex<Option<GraspPool>>,
    num_envs: usize,
    batch_size: usize,
    threads: usize,
    observation_dim: usize,
    action_dim: usize,
}

impl PyGraspPool {
    /// Runs `f` on the open pool.
    fn with_pool<R>(&self, f: impl FnOnce(&mut GraspPool) -> PyResult<R>) -> PyResult<R> {
        with_open(&self.inner, "pool", f)
    }
}

#[pymethods]
impl PyGraspPool {
    #[new]
    #[pyo3(signature = (config_json = "{}", num_envs = 1, batch_size = 0, seed = 0, threads = 0))]
    fn new(
        py: Python<'_>,
        config_json: &str,
        num_envs: usize,
        batch_size: usize,
        seed: u64,
        threads: usize,
    ) -> PyResult<PyClassInitializer<Self>> {
        let config = TaskConfig::from_json(config_json).map_err(task_err)?;
        let batch_size = if batch_size == 0 {
            num_envs
        } else {
            batch_size
        };
        let pool = compute(py, move || {
            GraspPool::new(config, num_envs, batch_size, seed, threads).map_err(task_err)
        })?;
        let base = PyTaskEnvironments::describe(pool.config(), pool.models(), pool.len());
        let pool = PyGraspPool {
            num_envs: pool.len(),
            batch_size: pool.batch_size(),
            threads: pool.threads(),
            observation_dim: pool.observation_dim(),
            action_dim: pool.action_dim(),
            inner: Mutex::new(Some(pool)),
        };
        Ok(PyClassInitializer::from(base).add_subclass(pool))
    }

    /// Rows per `recv`.
    #[getter]
    fn batch_size(&self) -> usize {
        self.batch_size
    }

    /// Worker threads.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Environments sent and not yet received.
    fn in_flight(&self) -> PyResult<usize> {
        self.with_pool(|pool| Ok(pool.in_flight()))
    }

    /// Records every `every`-th episode of each environment to the folder `dir` as MCAP;
    /// `None` stops. Refused while environments are in flight.
    #[pyo3(signature = (dir, every = 1))]
    fn record(&self, dir: Option<std::path::PathBuf>, every: u64) -> PyResult<()> {
        check_record_dir(dir.as_deref())?;
        self.with_pool(|pool| pool.record_episodes(dir, every).map_err(task_err))
    }

    /// Resets every environment (environment i re-seeded `seed + i` when given); the first
    /// observations come back through `recv`. Waits for environments in flight first.
    #[pyo3(signature = (seed = None))]
    fn async_reset(&self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        compute(py, || {
            self.with_pool(|pool| pool.async_reset(seed).map_err(task_err))
        })
    }

    /// Queues `actions` ([K, action_dim] float32 in [-1, 1]) for the environments `env_ids`
    /// ([K] int64, each idle and at most once).
    fn send<'py>(
        &self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
        env_ids: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<()> {
        let ids = env_ids.as_array();
        let shape = actions.shape().to_vec();
        if shape != [ids.len(), self.action_dim] {
            return Err(InvalidInputError::new_err(format!(
                "invalid input: actions.shape = {shape:?}; expected ({}, {}) for {} env_ids",
                ids.len(),
                self.action_dim,
                ids.len()
            )));
        }
        let mut indices = Vec::with_capacity(ids.len());
        for (k, &id) in ids.iter().enumerate() {
            let index = usize::try_from(id).map_err(|_| {
                InvalidInputError::new_err(format!(
                    "invalid input: env_ids[{k}] = {id}; expected [0, {})",
                    self.num_envs
                ))
            })?;
            indices.push(index);
        }
        let flat: Vec<f32> = actions.as_array().iter().copied().collect();
        compute(py, || {
            self.with_pool(|pool| pool.send(&indices, &flat).map_err(task_err))
        })
    }

    /// Stops the worker threads (each after the environment it is stepping) and releases the
    /// environments now rather than when the object is collected. Idempotent; every other
    /// call afterwards raises `TriGraspError`.
    fn close(&self, py: Python<'_>) {
        close_environments(py, &self.inner);
    }

    /// Whether `close()` has been called.
    #[getter]
    fn closed(&self) -> bool {
        self.inner.lock().is_ok_and(|g| g.is_none())
    }

    /// Waits for the next `batch_size` environments; returns (observations, rewards,
    /// terminated, truncated, infos) with `infos["env_id"]` (int64), `infos["reset"]` and
    /// `infos["step_seconds"]` (each row's worker time, s).
    #[allow(clippy::type_complexity)]
    fn recv<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyDict>,
    )> {
        let out: PoolStep = compute(py, || self.with_pool(|pool| pool.recv().map_err(task_err)))?;
        let rows = out.env_ids.len();
        let infos = infos_dict(py, &out.infos)?;
        let ids: Vec<i64> = out.env_ids.iter().map(|&i| i as i64).collect();
        infos.set_item("env_id", ids.into_pyarray(py))?;
        infos.set_item("reset", out.reset.into_pyarray(py))?;
        infos.set_item("step_seconds", out.step_seconds.into_pyarray(py))?;
        Ok((
            obs_array(py, out.observations, rows, self.observation_dim)?,
            out.rewards.into_pyarray(py),
            out.terminated.into_pyarray(py),
            out.truncated.into_pyarray(py),
            infos,
        ))
    }
}
