//! Evaluation: every object of the task's set for the same number of episodes, episodes run
//! in parallel, one record per episode.

use std::sync::Arc;

use rayon::prelude::*;
use serde::Serialize;

use super::config::TaskConfig;
use super::env::{Failure, GraspEnv, TaskModels};
use super::error::TaskError;
use crate::progress::Progress;

/// One evaluated episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRecord {
    /// Object name.
    pub object: String,
    /// Seed of the episode's reset.
    pub seed: u64,
    /// Success by the configured criterion.
    pub success: bool,
    /// Why it failed.
    pub failure: Failure,
    /// Sum of rewards.
    pub episode_return: f64,
    /// Agent steps.
    pub length: u32,
    /// Algorithm 6 score of the grasp (0 without one).
    pub quality: f64,
    /// Ferrari-Canny epsilon of the grasp.
    pub epsilon: f64,
    /// Object rise at the end of the grasp routine, m.
    pub lifted: f64,
    /// Phalanges on the object after the close.
    pub contacts: u32,
    /// Simulated time, s.
    pub sim_time: f64,
    /// Physics steps.
    pub physics_steps: u64,
    /// Why the hand cannot grasp the object ([`super::graspability()`]); empty when it can.
    /// Such an object runs all the same.
    pub ungraspable: Vec<String>,
}

/// Runs `episodes` episodes of every object with `policy` (observation in, action out);
/// episode k of object j is seeded `seed + 1000 j + k`.
pub fn evaluate<P>(
    config: &TaskConfig,
    episodes: usize,
    seed: u64,
    policy: &P,
) -> Result<Vec<EpisodeRecord>, TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    evaluate_with_progress(config, episodes, seed, policy, &Progress::new())
}

/// [`evaluate`], counting the episodes in `progress` (their number is added to its total
/// once the objects are loaded, each finished episode to its done count) and checking it
/// before every step and physics step of every episode: once [`Progress::cancel`] is called
/// the evaluation stops within a physics step of each episode in flight and returns
/// [`TaskError::Cancelled`].
pub fn evaluate_with_progress<P>(
    config: &TaskConfig,
    episodes: usize,
    seed: u64,
    policy: &P,
    progress: &Progress,
) -> Result<Vec<EpisodeRecord>, TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    evaluate_subset_with_progress(config, episodes, seed, None, policy, progress)
}

/// [`evaluate_with_progress`] for some of the episodes: `indices` are positions in the
/// whole evaluation's order, where episode k of object j is at `episodes * j + k` (`None`:
/// every episode). Each episode is seeded as in the whole evaluation, so its record is the
/// one the whole evaluation gives it, bit for bit: evaluations split into parts (over
/// processes or machines) and put back in order equal the evaluation run at once. The
/// records come in the order of `indices`; an index past the last episode is refused,
/// naming it and the range.
pub fn evaluate_subset_with_progress<P>(
    config: &TaskConfig,
    episodes: usize,
    seed: u64,
    indices: Option<&[usize]>,
    policy: &P,
    progress: &Progress,
) -> Result<Vec<EpisodeRecord>, TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    config.validate()?;
    let config = Arc::new(config.clone());
    let models = Arc::new(TaskModels::load(&config)?);
    let names = models.object_names();
    if models.slots() > 0 && episodes > 0 {
        let last = 1000 * (models.slots() as u64 - 1) + (episodes as u64 - 1);
        super::seeds::check_seed_span(
            seed,
            last,
            &format!(
                "episode k of object j is seeded seed + 1000 j + k, and {} objects of {episodes} \
                 episodes",
                models.slots()
            ),
        )?;
    }
    let total = models.slots() * episodes;
    let jobs: Vec<(usize, usize)> = match indices {
        None => (0..total).map(|i| (i / episodes, i % episodes)).collect(),
        Some(chosen) => chosen
            .iter()
            .map(|&i| {
                if i < total {
                    Ok((i / episodes, i % episodes))
                } else {
                    Err(TaskError::invalid(
                        "episode index",
                        i,
                        format!(
                            "0..{total} ({} objects of {episodes} episodes, episode k of \
                             object j at {episodes} j + k)",
                            models.slots()
                        ),
                    ))
                }
            })
            .collect::<Result<_, _>>()?,
    };
    progress.add_total(jobs.len() as u64);
    jobs.par_iter()
        .map(|&(j, k)| {
            progress.check()?;
            let s = seed.wrapping_add(1000 * j as u64 + k as u64);
            let mut env = GraspEnv::new(config.clone(), models.clone(), s);
            env.set_cancel(Some(progress.clone()));
            let (record, _) = run_episode(&mut env, &names[j], j, s, policy, progress)?;
            progress.advance(1);
            Ok(record)
        })
        .collect()
}

/// Runs one evaluation episode in `env` (built with the random stream `seed`): the reset of
/// `seed` with object slot `object` (named `name`), then `policy` until the episode ends.
/// Returns its record and the episode seed of the reset (the seed an episode log records).
/// [`evaluate`] and the re-runs of [`super::rerun`] share it, so that a re-run is the
/// evaluated episode. `progress` is checked before every step (a cancelled run ends with
/// [`TaskError::Cancelled`]).
pub(super) fn run_episode<P>(
    env: &mut GraspEnv,
    name: &str,
    object: usize,
    seed: u64,
    policy: &P,
    progress: &Progress,
) -> Result<(EpisodeRecord, u64), TaskError>
where
    P: Fn(&TaskConfig, &[f32]) -> Vec<f32> + Sync,
{
    let mut obs = vec![0.0f32; env.config().observation_dim()];
    let start = env.reset_with(Some(seed), Some(object), &mut obs)?;
    let ungraspable = env
        .object_model()
        .map(|m| super::graspability::graspability(m, env.config()).reasons)
        .unwrap_or_default();
    let mut record = EpisodeRecord {
        object: name.to_string(),
        seed,
        success: false,
        failure: Failure::None,
        episode_return: 0.0,
        length: 0,
        quality: 0.0,
        epsilon: 0.0,
        lifted: 0.0,
        contacts: 0,
        sim_time: 0.0,
        physics_steps: 0,
        ungraspable,
    };
    loop {
        progress.check()?;
        let action = policy(env.config(), &obs);
        let o = env.step(&action, 0, &mut obs)?;
        record.episode_return += o.reward;
        record.physics_steps += o.info.physics_steps;
        if o.terminated || o.truncated {
            let i = o.info;
            record.success = i.success;
            record.failure = i.failure;
            record.length = i.steps;
            record.quality = i.quality;
            record.epsilon = i.epsilon;
            record.lifted = i.lifted;
            record.contacts = i.contacts;
            record.sim_time = i.sim_time;
            return Ok((record, start.episode_seed));
        }
    }
}
