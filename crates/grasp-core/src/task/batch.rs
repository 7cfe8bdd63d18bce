//! A batch of N grasping environments stepped in parallel (rayon), with Gymnasium's or
//! SB3's autoreset semantics.
//!
//! Environment `i` owns its random stream (seed `seed + i`) and its physics world, so its
//! trajectory depends on neither N nor the thread count nor the scheduling.

use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::config::TaskConfig;
use super::env::{GraspEnv, StepInfo, TaskModels};
use super::envs::{advance, check_action, check_envs, check_threads, EnvSet, StepRow};
use super::error::TaskError;
use super::snapshot::{BatchSnapshot, SNAPSHOT_VERSION};

/// When a finished environment starts its next episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum AutoresetMode {
    /// Gymnasium 1.x default: the step after the one that ended the episode resets the
    /// environment (its action is ignored) and returns the first observation with reward 0.
    #[default]
    NextStep,
    /// SB3's VecEnv: the ending step resets at once, returns the new episode's first
    /// observation and keeps the final one in `final_observations`.
    SameStep,
}

/// Everything one batch step returns, laid out for zero-copy hand-over to numpy.
#[derive(Debug, Clone, Default)]
pub struct BatchStep {
    /// Observations, N x observation_dim, row-major.
    pub observations: Vec<f32>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Episode ended (success, collision, grasp attempted).
    pub terminated: Vec<bool>,
    /// Step limit reached or physics fault.
    pub truncated: Vec<bool>,
    /// Per-environment details.
    pub infos: Vec<StepInfo>,
    /// Same-step autoreset: the final observation of environments that just finished (zeros
    /// elsewhere), N x observation_dim.
    pub final_observations: Vec<f32>,
    /// Which rows of `final_observations` hold a final observation.
    pub has_final: Vec<bool>,
    /// Which environments were reset by this call (next-step mode).
    pub reset: Vec<bool>,
}

/// N environments of one configuration.
pub struct GraspBatch {
    envs: EnvSet<GraspEnv>,
    autoreset: AutoresetMode,
    pool: Option<rayon::ThreadPool>,
    /// Wall time of each environment's part of the last step, s.
    step_seconds: Vec<f64>,
}

impl GraspBatch {
    /// `num_envs` environments seeded `seed + i`; `threads` 0 uses rayon's global pool (all
    /// cores), otherwise a pool of that many threads.
    pub fn new(
        config: TaskConfig,
        num_envs: usize,
        seed: u64,
        autoreset: AutoresetMode,
        threads: usize,
    ) -> Result<Self, TaskError> {
        check_envs(&config, num_envs)?;
        let envs = EnvSet::build(config, num_envs, seed, |env| env)?;
        check_threads(threads)?;
        let pool = if threads == 0 {
            None
        } else {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| TaskError::invalid("threads", threads, e.to_string()))?,
            )
        };
        Ok(GraspBatch {
            envs,
            autoreset,
            pool,
            step_seconds: vec![0.0; num_envs],
        })
    }

    /// Records every `every`-th episode of each environment to `dir` as MCAP
    /// (`env{i}_episode{n}.mcap`); `None` stops.
    pub fn record_episodes(&mut self, dir: Option<std::path::PathBuf>, every: u64) {
        self.envs.record_episodes(dir, every);
    }

    /// Wall time of each environment's part of the last [`GraspBatch::step`] (its step, and
    /// its reset where the step reset it), s; 0 before the first step. A batch step cannot
    /// end before its costliest environment has, whatever the thread count: the benchmarks
    /// read these to report the speed-up the workload allows (`trigrasp bench env`).
    pub fn last_step_seconds(&self) -> &[f64] {
        &self.step_seconds
    }

    /// Number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Whether the batch is empty (never: at least one environment).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The configuration.
    pub fn config(&self) -> &TaskConfig {
        self.envs.config()
    }

    /// The shared models (object names by index).
    pub fn models(&self) -> &TaskModels {
        self.envs.models()
    }

    /// Observation length.
    pub fn observation_dim(&self) -> usize {
        self.envs.observation_dim()
    }

    /// Action length.
    pub fn action_dim(&self) -> usize {
        self.envs.action_dim()
    }

    /// Every environment's state as a [`BatchSnapshot`] (for checkpoints; see
    /// [`super::snapshot`]).
    pub fn snapshot(&self) -> Result<BatchSnapshot, TaskError> {
        Ok(BatchSnapshot {
            version: SNAPSHOT_VERSION,
            config: serde_json::to_value(self.envs.config())
                .map_err(|e| TaskError::Snapshot(format!("configuration: {e}")))?,
            autoreset: self.autoreset,
            needs_reset: self.envs.needs_reset.clone(),
            envs: self.envs.slots.iter().map(GraspEnv::snapshot).collect(),
        })
    }

    /// Restores the state of [`GraspBatch::snapshot`] (environments re-run in parallel) and
    /// returns the current observations. The snapshot must come from a batch of the same
    /// configuration, size and autoreset mode; on any error every environment needs a reset.
    pub fn restore(&mut self, snapshot: &BatchSnapshot) -> Result<Vec<f32>, TaskError> {
        let n = self.envs.len();
        if snapshot.version != SNAPSHOT_VERSION {
            return Err(TaskError::invalid(
                "snapshot.version",
                snapshot.version,
                SNAPSHOT_VERSION.to_string(),
            ));
        }
        if snapshot.envs.len() != n || snapshot.needs_reset.len() != n {
            return Err(TaskError::invalid(
                "snapshot.envs",
                format!("{} environments", snapshot.envs.len()),
                format!("{n} (this batch)"),
            ));
        }
        if snapshot.autoreset != self.autoreset {
            return Err(TaskError::invalid(
                "snapshot.autoreset",
                format!("{:?}", snapshot.autoreset),
                format!("{:?} (this batch)", self.autoreset),
            ));
        }
        let config = serde_json::to_value(self.envs.config())
            .map_err(|e| TaskError::Snapshot(format!("configuration: {e}")))?;
        if config != snapshot.config {
            // Name the first top-level setting that differs, so the user knows what changed.
            let key = match (&config, &snapshot.config) {
                (serde_json::Value::Object(ours), serde_json::Value::Object(theirs)) => ours
                    .iter()
                    .find(|(k, v)| theirs.get(*k) != Some(*v))
                    .map(|(k, _)| k.clone())
                    .or_else(|| theirs.keys().find(|k| !ours.contains_key(*k)).cloned()),
                _ => None,
            }
            .unwrap_or_else(|| "config".into());
            return Err(TaskError::Snapshot(format!(
                "written by a batch of another task configuration: snapshot.config.{key} = {} \
                 here {}",
                snapshot
                    .config
                    .get(&key)
                    .map_or("(absent)".into(), |v| v.to_string()),
                config
                    .get(&key)
                    .map_or("(absent)".into(), |v| v.to_string()),
            )));
        }
        let dim = self.observation_dim();
        let mut obs = vec![0.0f32; n * dim];
        let results: Vec<Result<(), TaskError>> = run(self.pool.as_ref(), || {
            self.envs
                .slots
                .par_iter_mut()
                .zip(obs.par_chunks_mut(dim))
                .zip(snapshot.envs.par_iter())
                .enumerate()
                .map(|(i, ((env, o), snap))| env.restore(snap, i, o))
                .collect()
        });
        if let Some(err) = results.into_iter().find_map(Result::err) {
            self.envs.needs_reset = vec![true; n];
            return Err(err);
        }
        self.envs.needs_reset.clone_from(&snapshot.needs_reset);
        Ok(obs)
    }

    /// Resets every environment (environment i re-seeded with `seed + i` when `seed` is
    /// given) and returns the first observations and the reset infos.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(Vec<f32>, Vec<StepInfo>), TaskError> {
        if let Some(seed) = seed {
            super::seeds::check_environment_seed(seed, self.envs.len())?;
        }
        let dim = self.observation_dim();
        let n = self.envs.len();
        let mut obs = vec![0.0f32; n * dim];
        let results: Vec<Result<StepInfo, TaskError>> = run(self.pool.as_ref(), || {
            self.envs
                .slots
                .par_iter_mut()
                .zip(obs.par_chunks_mut(dim))
                .enumerate()
                .with_max_len(1)
                .map(|(i, (env, o))| env.reset(seed.map(|s| s.wrapping_add(i as u64)), o))
                .collect()
        });
        let infos = results.into_iter().collect::<Result<Vec<_>, _>>()?;
        self.envs.needs_reset.fill(false);
        Ok((obs, infos))
    }

    /// Steps every environment with its row of `actions` (N x action_dim, row-major).
    /// The whole call is refused, and nothing moves, if any action is malformed.
    pub fn step(&mut self, actions: &[f32]) -> Result<BatchStep, TaskError> {
        let (n, adim, odim) = (self.envs.len(), self.action_dim(), self.observation_dim());
        if actions.len() != n * adim {
            return Err(TaskError::invalid(
                "actions",
                format!("{} values", actions.len()),
                format!("num_envs x action_dim = {n} x {adim}"),
            ));
        }
        for (i, row) in actions.chunks(adim).enumerate() {
            check_action(i, row)?;
        }
        let mut out = BatchStep {
            observations: vec![0.0; n * odim],
            rewards: vec![0.0; n],
            terminated: vec![false; n],
            truncated: vec![false; n],
            infos: vec![StepInfo::default(); n],
            final_observations: Vec::new(),
            has_final: vec![false; n],
            reset: vec![false; n],
        };
        let same_step = self.autoreset == AutoresetMode::SameStep;
        if same_step {
            out.final_observations = vec![0.0; n * odim];
        }
        let finals = if same_step {
            out.final_observations
                .par_chunks_mut(odim)
                .map(Some)
                .collect::<Vec<_>>()
        } else {
            (0..n).map(|_| None).collect()
        };
        let envs = &mut self.envs;
        let timed: Vec<(StepRow, f64)> = run(self.pool.as_ref(), || {
            envs.slots
                .par_iter_mut()
                .zip(out.observations.par_chunks_mut(odim))
                .zip(actions.par_chunks(adim))
                .zip(finals.into_par_iter())
                .zip(envs.needs_reset.par_iter())
                .enumerate()
                // One environment per task: a grasp routine or a reset costs hundreds of
                // plain steps, and rayon's default leaves (runs of adjacent environments)
                // would serialise two of them on one thread while the other idles.
                .with_max_len(1)
                .map(|(i, ((((env, obs), action), final_obs), &pending))| {
                    let started = Instant::now();
                    let row = advance(env, i, obs, action, final_obs, pending);
                    (row, started.elapsed().as_secs_f64())
                })
                .collect()
        });
        let mut next_reset = vec![false; n];
        for (i, (r, seconds)) in timed.into_iter().enumerate() {
            self.step_seconds[i] = seconds;
            let (reward, term, trunc, info, has_final, was_reset) = match r {
                Ok(row) => row,
                Err(e) => {
                    // Some environments stepped, this one did not: none of the episodes can be
                    // trusted to continue, so every environment starts afresh next time.
                    self.envs.needs_reset = vec![true; n];
                    return Err(e);
                }
            };
            out.rewards[i] = reward;
            out.terminated[i] = term;
            out.truncated[i] = trunc;
            out.infos[i] = info;
            out.has_final[i] = has_final;
            out.reset[i] = was_reset;
            next_reset[i] = !same_step && (term || trunc);
        }
        self.envs.needs_reset = next_reset;
        Ok(out)
    }
}

/// Runs `f` on `pool`, or on rayon's global pool without one.
fn run<R: Send>(pool: Option<&rayon::ThreadPool>, f: impl FnOnce() -> R + Send) -> R {
    match pool {
        Some(pool) => pool.install(f),
        None => f(),
    }
}
