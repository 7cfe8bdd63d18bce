//! What a [`GraspBatch`](super::GraspBatch) and a [`GraspPool`](super::GraspPool) share: N
//! environments of one configuration and one set of models, environment `i` seeded
//! `seed + i`, which of them reset at their next step, and the checks and the step of one
//! environment that both run.

use std::path::PathBuf;
use std::sync::Arc;

use super::config::TaskConfig;
use super::env::{GraspEnv, StepInfo, TaskModels};
use super::error::TaskError;

/// Most environments a batch or a pool may hold.
const MAX_ENVS: usize = 4096;

/// Most worker threads a batch or a pool may start: far beyond any machine's cores, low
/// enough that a mistyped count cannot exhaust the process's threads.
const MAX_THREADS: usize = 1024;

/// How a batch or a pool holds one environment: the batch in place, the pool boxed (it
/// travels to a worker thread and back) and absent while it is in flight.
pub(super) trait EnvSlot {
    /// The environment, when it is here.
    fn env_mut(&mut self) -> Option<&mut GraspEnv>;
}

impl EnvSlot for GraspEnv {
    fn env_mut(&mut self) -> Option<&mut GraspEnv> {
        Some(self)
    }
}

impl EnvSlot for Option<Box<GraspEnv>> {
    fn env_mut(&mut self) -> Option<&mut GraspEnv> {
        self.as_deref_mut()
    }
}

/// N environments of one configuration.
pub(super) struct EnvSet<S> {
    config: Arc<TaskConfig>,
    models: Arc<TaskModels>,
    /// One slot per environment, by index.
    pub(super) slots: Vec<S>,
    /// Which environments reset at their next step (all of them at first).
    pub(super) needs_reset: Vec<bool>,
}

/// Refuses an invalid configuration or an environment count outside [1, 4096].
pub(super) fn check_envs(config: &TaskConfig, num_envs: usize) -> Result<(), TaskError> {
    config.validate()?;
    if !(1..=MAX_ENVS).contains(&num_envs) {
        return Err(TaskError::invalid(
            "num_envs",
            num_envs,
            format!("[1, {MAX_ENVS}]"),
        ));
    }
    Ok(())
}

impl<S: EnvSlot> EnvSet<S> {
    /// Loads the models of a `config` that [`check_envs`] passed and builds `num_envs` environments, seeded
    /// `seed + i`, each put in its slot by `slot`.
    pub(super) fn build(
        config: TaskConfig,
        num_envs: usize,
        seed: u64,
        slot: impl Fn(GraspEnv) -> S,
    ) -> Result<Self, TaskError> {
        super::seeds::check_environment_seed(seed, num_envs)?;
        let models = Arc::new(TaskModels::load(&config)?);
        let config = Arc::new(config);
        let slots = (0..num_envs)
            .map(|i| {
                slot(GraspEnv::new(
                    config.clone(),
                    models.clone(),
                    seed.wrapping_add(i as u64),
                ))
            })
            .collect();
        Ok(EnvSet {
            config,
            models,
            slots,
            needs_reset: vec![true; num_envs],
        })
    }

    /// Number of environments.
    pub(super) fn len(&self) -> usize {
        self.slots.len()
    }

    /// Whether there is no environment (never: at least one).
    pub(super) fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The configuration.
    pub(super) fn config(&self) -> &TaskConfig {
        &self.config
    }

    /// The shared models.
    pub(super) fn models(&self) -> &TaskModels {
        &self.models
    }

    /// Length of one observation.
    pub(super) fn observation_dim(&self) -> usize {
        self.config.observation_dim()
    }

    /// Length of one action.
    pub(super) fn action_dim(&self) -> usize {
        self.config.action_dim()
    }

    /// Records every `every`-th episode of each environment here to `dir` as MCAP
    /// (`env{i}_episode{n}.mcap`); `None` stops.
    pub(super) fn record_episodes(&mut self, dir: Option<PathBuf>, every: u64) {
        for (i, slot) in self.slots.iter_mut().enumerate() {
            if let Some(env) = slot.env_mut() {
                env.record_episodes(dir.clone(), every, i);
            }
        }
    }
}

/// Refuses a thread count above [`MAX_THREADS`] (0 means one per core).
pub(super) fn check_threads(threads: usize) -> Result<(), TaskError> {
    if threads > MAX_THREADS {
        return Err(TaskError::invalid(
            "threads",
            threads,
            format!("[0, {MAX_THREADS}] (0: one per core)"),
        ));
    }
    Ok(())
}

/// Refuses an action row of environment `env` with a value that is not finite or outside
/// [-1, 1] (a rounding tolerance of 1e-4 aside), naming the element.
pub(super) fn check_action(env: usize, row: &[f32]) -> Result<(), TaskError> {
    for (j, v) in row.iter().enumerate() {
        if !(v.is_finite() && v.abs() <= 1.0 + 1e-4) {
            return Err(TaskError::invalid(
                format!("env[{env}].action[{j}]"),
                v,
                "[-1, 1] (finite)",
            ));
        }
    }
    Ok(())
}

/// One environment's part of a batch step: (reward, terminated, truncated, info, final
/// observation kept, reset instead of stepped).
pub(super) type StepRow = Result<(f64, bool, bool, StepInfo, bool, bool), TaskError>;

/// Resets environment `i` if it is pending, otherwise steps it; with `final_obs` (same-step
/// autoreset) an ending step keeps its last observation there and resets at once.
pub(super) fn advance(
    env: &mut GraspEnv,
    i: usize,
    obs: &mut [f32],
    action: &[f32],
    final_obs: Option<&mut [f32]>,
    pending: bool,
) -> StepRow {
    if pending {
        let info = env.reset(None, obs)?;
        return Ok((0.0, false, false, info, false, true));
    }
    let o = env.step(action, i, obs)?;
    if o.terminated || o.truncated {
        if let Some(f) = final_obs {
            f.copy_from_slice(obs);
            env.reset(None, obs)?;
            return Ok((o.reward, o.terminated, o.truncated, o.info, true, false));
        }
    }
    Ok((o.reward, o.terminated, o.truncated, o.info, false, false))
}
