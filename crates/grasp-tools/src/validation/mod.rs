//! Validation reports: the simulated devices checked against their specification and the
//! scripted grasps that exercise them.
//!
//! - [`gripper`]: the empty close against the reference curve and the closings on objects;
//! - [`hold`]: every built-in object grasped top-down, lifted and held.

pub mod gripper;
pub mod hold;
