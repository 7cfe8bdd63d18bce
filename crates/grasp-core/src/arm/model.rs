use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use super::error::{ensure_finite, KinematicsError};
use super::redundancy::{DemandBounds, Margins};
use crate::float_text::{compact, Compact};

/// Number of joints of the iiwa.
pub const JOINT_COUNT: usize = 7;

/// Joint angles q1..q7 in radians.
pub type Joints = [f64; JOINT_COUNT];

/// Closed range `[lower, upper]` of one joint, radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointRange {
    /// Lowest allowed angle.
    pub lower: f64,
    /// Highest allowed angle.
    pub upper: f64,
}

impl JointRange {
    /// Symmetric range `[-limit, +limit]`.
    pub const fn symmetric(limit: f64) -> Self {
        JointRange {
            lower: -limit,
            upper: limit,
        }
    }

    /// Whether `q` lies in the range shrunk by `margin` on both sides.
    pub fn contains(&self, q: f64, margin: f64) -> bool {
        q >= self.lower + margin && q <= self.upper - margin
    }
}

/// Flange-to-tool transform of the form of thesis eq. 4.8.1: a rotation `rotation_about_x`
/// about the tool X axis and an offset `offset_z` along the flange Z axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ToolTransform {
    /// Rotation about the tool X axis, radians.
    pub rotation_about_x: f64,
    /// Distance along the flange Z axis from the flange to the tool point, metres.
    pub offset_z: f64,
}

impl ToolTransform {
    /// The thesis's tool point: 0.276 m past the wrist centre, i.e. 0.150 m past the flange.
    pub const THESIS_TOOL_POINT: ToolTransform = ToolTransform {
        rotation_about_x: 0.0,
        offset_z: 0.150,
    };

    /// The thesis's laser-tracker measurement from the media-flange reference to the palm.
    pub const MEASURED_PALM: ToolTransform = ToolTransform {
        rotation_about_x: 0.0,
        offset_z: 0.12402,
    };

    /// The transform as an isometry (flange frame to tool frame).
    pub fn isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, self.offset_z),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.rotation_about_x),
        )
    }
}

impl Default for ToolTransform {
    fn default() -> Self {
        Self::THESIS_TOOL_POINT
    }
}

/// The numbers that define an S-R-S arm: DH lengths, joint ranges, speed and torque limits
/// and the tool. [`ArmParameters::iiwa14`] gives the KUKA LBR iiwa 14 R820 of SPEC section 2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmParameters {
    /// Base to shoulder (d1 = d_bs), metres.
    pub base_to_shoulder: f64,
    /// Shoulder to elbow (d3 = d_se), metres.
    pub shoulder_to_elbow: f64,
    /// Elbow to wrist centre (d5 = d_ew), metres.
    pub elbow_to_wrist: f64,
    /// Wrist centre to flange (d7), metres.
    pub wrist_to_flange: f64,
    /// Range of each joint, radians.
    pub joint_limits: [JointRange; JOINT_COUNT],
    /// Maximum speed of each joint, rad/s.
    pub max_joint_speed: Joints,
    /// Maximum torque of each joint, N m.
    pub max_joint_torque: Joints,
    /// Flange-to-tool transform.
    pub tool: ToolTransform,
}

impl ArmParameters {
    /// KUKA LBR iiwa 14 R820 with the thesis's tool point.
    pub fn iiwa14() -> Self {
        let deg = std::f64::consts::PI / 180.0;
        ArmParameters {
            base_to_shoulder: 0.360,
            shoulder_to_elbow: 0.420,
            elbow_to_wrist: 0.400,
            wrist_to_flange: 0.126,
            joint_limits: [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0]
                .map(|l| JointRange::symmetric(l * deg)),
            max_joint_speed: [85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0].map(|v| v * deg),
            max_joint_torque: [320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0],
            tool: ToolTransform::default(),
        }
    }
}

impl Default for ArmParameters {
    fn default() -> Self {
        Self::iiwa14()
    }
}

/// A validated arm model: the only way to compute kinematics.
///
/// Construction checks every parameter, so the kinematic functions never see a negative length
/// or an empty joint range.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    params: ArmParameters,
    /// (sin, cos) of each DH twist, computed once: every kinematic function needs them.
    twist_trig: [(f64, f64); JOINT_COUNT],
    /// (sin, cos) of each joint's lower and upper limit, for the feasible-psi analysis.
    limit_trig: [[(f64, f64); 2]; JOINT_COUNT],
    tool: Isometry3<f64>,
    tool_inverse: Isometry3<f64>,
    /// The joint ranges as the feasible-psi analysis reads them under the default margins,
    /// computed once: they do not depend on the pose.
    default_demand_bounds: DemandBounds,
    /// `d_se^2 + d_ew^2` and `1 / (2 d_se d_ew)`: cos q4 from the shoulder-wrist distance by
    /// the law of cosines, with a multiplication where every solve had a division.
    elbow_law: (f64, f64),
}

impl ArmModel {
    /// The posture that redundancy resolution starts from when there are no previous joints
    /// (an episode's reset, the IK benchmark): elbow up and bent, wrist bent, every joint well
    /// inside its limits, so the nearest feasible arm angle is a natural working pose.
    pub const WORKING_POSTURE: Joints = [0.0, 0.5, 0.0, -1.4, 0.0, 1.2, 0.0];

    /// Home of the arm: the tool pointing straight down 0.30 m above the base plane, 0.60 m in
    /// front of the base, in the default configuration set at arm angle 0.
    ///
    /// Fails only for a model whose reach or joint limits exclude that pose.
    pub fn home(&self) -> Result<Joints, KinematicsError> {
        let pose = super::pose::tool_down_pose(Vector3::new(0.60, 0.0, 0.30), 0.0);
        self.ik(&pose, super::ConfigurationSet::default(), 0.0)
    }

    /// Validates `params` and builds the model.
    pub fn new(params: ArmParameters) -> Result<Self, KinematicsError> {
        let lengths = [
            ("base_to_shoulder", params.base_to_shoulder),
            ("shoulder_to_elbow", params.shoulder_to_elbow),
            ("elbow_to_wrist", params.elbow_to_wrist),
            ("wrist_to_flange", params.wrist_to_flange),
        ];
        for (name, value) in lengths {
            if !(value.is_finite() && value > 0.0 && value < 10.0) {
                return Err(KinematicsError::InvalidInput {
                    field: name.into(),
                    value: compact(value),
                    expected: "a length in (0, 10) m".into(),
                });
            }
        }
        for (i, range) in params.joint_limits.iter().enumerate() {
            let pi = std::f64::consts::PI;
            let ok = range.lower.is_finite()
                && range.upper.is_finite()
                && range.lower < range.upper
                && range.lower >= -pi
                && range.upper <= pi;
            if !ok {
                return Err(KinematicsError::InvalidInput {
                    field: format!("joint_limits[{i}]"),
                    value: format!("[{}, {}]", Compact(range.lower), Compact(range.upper)),
                    expected: "lower < upper within [-pi, pi] rad".into(),
                });
            }
        }
        for (field, values) in [
            ("max_joint_speed", &params.max_joint_speed),
            ("max_joint_torque", &params.max_joint_torque),
        ] {
            if let Some(i) = values.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(KinematicsError::InvalidInput {
                    field: format!("{field}[{i}]"),
                    value: compact(values[i]),
                    expected: "a positive finite number".into(),
                });
            }
        }
        ensure_finite("tool.rotation_about_x", &[params.tool.rotation_about_x])?;
        ensure_finite("tool.offset_z", &[params.tool.offset_z])?;
        if params.tool.offset_z.abs() > 2.0 {
            return Err(KinematicsError::InvalidInput {
                field: "tool.offset_z".into(),
                value: compact(params.tool.offset_z),
                expected: "an offset within [-2, 2] m".into(),
            });
        }
        let tool = params.tool.isometry();
        let (d_se, d_ew) = (params.shoulder_to_elbow, params.elbow_to_wrist);
        let limit_trig = params
            .joint_limits
            .map(|r| [r.lower.sin_cos(), r.upper.sin_cos()]);
        let default_demand_bounds =
            DemandBounds::new(&params.joint_limits, &limit_trig, &Margins::default());
        Ok(ArmModel {
            twist_trig: Self::TWISTS.map(f64::sin_cos),
            limit_trig,
            tool_inverse: tool.inverse(),
            tool,
            params,
            default_demand_bounds,
            elbow_law: (d_se * d_se + d_ew * d_ew, 1.0 / (2.0 * d_se * d_ew)),
        })
    }

    /// cos q4 of the arm whose wrist centre is `distance` from its shoulder (unclamped).
    #[inline]
    pub(crate) fn elbow_cosine(&self, distance: f64) -> f64 {
        let (sum_of_squares, inverse_product) = self.elbow_law;
        (distance * distance - sum_of_squares) * inverse_product
    }

    /// The joint ranges as the feasible-psi analysis reads them under `Margins::default()`.
    #[inline]
    pub(crate) fn default_demand_bounds(&self) -> &DemandBounds {
        &self.default_demand_bounds
    }

    /// The iiwa 14 R820 with the thesis's tool point.
    pub fn iiwa14() -> Self {
        // The built-in parameters are constants that satisfy every check above.
        Self::new(ArmParameters::iiwa14()).expect("built-in iiwa 14 parameters are valid")
    }

    /// The same arm with another tool.
    pub fn with_tool(&self, tool: ToolTransform) -> Result<Self, KinematicsError> {
        let mut params = self.params.clone();
        params.tool = tool;
        Self::new(params)
    }

    /// The parameters the model was built from.
    pub fn parameters(&self) -> &ArmParameters {
        &self.params
    }

    /// DH offsets d1..d7 (metres).
    pub fn dh_offsets(&self) -> [f64; JOINT_COUNT] {
        let p = &self.params;
        [
            p.base_to_shoulder,
            0.0,
            p.shoulder_to_elbow,
            0.0,
            p.elbow_to_wrist,
            0.0,
            p.wrist_to_flange,
        ]
    }

    /// DH twists of the S-R-S chain (SPEC section 2), radians.
    const TWISTS: [f64; JOINT_COUNT] = {
        use std::f64::consts::FRAC_PI_2;
        [
            -FRAC_PI_2, FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2, 0.0,
        ]
    };

    /// DH twists alpha1..alpha7 (radians).
    pub fn dh_twists(&self) -> [f64; JOINT_COUNT] {
        Self::TWISTS
    }

    /// (sin, cos) of every joint's lower and upper limit.
    #[inline]
    pub(crate) fn limit_trigs(&self) -> &[[(f64, f64); 2]; JOINT_COUNT] {
        &self.limit_trig
    }

    /// (sin, cos) of the twist of joint `i` (0-based).
    #[inline]
    pub(crate) fn twist_trig(&self, i: usize) -> (f64, f64) {
        self.twist_trig[i]
    }

    /// Joint ranges.
    pub fn joint_limits(&self) -> &[JointRange; JOINT_COUNT] {
        &self.params.joint_limits
    }

    /// Joint speed limits, rad/s.
    pub fn max_joint_speed(&self) -> &Joints {
        &self.params.max_joint_speed
    }

    /// Flange-to-tool transform.
    pub fn tool(&self) -> &Isometry3<f64> {
        &self.tool
    }

    /// Flange pose that puts the tool at `tool_pose`.
    pub fn flange_from_tool(&self, tool_pose: &Isometry3<f64>) -> Isometry3<f64> {
        tool_pose * self.tool_inverse
    }

    /// Checks that `q` is finite and inside the joint limits shrunk by `margin`.
    pub fn check_joints(&self, q: &Joints, margin: f64) -> Result<(), KinematicsError> {
        ensure_finite("joints", q)?;
        for (i, (value, range)) in q.iter().zip(self.joint_limits()).enumerate() {
            if !range.contains(*value, margin) {
                return Err(KinematicsError::JointLimit {
                    joint: i + 1,
                    value: *value,
                    lower: range.lower + margin,
                    upper: range.upper - margin,
                });
            }
        }
        Ok(())
    }
}

impl Default for ArmModel {
    fn default() -> Self {
        Self::iiwa14()
    }
}
