//! The grasping task: a batch of environments in which the agent moves the gripper on the arm
//! over a table, the hand grasps when its palm sensor sees the object, and success is
//! verified by lifting.
//!
//! - [`TaskConfig`]: every setting, validated, serialisable (the `[env]` table of a training
//!   configuration);
//! - [`GraspEnv`]: one environment (reset, step, observation, reward, termination);
//! - [`GraspBatch`]: N environments stepped in parallel with Gymnasium or SB3 autoreset;
//! - [`GraspPool`]: N environments stepped asynchronously, EnvPool's send / recv model (the
//!   agent acts on whichever are ready, so one long grasp does not stall the others);
//! - [`observation`]: the observation layout and bounds; [`quality`]: grasp quality measures;
//!   [`outline`]: the object outline from geometry;
//! - [`snapshot`]: environments in flight saved and restored exactly (checkpoints);
//! - [`graspability()`]: whether the hand can grasp an object at all, and why not;
//! - [`ScriptedPlanner`]: the scripted top-down baseline; [`evaluate()`]: per-object evaluation;
//!   [`rerun`]: evaluated episodes re-run with a picture and an episode log.

mod batch;
pub mod config;
mod env;
mod envs;
mod error;
pub mod evaluate;
pub mod graspability;
pub mod observation;
pub mod outline;
mod pool;
pub mod quality;
pub mod replay;
pub mod rerun;
pub mod scripted;
pub mod seeds;
pub mod snapshot;

pub use batch::{AutoresetMode, BatchStep, GraspBatch};
pub use config::{
    ActionConfig, ActionKind, DistanceKernel, GraspConfig, ObjectSource, ObservationConfig,
    QualityMeasure, RandomizationConfig, RewardConfig, SceneConfig, SuccessCriterion, TaskConfig,
    VisionRefresh,
};
pub use env::{
    DrawnWorld, EpisodeScene, Failure, GraspEnv, RandomFamily, RewardTerms, StepInfo, StepOutcome,
    TaskModels,
};
pub use error::TaskError;
pub use evaluate::{
    evaluate, evaluate_subset_with_progress, evaluate_with_progress, EpisodeRecord,
};
pub use graspability::{graspability, Graspability};
pub use pool::{GraspPool, PoolStep};
pub use replay::{replay, ReplayReport};
pub use rerun::{
    rerun_episode, rerun_episodes, rerun_episodes_with_progress, EpisodeView, RerunReport,
    RerunRequest,
};
pub use scripted::ScriptedPlanner;
pub use snapshot::{BatchSnapshot, EnvSnapshot, EpisodeSnapshot};
