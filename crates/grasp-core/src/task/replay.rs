//! Re-simulation of a recorded episode: the header's configuration and episode seed, the
//! recorded actions in order, and a bit-for-bit comparison of every observation and reward.

use std::path::Path;
use std::sync::Arc;

use serde::Serialize;

use super::config::TaskConfig;
use super::env::{Failure, GraspEnv, TaskModels};
use super::error::TaskError;
use crate::log::{EpisodeLog, LogSummary, RewardMsg, TOPIC_REWARD};

/// What [`replay`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    /// The file.
    pub file: String,
    /// The log's contents.
    pub summary: LogSummary,
    /// The episode seed of the header.
    pub episode_seed: u64,
    /// Object slot of the header.
    pub object: usize,
    /// Actions re-applied.
    pub steps: usize,
    /// Observations compared (the reset's and one per step).
    pub observations_compared: usize,
    /// Every observation and reward equal bit for bit.
    pub identical: bool,
    /// The first difference, when not identical.
    pub first_mismatch: Option<String>,
    /// Outcome of the re-simulated episode.
    pub success: bool,
    /// Its failure reason.
    pub failure: Failure,
}

/// Opens the episode log at `path`, re-simulates it and compares.
pub fn replay(path: impl AsRef<Path>) -> Result<ReplayReport, TaskError> {
    let log = EpisodeLog::open(path.as_ref())?;
    let file = log.file().to_string();
    let header = log.episode_header()?.ok_or_else(|| {
        TaskError::invalid("episode header", &file, "an MCAP file written by trigrasp")
    })?;
    let config = TaskConfig::from_json(&header.config_json)?;
    let object: usize = header
        .object_id
        .parse()
        .map_err(|_| TaskError::invalid("object_id", &header.object_id, "an object slot index"))?;
    let actions = log.actions()?;
    let observations = log.observations()?;
    let rewards: Vec<RewardMsg> = log
        .decode::<RewardMsg>(TOPIC_REWARD)?
        .into_iter()
        .map(|(_, r)| r)
        .collect();
    let models = Arc::new(TaskModels::load(&config)?);
    let config = Arc::new(config);
    let mut env = GraspEnv::new(config.clone(), models, 0);
    let mut obs = vec![0.0f32; config.observation_dim()];
    env.start_episode(header.seed, Some(object), &mut obs)?;
    let mut mismatch: Option<String> = None;
    let mut compared = 0usize;
    let mut check = |k: usize, obs: &[f32], mismatch: &mut Option<String>| {
        let Some(rec) = observations.get(k) else {
            mismatch.get_or_insert_with(|| format!("observation {k} missing from the log"));
            return;
        };
        compared += 1;
        if rec.len() != obs.len() {
            mismatch.get_or_insert_with(|| {
                format!(
                    "observation {k}: {} values logged, {} simulated",
                    rec.len(),
                    obs.len()
                )
            });
            return;
        }
        if let Some(i) = (0..obs.len()).find(|&i| rec[i].to_bits() != f64::from(obs[i]).to_bits()) {
            mismatch.get_or_insert_with(|| {
                format!(
                    "observation {k}[{i}]: logged {}, simulated {}",
                    rec[i], obs[i]
                )
            });
        }
    };
    check(0, &obs, &mut mismatch);
    let (mut success, mut failure) = (false, Failure::None);
    for (k, action) in actions.iter().enumerate() {
        let a: Vec<f32> = action.iter().map(|v| *v as f32).collect();
        let outcome = env.step(&a, 0, &mut obs)?;
        check(k + 1, &obs, &mut mismatch);
        if let Some(r) = rewards.get(k) {
            if r.total.to_bits() != outcome.reward.to_bits() {
                mismatch.get_or_insert_with(|| {
                    format!(
                        "reward {k}: logged {}, simulated {}",
                        r.total, outcome.reward
                    )
                });
            }
        }
        success = outcome.info.success;
        failure = outcome.info.failure;
        if outcome.terminated || outcome.truncated {
            if k + 1 != actions.len() {
                mismatch.get_or_insert_with(|| {
                    format!(
                        "the episode ended after {} of {} actions",
                        k + 1,
                        actions.len()
                    )
                });
            }
            break;
        }
    }
    Ok(ReplayReport {
        file,
        summary: log.summary(),
        episode_seed: header.seed,
        object,
        steps: actions.len(),
        observations_compared: compared,
        identical: mismatch.is_none(),
        first_mismatch: mismatch,
        success,
        failure,
    })
}
