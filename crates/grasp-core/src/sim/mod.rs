//! Physics simulation on Rapier (f32, reduced-coordinate multibodies).
//!
//! - [`PhysicsConfig`]: every physics parameter, with the measurement behind its default;
//! - [`World`]: the Rapier state of one scene, stepped at a fixed timestep, with fault checks
//!   and panics caught at the boundary;
//! - [`groups`]: the collision groups and who collides with whom;
//! - [`convert`]: f64 nalgebra to f32 glam conversions, the only place where precision changes;
//! - [`SimArm`]: the iiwa 14 from the bundled URDF, a multibody or kinematic link bodies, with a
//!   flange mount for the gripper;
//! - [`SimulatedArmReplay`]: the arm validation executed by the simulated arm;
//! - [`GripperBody`]: the Robotiq 3F as multibody links driven by the gripper controller, with
//!   force-based phalanx contacts; [`scene`]: the table and the objects;
//! - [`grasp`]: the scripted top-down grasp (close, squeeze, lift, hold) that the task's hand
//!   on the arm and the floating hand of the validation reports both run.
//!
//! The kinematics and planning of [`crate::arm`] stay in f64; the physics runs in f32.

pub mod arm;
/// The Rapier version this module is built on, so dependent code uses the same types.
pub use rapier3d;
pub mod config;
pub mod convert;
mod error;
pub mod grasp;
pub mod gripper_body;
pub mod replay;
pub mod rig;
pub mod scene;
pub mod world;

pub use arm::{ArmMode, SimArm};
pub use config::{ArmDriveConfig, PhysicsConfig};
pub use error::SimError;
pub use gripper_body::{GripperBody, GripperBodyConfig, PhalanxContacts};
pub use replay::SimulatedArmReplay;
pub use rig::{GripperRig, RigConfig};
pub use scene::{SimObject, Table};
pub use world::{groups, StepPhase, World};
