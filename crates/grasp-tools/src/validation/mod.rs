//! Validation reports: the models of the core compared with the thesis's reference figures and
//! the scripted grasps that exercise the simulated devices.
//!
//! - [`arm`]: the two Cartesian validation paths planned and replayed by a second model of the
//!   arm, compared as RMSE (thesis Table 4.7);
//! - [`gripper`]: the empty close against the reference curve and the closings on objects;
//! - [`hold`]: every built-in object grasped top-down, lifted and held.

pub mod arm;
pub mod gripper;
pub mod hold;
