//! Snapshots of environments in flight, for checkpoints that resume exactly.
//!
//! An environment is not saved as physics state (Rapier's internals, contact caches and warm
//! starts would all have to round-trip bit for bit). It is saved as what determines it: its
//! random stream, and for the episode in flight the episode seed, the object slot asked for
//! and the actions applied so far. The simulation is deterministic (the `task` tests check
//! episodes bit-identical across runs, batch sizes and thread counts), so restoring re-runs
//! the episode from its seed with the same actions and arrives at the same state - the same
//! reasoning as the MCAP [`replay`](fn@super::replay).

use serde::{Deserialize, Serialize};

/// Format version of [`BatchSnapshot`]; a snapshot of another version is refused.
pub const SNAPSHOT_VERSION: u32 = 1;

/// The episode an environment was running.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeSnapshot {
    /// The episode's seed (its object, pose and noise all come from it).
    pub episode_seed: u64,
    /// The object slot the reset asked for (`None`: the one the seed draws).
    pub object: Option<usize>,
    /// Every action applied since the reset, `steps x action_dim`, row-major.
    pub actions: Vec<f32>,
    /// Agent steps taken (`actions.len() / action_dim`).
    pub steps: u32,
    /// Whether the episode had ended (next-step autoreset: it resets on the next step).
    pub done: bool,
}

/// One environment: its random stream and its episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSnapshot {
    /// Seed of the environment's ChaCha8 stream (which draws the episode seeds).
    pub rng_seed: [u8; 32],
    /// Stream number of that generator.
    pub rng_stream: u64,
    /// Position in the stream, in 32-bit words (a u128, as decimal text: JSON numbers are
    /// not safe beyond 2^53 in most readers).
    pub rng_word_pos: String,
    /// The episode in flight, if any.
    pub episode: Option<EpisodeSnapshot>,
    /// Episodes started while recording was on (which of them get recorded).
    pub recorded_episodes: u64,
}

/// A whole batch, as [`GraspBatch::snapshot`](super::GraspBatch::snapshot) writes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchSnapshot {
    /// [`SNAPSHOT_VERSION`] of the writer.
    pub version: u32,
    /// The task configuration the batch ran (a restore into another one is refused).
    pub config: serde_json::Value,
    /// Autoreset mode of the batch.
    pub autoreset: super::AutoresetMode,
    /// Environments waiting for their next-step reset.
    pub needs_reset: Vec<bool>,
    /// One per environment.
    pub envs: Vec<EnvSnapshot>,
}
