//! The KUKA LBR iiwa 14 R820: kinematic model, analytic arm-angle inverse kinematics,
//! redundancy resolution, joint-space motion, and the [`ArmReplay`] interface through which a
//! second model of the arm executes a plan.
//!
//! Conventions (SPEC section 2): standard Denavit-Hartenberg, `T_i = Rz(q_i) Tz(d_i) Rx(alpha_i)`,
//! all `a_i = 0`; lengths in metres, angles in radians, poses in the robot base frame.
//! The "tool" is the flange pose composed with a configurable flange-to-tool transform.

mod config_set;
mod error;
mod forward;
mod inverse;
mod model;
pub mod numeric_ik;
mod pose;
mod redundancy;
mod replay;
mod trajectory;
mod trig;
pub mod urdf;

pub use config_set::ConfigurationSet;
pub use error::KinematicsError;
pub use forward::JointFrames;
pub use inverse::wrap_angle;
pub use inverse::PsiParametrisation;
pub use model::{ArmModel, ArmParameters, JointRange, Joints, ToolTransform, JOINT_COUNT};
pub use numeric_ik::{LmOptions, LmResult};
pub use pose::{pose_from_matrix, pose_to_matrix, roll_pitch_yaw, tool_down_pose};
pub use redundancy::{FeasiblePsi, Margins, PsiInterval, PsiPolicy, Solution, SolveOptions};
pub use replay::{ArmReplay, ReplaySample};
pub use trajectory::{JointTrajectory, PtpPath, TrajectoryLimits};
