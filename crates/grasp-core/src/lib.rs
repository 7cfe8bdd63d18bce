//! TriGrasp simulation core: the runtime of the grasping environment.
//!
//! The crate is organised after the physical system: [`arm`] holds the KUKA LBR iiwa 14 R820
//! (its Denavit-Hartenberg model, the analytic arm-angle inverse kinematics with redundancy
//! resolution and joint-space motion), [`gripper`] the Robotiq 3-Finger gripper as the device
//! presents itself and [`objects`] the things to grasp. [`sim`] makes them bodies of a Rapier
//! physics world, [`camera`] renders depth frames of that world and [`perception`] reads the
//! object from them. [`task`] is the grasping environment built on all of these, [`log`]
//! records its episodes as MCAP files that Foxglove replays in 3D, and [`policy`] runs trained
//! actors exported from Stable-Baselines3 without torch. Long work reports its [`progress`] and stops
//! when asked to; output files are written whole or not at all ([`atomic_file`]). `ARCHITECTURE.md` gives the order in
//! which the modules may import from each other.
//!
//! Two small modules serve all of these: [`bounded_read`] reads the files a user names
//! (regular files only, never blocking, capped) and [`float_text`] writes the numbers of error
//! messages compactly.
//!
//! All kinematics is computed in `f64`; the physics runs in Rapier's `f32`.

#![warn(missing_docs)]

pub mod arm;
pub mod atomic_file;
pub mod bounded_read;
pub mod camera;
mod caught_panic;
pub mod config_json;
pub mod float_text;
pub mod gripper;
pub mod log;
pub mod objects;
pub mod perception;
pub mod policy;
pub mod progress;
pub mod sim;
pub mod task;
