//! TriGrasp simulation core.
//!
//! The crate is organised after the physical system: [`arm`] holds the KUKA LBR iiwa 14 R820
//! (its Denavit-Hartenberg model, the analytic arm-angle inverse kinematics with redundancy
//! resolution, joint-space motion and the validation paths). Later modules add the gripper,
//! the camera, the objects and the grasping task on top of it.
//!
//! All kinematics is computed in `f64`.

#![warn(missing_docs)]

pub mod arm;
pub mod gripper;
pub mod objects;
