//! Episode logs in [MCAP](https://mcap.dev): one file per episode, readable by Foxglove as a 3D
//! replay and by [`EpisodeLog`] for `trigrasp replay`.
//!
//! Every channel uses JSON message encoding with a JSON Schema. The 3D replay uses Foxglove's
//! own schemas, recognised by name:
//!
//! | topic | schema | written by |
//! | --- | --- | --- |
//! | `/tf` | `foxglove.FrameTransforms` (parent `world`, child = body name) | [`EpisodeRecorder::body_poses`] |
//! | `/scene` | `foxglove.SceneUpdate` (one frame-locked entity per body) | [`EpisodeRecorder::scene`] |
//! | `/camera/depth` | `foxglove.RawImage` (`32FC1`, base64 data) | [`EpisodeRecorder::depth_image`] |
//! | `/arm/joints` | `trigrasp.JointState` | [`EpisodeRecorder::message`] with [`JointState`] |
//! | `/gripper/status` | `trigrasp.GripperStatus` | ... with [`GripperStatusMsg`] |
//! | `/gripper/command` | `trigrasp.GripperCommand` | ... with [`GripperCommandMsg`] |
//! | `/gripper/joints` | `trigrasp.JointState` | ... with [`JointState`] |
//! | `/action` | `trigrasp.Action` | ... with [`ActionMsg`] |
//! | `/reward` | `trigrasp.Reward` | ... with [`RewardMsg`] |
//! | `/observation` | `trigrasp.Observation` | ... with [`ObservationMsg`] |
//! | `/contacts` | `trigrasp.Contacts` | ... with [`ContactsMsg`] |
//!
//! Any other topic given to [`EpisodeRecorder::message`] gets a permissive schema. Message log
//! times are nanoseconds of simulated time. The episode header (seed, environment
//! configuration, object, version) is an MCAP Metadata record named
//! [`EPISODE_METADATA`]; re-simulating from it and the `/action` messages must reproduce the
//! `/tf` poses and `/observation` vectors bit for bit, so every float is written in the
//! shortest representation that parses back to the same `f64`.
//!
//! ```no_run
//! use grasp_core::log::{BodyGeometry, EpisodeHeader, EpisodeLog, EpisodeRecorder, Geometry};
//! use nalgebra::{Isometry3, Vector3};
//!
//! # fn main() -> Result<(), grasp_core::log::LogError> {
//! let mut rec = EpisodeRecorder::create("episode-0001.mcap")?;
//! rec.episode_header(&EpisodeHeader::new(42, "{}", "mug"))?;
//! let table = BodyGeometry {
//!     name: "table".into(),
//!     shapes: vec![(Isometry3::identity(), Geometry::Box { half_extents: Vector3::new(0.5, 0.4, 0.02) })],
//! };
//! rec.scene(0.0, &[table])?; // again only when the geometry changes
//! for step in 0..3 {
//!     let t = step as f64 * 0.05;
//!     rec.body_poses(t, &[("table", Isometry3::translation(0.0, 0.0, -0.02))])?;
//!     rec.action(t, &[0.01, 0.0, -0.02, 0.0])?;
//!     rec.observation(t, &[0.0; 8])?;
//! }
//! rec.finish()?;
//!
//! let log = EpisodeLog::open("episode-0001.mcap")?;
//! println!("{}", log.summary());
//! let seed = log.episode_header()?.map(|h| h.seed);
//! let actions: Vec<Vec<f64>> = log.actions()?; // re-simulate, then compare with
//! let poses = log.body_poses()?; // and log.observations()? bit for bit
//! # let _ = (seed, actions, poses);
//! # Ok(())
//! # }
//! ```

mod base64;
mod error;
pub mod foxglove;
mod messages;
mod reader;
mod recorder;

pub use error::LogError;
pub use messages::{
    ActionMsg, Contact, ContactsMsg, EpisodeHeader, GripperCommandMsg, GripperStatusMsg,
    JointState, ObservationMsg, RewardMsg,
};
pub use reader::{ChannelSummary, EpisodeLog, LogMessage, LogSummary, PoseSample};
pub use recorder::{BodyGeometry, EpisodeRecorder, Geometry};

/// Topic of the body poses (`foxglove.FrameTransforms`).
pub const TOPIC_TF: &str = "/tf";
/// Topic of the body geometry (`foxglove.SceneUpdate`).
pub const TOPIC_SCENE: &str = "/scene";
/// Topic of the depth image (`foxglove.RawImage`, `32FC1`).
pub const TOPIC_DEPTH: &str = "/camera/depth";
/// Topic of the arm joint states ([`JointState`]).
pub const TOPIC_JOINTS: &str = "/arm/joints";
/// Topic of the gripper status ([`GripperStatusMsg`]).
pub const TOPIC_GRIPPER: &str = "/gripper/status";
/// Topic of the command writes of a Modbus client ([`GripperCommandMsg`]).
pub const TOPIC_GRIPPER_COMMAND: &str = "/gripper/command";
/// Topic of the gripper's simulated joints, phalanges and scissor ([`JointState`]).
pub const TOPIC_GRIPPER_JOINTS: &str = "/gripper/joints";
/// Topic of the agent's actions ([`ActionMsg`]).
pub const TOPIC_ACTION: &str = "/action";
/// Topic of the rewards ([`RewardMsg`]).
pub const TOPIC_REWARD: &str = "/reward";
/// Topic of the observations ([`ObservationMsg`]).
pub const TOPIC_OBSERVATION: &str = "/observation";
/// Topic of the gripper contacts ([`ContactsMsg`]).
pub const TOPIC_CONTACTS: &str = "/contacts";
/// Name of the Metadata record that holds the [`EpisodeHeader`].
pub const EPISODE_METADATA: &str = "trigrasp.episode";
/// The fixed frame all body poses are given in.
pub const WORLD_FRAME: &str = "world";

/// Converts simulated time in seconds to MCAP log time (nanoseconds).
///
/// Rounds to the nearest nanosecond, so step counts times a 2 ms period map to exact integers.
pub fn sim_time_ns(t: f64) -> Result<u64, LogError> {
    // Foxglove timestamps hold u32 seconds (136 years): anything beyond is a caller bug.
    if !(0.0..4_294_967_296.0).contains(&t) {
        return Err(LogError::BadTime { t });
    }
    Ok((t * 1e9).round() as u64)
}
