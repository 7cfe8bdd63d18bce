//! TriGrasp simulation core.
//!
//! The crate is organised after the physical system: [`arm`] holds the KUKA LBR iiwa 14 R820
//! (its Denavit-Hartenberg model, the analytic arm-angle inverse kinematics with redundancy
//! resolution and joint-space motion), [`gripper`] the Robotiq
//! 3-Finger gripper and [`objects`] the things to grasp; [`log`] records episodes as MCAP files
//! that Foxglove replays in 3D. Later modules add the camera and the
//! grasping task on top of them; [`policy`] runs trained actors exported from
//! Stable-Baselines3 without torch.
//!
//! All kinematics is computed in `f64`.

#![warn(missing_docs)]

pub mod arm;
pub mod camera;
mod caught_panic;
pub mod gripper;
pub mod log;
pub mod objects;
pub mod perception;
pub mod policy;
pub mod sim;
pub mod task;
