//! Timings of the simulation core, each shared by its criterion bench (`benches/`) and its
//! `trigrasp bench` command so that both describe the same workload:
//!
//! - [`ik`]: the analytic full IK solve against a numerical Levenberg-Marquardt solve;
//! - [`physics`]: physics steps of the arm scene and of the grasp scene;
//! - [`camera`]: depth frames and perception.

pub mod camera;
pub mod ik;
pub mod physics;
