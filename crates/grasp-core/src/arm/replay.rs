//! [`ArmReplay`]: a second model of the arm that executes a planned joint trajectory and
//! reports what it reached. The simulated arm implements it
//! ([`SimulatedArmReplay`](crate::sim::SimulatedArmReplay)), so a report that compares plan
//! and execution (the arm validation of `grasp-tools`) runs the same way against kinematics
//! and against physics.

use nalgebra::Isometry3;

use super::error::KinematicsError;
use super::model::Joints;

/// What a replay reports at one sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplaySample {
    /// Joint positions the replaying model reports.
    pub joints: Joints,
    /// Tool pose the replaying model reports.
    pub tool_pose: Isometry3<f64>,
}

/// A second model of the arm that executes the planned joint trajectory.
pub trait ArmReplay {
    /// Name used in reports.
    fn name(&self) -> String;
    /// Starts a path at `joints` (called before the first sample of every path).
    fn reset(&mut self, joints: &Joints) -> Result<(), KinematicsError>;
    /// Executes the plan up to time `t` (seconds from the path start), where the planned joints
    /// are `planned`, and reports the replaying model's state.
    fn sample(&mut self, t: f64, planned: &Joints) -> Result<ReplaySample, KinematicsError>;
}
