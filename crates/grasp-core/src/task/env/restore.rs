//! Snapshots of one environment: what rebuilds it exactly, and the rebuild (the episode
//! re-run from its seed with the same actions; see [`crate::task::snapshot`]).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::GraspEnv;
use crate::task::config::ActionKind;
use crate::task::error::TaskError;
use crate::task::snapshot::{EnvSnapshot, EpisodeSnapshot};

impl GraspEnv {
    /// What rebuilds this environment exactly: its random stream and the episode in flight
    /// (seed, object, actions so far). See [`crate::task::snapshot`].
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            rng_seed: self.rng.get_seed(),
            rng_stream: self.rng.get_stream(),
            rng_word_pos: self.rng.get_word_pos().to_string(),
            episode: self.episode.as_ref().map(|e| e.snapshot()),
            recorded_episodes: self.record.as_ref().map_or(0, |r| r.episodes),
        }
    }

    /// Rebuilds the state `snapshot` describes by re-running its episode from the seed with
    /// the same actions, and writes the episode's current observation into `obs`. `env`
    /// names this environment in errors. The re-run is not recorded to MCAP (its episode
    /// was being recorded, if at all, by the run that wrote the snapshot).
    pub fn restore(
        &mut self,
        snapshot: &EnvSnapshot,
        env: usize,
        obs: &mut [f32],
    ) -> Result<(), TaskError> {
        let word_pos: u128 = snapshot.rng_word_pos.parse().map_err(|_| {
            TaskError::invalid(
                format!("envs[{env}].rng_word_pos"),
                &snapshot.rng_word_pos,
                "a decimal u128",
            )
        })?;
        // Recording is paused for the re-run, and its episode count restored after it.
        let record = self.record.take();
        let replayed = match &snapshot.episode {
            Some(episode) => self.replay_episode(episode, env, obs),
            None => {
                self.episode = None;
                Ok(())
            }
        };
        self.record = record;
        if let Some(r) = self.record.as_mut() {
            r.episodes = snapshot.recorded_episodes;
        }
        if let Err(err) = replayed {
            // Half a re-run is no state to continue from.
            self.episode = None;
            return Err(err);
        }
        let mut rng = ChaCha8Rng::from_seed(snapshot.rng_seed);
        rng.set_stream(snapshot.rng_stream);
        rng.set_word_pos(word_pos);
        self.rng = rng;
        Ok(())
    }

    /// Re-runs `episode` from its seed with its actions, checking that it ends (or goes on)
    /// as the snapshot says.
    fn replay_episode(
        &mut self,
        episode: &EpisodeSnapshot,
        env: usize,
        obs: &mut [f32],
    ) -> Result<(), TaskError> {
        let dim = self.setup.config.action_dim();
        let rows = episode.actions.len() / dim.max(1);
        // Under the grasp choice one action runs every step of the episode.
        let expected_rows = if self.setup.config.action.kind == ActionKind::Grasp {
            usize::from(episode.steps > 0)
        } else {
            episode.steps as usize
        };
        if episode.actions.len() != rows * dim || rows != expected_rows {
            return Err(TaskError::invalid(
                format!("envs[{env}].episode.actions"),
                format!(
                    "{} values for {} steps",
                    episode.actions.len(),
                    episode.steps
                ),
                format!("{expected_rows} actions x action_dim = {expected_rows} x {dim} values"),
            ));
        }
        self.start_episode(episode.episode_seed, episode.object, obs)?;
        for (k, action) in episode.actions.chunks(dim).enumerate() {
            let outcome = self.step(action, env, obs)?;
            let ended = outcome.terminated || outcome.truncated;
            if ended && k + 1 < rows {
                return Err(TaskError::Snapshot(format!(
                    "env {env}: the episode of seed {} ended at step {} of the {rows} recorded \
                     (a different build, configuration or object set?)",
                    episode.episode_seed,
                    k + 1
                )));
            }
        }
        let done = self.episode.as_ref().is_some_and(|e| e.done);
        if done != episode.done {
            return Err(TaskError::Snapshot(format!(
                "env {env}: the episode of seed {} {} after {rows} steps, the snapshot says \
                 it {}",
                episode.episode_seed,
                if done { "ended" } else { "goes on" },
                if episode.done { "ended" } else { "went on" }
            )));
        }
        Ok(())
    }
}
