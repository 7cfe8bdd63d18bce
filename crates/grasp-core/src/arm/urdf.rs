//! Robot descriptions loaded from URDF.
//!
//! A [`UrdfChain`] is the serial chain of a URDF between two named links, with its forward
//! kinematics evaluated in f64 with nalgebra. It exists so that the hand-written DH model
//! ([`crate::arm::ArmModel`]) and the URDF that physics engines and viewers load can be checked
//! against each other: [`UrdfChain::iiwa14`] reads the bundled `assets/iiwa14/iiwa14.urdf`,
//! whose flange pose equals [`crate::arm::ArmModel::flange_pose`] to rounding.
//!
//! Parsing is delegated to `urdf-rs`; everything after parsing (chain extraction, validation,
//! kinematics) is done here so that every failure is a typed [`UrdfError`] naming what is
//! wrong, never a panic.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

use super::model::JointRange;

/// The bundled iiwa 14 R820 description, embedded at compile time so that the chain can be
/// built without the source tree (an installed library or a Python wheel has no `assets/`).
const IIWA14_URDF: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/iiwa14/iiwa14.urdf"
));

/// Name given to URDF text that did not come from a file, used in error messages.
const STRING_SOURCE: &str = "<string>";

/// Base link of the bundled iiwa 14 description (the robot base frame of the DH model).
pub const IIWA14_BASE_LINK: &str = "iiwa_link_0";

/// Flange link of the bundled iiwa 14 description (DH frame 7, 0.126 m past the wrist centre).
pub const IIWA14_FLANGE_LINK: &str = "iiwa_link_flange";

/// The XML of the bundled iiwa 14 R820 URDF (`assets/iiwa14/iiwa14.urdf`), as embedded in the
/// library.
pub fn iiwa14_urdf_str() -> &'static str {
    IIWA14_URDF
}

/// Where the bundled iiwa 14 URDF lies in the source tree.
///
/// Tools that can only load a URDF from a file (physics engines, viewers) use this path; it
/// exists only where the crate was built from a checkout, so check before use and prefer
/// [`iiwa14_urdf_str`] for anything that can take the text.
pub fn iiwa14_urdf_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/iiwa14/iiwa14.urdf")
}

/// Why a URDF could not be loaded or evaluated.
///
/// Every variant names the file, link, joint or field at fault so that a user can fix the
/// description (or the call) without reading this module.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("cannot read URDF file {path}: {message}")]
    Io {
        /// Path that was given.
        path: String,
        /// The operating system's message.
        message: String,
    },
    /// The text is not a well-formed URDF.
    #[error("cannot parse URDF {file}: {message}")]
    Parse {
        /// File the text came from, or `<string>`.
        file: String,
        /// The message of the URDF parser.
        message: String,
    },
    /// A link named by the caller or by a joint is not declared in the URDF.
    #[error("link '{link}' ({role}) is not declared in URDF {file}")]
    MissingLink {
        /// Name of the link.
        link: String,
        /// Who refers to it: the requested base or tip, or a joint.
        role: String,
        /// File the URDF came from, or `<string>`.
        file: String,
    },
    /// There is no unique serial path of joints from the base to the tip.
    #[error("no serial chain from '{base}' to '{tip}' in URDF {file}: {reason}")]
    ChainNotFound {
        /// Requested base link.
        base: String,
        /// Requested tip link.
        tip: String,
        /// File the URDF came from, or `<string>`.
        file: String,
        /// Why the path could not be followed.
        reason: String,
    },
    /// A joint on the chain has a type a serial chain with one coordinate per joint cannot
    /// represent.
    #[error(
        "joint '{joint}' has unsupported type {joint_type}; expected revolute, continuous, prismatic or fixed"
    )]
    UnsupportedJoint {
        /// Name of the joint.
        joint: String,
        /// Its type as written in the URDF.
        joint_type: String,
    },
    /// A joint of the URDF has a value the kinematics cannot use (zero axis, non-finite origin,
    /// reversed limits).
    #[error("joint '{joint}': invalid {field} = {value}; expected {expected}")]
    InvalidJoint {
        /// Name of the joint.
        joint: String,
        /// The attribute at fault.
        field: String,
        /// Its value, formatted.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
    /// A value passed to a chain method is malformed.
    #[error("invalid joint input: {field} = {value}; expected {expected}")]
    InvalidInput {
        /// Name of the offending field.
        field: String,
        /// The value that was given, formatted.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
}

/// How a chain joint moves its child link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UrdfJointKind {
    /// Rotation about the axis, with position limits.
    Revolute,
    /// Rotation about the axis without position limits.
    Continuous,
    /// Translation along the axis, with position limits.
    Prismatic,
}

/// One movable joint of a [`UrdfChain`], as declared in the URDF.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfJoint {
    /// Joint name.
    pub name: String,
    /// How the joint moves.
    pub kind: UrdfJointKind,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Position range (rad or m); unbounded for continuous joints.
    pub range: JointRange,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
    /// Effort limit (N m or N).
    pub effort: f64,
}

/// What a segment does after its fixed origin transform.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Fixed,
    Rotation(Unit<Vector3<f64>>),
    Translation(Unit<Vector3<f64>>),
}

/// One joint of the path from base to tip: the fixed origin, then the joint's own motion.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    origin: Isometry3<f64>,
    motion: Motion,
}

/// Serial kinematic chain of a URDF from a base link to a tip link.
///
/// Fixed joints on the path are folded into the chain; every revolute, continuous or prismatic
/// joint contributes one coordinate, in order from base to tip.
#[derive(Debug, Clone, PartialEq)]
pub struct UrdfChain {
    robot_name: String,
    base: String,
    tip: String,
    segments: Vec<Segment>,
    joints: Vec<UrdfJoint>,
}

impl UrdfChain {
    /// Reads the URDF at `path` and extracts the chain from link `base` to link `tip`.
    pub fn from_file(path: impl AsRef<Path>, base: &str, tip: &str) -> Result<Self, UrdfError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        // Reading the file here rather than in urdf-rs keeps I/O failures apart from parse
        // failures and lets both name the file.
        let xml = std::fs::read_to_string(path).map_err(|e| UrdfError::Io {
            path: file.clone(),
            message: e.to_string(),
        })?;
        Self::from_source(&xml, &file, base, tip)
    }

    /// Parses URDF text and extracts the chain from link `base` to link `tip`.
    ///
    /// Named `from_str` after the URDF convention of reading "from string"; it takes the link
    /// names as well, so it is not the `FromStr` trait.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(xml: &str, base: &str, tip: &str) -> Result<Self, UrdfError> {
        Self::from_source(xml, STRING_SOURCE, base, tip)
    }

    /// The bundled iiwa 14 R820 from [`IIWA14_BASE_LINK`] to [`IIWA14_FLANGE_LINK`]: seven
    /// revolute joints whose flange pose equals the DH model's.
    ///
    /// Uses the embedded copy of the asset, so it works without the source tree.
    pub fn iiwa14() -> Result<Self, UrdfError> {
        Self::from_source(
            IIWA14_URDF,
            "assets/iiwa14/iiwa14.urdf (embedded)",
            IIWA14_BASE_LINK,
            IIWA14_FLANGE_LINK,
        )
    }

    fn from_source(xml: &str, file: &str, base: &str, tip: &str) -> Result<Self, UrdfError> {
        // urdf-rs accepts an empty document as a robot without links in some versions; an empty
        // file is always a mistake, so say so plainly.
        if xml.trim().is_empty() {
            return Err(UrdfError::Parse {
                file: file.into(),
                message: "the document is empty".into(),
            });
        }
        let robot = urdf_rs::read_from_string(xml).map_err(|e| UrdfError::Parse {
            file: file.into(),
            message: e.to_string(),
        })?;
        Self::from_robot(&robot, file, base, tip)
    }

    fn from_robot(
        robot: &urdf_rs::Robot,
        file: &str,
        base: &str,
        tip: &str,
    ) -> Result<Self, UrdfError> {
        let links: HashSet<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        for (link, role) in [(base, "requested base"), (tip, "requested tip")] {
            if !links.contains(link) {
                return Err(UrdfError::MissingLink {
                    link: link.into(),
                    role: role.into(),
                    file: file.into(),
                });
            }
        }
        let chain_error = |reason: String| UrdfError::ChainNotFound {
            base: base.into(),
            tip: tip.into(),
            file: file.into(),
            reason,
        };

        // A link that is the child of two joints makes the path ambiguous (the description is
        // a graph, not a tree); keep every parent joint so that case can be reported.
        let mut parents: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for joint in &robot.joints {
            parents
                .entry(joint.child.link.as_str())
                .or_default()
                .push(joint);
        }

        // Walk up from the tip: in a tree the path to any ancestor is unique, so side branches
        // (other tools, sensors) hanging off the chain do not matter.
        let mut path: Vec<&urdf_rs::Joint> = Vec::new();
        let mut visited: HashSet<&str> = HashSet::new();
        let mut link = tip;
        while link != base {
            if !visited.insert(link) {
                return Err(chain_error(format!(
                    "the joints form a loop through link '{link}'"
                )));
            }
            let joint = match parents.get(link).map(Vec::as_slice) {
                None | Some([]) => {
                    return Err(chain_error(format!(
                        "link '{link}' has no parent joint, \
                         so '{tip}' does not descend from '{base}'"
                    )));
                }
                Some([joint]) => *joint,
                Some(several) => {
                    let names: Vec<&str> = several.iter().map(|j| j.name.as_str()).collect();
                    return Err(chain_error(format!(
                        "link '{link}' is the child of several joints ({}), the path branches",
                        names.join(", ")
                    )));
                }
            };
            for (name, role) in [
                (joint.parent.link.as_str(), "parent"),
                (joint.child.link.as_str(), "child"),
            ] {
                if !links.contains(name) {
                    return Err(UrdfError::MissingLink {
                        link: name.into(),
                        role: format!("{role} of joint '{}'", joint.name),
                        file: file.into(),
                    });
                }
            }
            path.push(joint);
            link = joint.parent.link.as_str();
        }
        path.reverse();

        let mut segments = Vec::with_capacity(path.len());
        let mut joints = Vec::new();
        for joint in path {
            let (segment, movable) = segment_of(joint)?;
            segments.push(segment);
            joints.extend(movable);
        }
        Ok(UrdfChain {
            robot_name: robot.name.clone(),
            base: base.into(),
            tip: tip.into(),
            segments,
            joints,
        })
    }

    /// Name of the robot as declared in the URDF.
    pub fn robot_name(&self) -> &str {
        &self.robot_name
    }

    /// Base link of the chain: [`UrdfChain::forward`] gives poses in its frame.
    pub fn base_link(&self) -> &str {
        &self.base
    }

    /// Tip link of the chain.
    pub fn tip_link(&self) -> &str {
        &self.tip
    }

    /// Number of movable joints, the length [`UrdfChain::forward`] expects.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The movable joints from base to tip.
    pub fn joints(&self) -> &[UrdfJoint] {
        &self.joints
    }

    /// Names of the movable joints from base to tip.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Position range of each movable joint; continuous joints get `[-inf, inf]`.
    pub fn joint_limits(&self) -> Vec<JointRange> {
        self.joints.iter().map(|j| j.range).collect()
    }

    /// Velocity limit of each movable joint (rad/s or m/s).
    pub fn velocity_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.velocity).collect()
    }

    /// Effort limit of each movable joint (N m or N).
    pub fn effort_limits(&self) -> Vec<f64> {
        self.joints.iter().map(|j| j.effort).collect()
    }

    /// Pose of the tip link in the base-link frame for joint positions `q` (one per movable
    /// joint, base to tip).
    ///
    /// Positions outside the joint limits are accepted, as in the DH model, so that callers
    /// can evaluate the kinematics anywhere; only a wrong length or a non-finite value is an
    /// error.
    pub fn forward(&self, q: &[f64]) -> Result<Isometry3<f64>, UrdfError> {
        if q.len() != self.joints.len() {
            return Err(UrdfError::InvalidInput {
                field: "q".into(),
                value: format!("{} values", q.len()),
                expected: format!(
                    "{} values, one per movable joint ({})",
                    self.joints.len(),
                    self.joint_names().join(", ")
                ),
            });
        }
        if let Some(i) = q.iter().position(|v| !v.is_finite()) {
            return Err(UrdfError::InvalidInput {
                field: format!("q[{i}] ({})", self.joints[i].name),
                value: format!("{}", q[i]),
                expected: "a finite number".into(),
            });
        }
        let mut pose = Isometry3::identity();
        let mut next = q.iter();
        for segment in &self.segments {
            pose *= segment.origin;
            // Each movable segment consumes one coordinate; the length check above guarantees
            // there is one, and a fixed segment consumes none.
            match segment.motion {
                Motion::Fixed => {}
                Motion::Rotation(axis) => {
                    if let Some(&angle) = next.next() {
                        pose *= UnitQuaternion::from_axis_angle(&axis, angle);
                    }
                }
                Motion::Translation(axis) => {
                    if let Some(&distance) = next.next() {
                        pose *= Translation3::from(axis.into_inner() * distance);
                    }
                }
            }
        }
        Ok(pose)
    }
}

/// The URDF origin `Trans(xyz) * Rot(rpy)`, with `Rot = Rz(yaw) Ry(pitch) Rx(roll)`.
///
/// Written out rather than using nalgebra's Euler-angle constructor so that the URDF
/// convention (fixed-axis roll, then pitch, then yaw) is visible where it is relied on.
fn origin_isometry(xyz: &[f64; 3], rpy: &[f64; 3]) -> Isometry3<f64> {
    let [roll, pitch, yaw] = *rpy;
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
        * UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
    Isometry3::from_parts(Translation3::new(xyz[0], xyz[1], xyz[2]), rotation)
}

/// Validates one joint of the path and turns it into a segment (and, if it moves, a
/// [`UrdfJoint`]).
fn segment_of(joint: &urdf_rs::Joint) -> Result<(Segment, Option<UrdfJoint>), UrdfError> {
    use urdf_rs::JointType;

    let invalid = |field: &str, value: String, expected: &str| UrdfError::InvalidJoint {
        joint: joint.name.clone(),
        field: field.into(),
        value,
        expected: expected.into(),
    };
    // urdf-rs parses "nan" and "inf" as numbers; a non-finite origin would silently poison
    // every pose downstream.
    for (field, values) in [
        ("origin xyz", &joint.origin.xyz.0),
        ("origin rpy", &joint.origin.rpy.0),
    ] {
        if values.iter().any(|v| !v.is_finite()) {
            return Err(invalid(
                field,
                format!("{values:?}"),
                "three finite numbers",
            ));
        }
    }
    let origin = origin_isometry(&joint.origin.xyz.0, &joint.origin.rpy.0);

    let kind = match joint.joint_type {
        JointType::Fixed => {
            return Ok((
                Segment {
                    origin,
                    motion: Motion::Fixed,
                },
                None,
            ))
        }
        JointType::Revolute => UrdfJointKind::Revolute,
        JointType::Continuous => UrdfJointKind::Continuous,
        JointType::Prismatic => UrdfJointKind::Prismatic,
        ref other => {
            return Err(UrdfError::UnsupportedJoint {
                joint: joint.name.clone(),
                joint_type: format!("{other:?}").to_lowercase(),
            })
        }
    };
    // A mimic joint is driven by another joint; treating it as an independent coordinate
    // would give a chain with the wrong number of degrees of freedom.
    if let Some(mimic) = &joint.mimic {
        return Err(UrdfError::UnsupportedJoint {
            joint: joint.name.clone(),
            joint_type: format!(
                "{} mimicking '{}'",
                format!("{:?}", joint.joint_type).to_lowercase(),
                mimic.joint
            ),
        });
    }

    let xyz = joint.axis.xyz.0;
    let axis = Vector3::new(xyz[0], xyz[1], xyz[2]);
    // The URDF axis need not be unit length; normalise it, but a (near) zero vector has no
    // direction at all.
    let axis = match Unit::try_new(axis, 1e-9) {
        Some(axis) if axis.iter().all(|v| v.is_finite()) => axis,
        _ => {
            return Err(invalid(
                "axis xyz",
                format!("{xyz:?}"),
                "a finite non-zero vector",
            ))
        }
    };

    let limit = &joint.limit;
    let range = if kind == UrdfJointKind::Continuous {
        JointRange {
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
        }
    } else {
        // URDF 1.2 allows omitted (infinite) position limits, so only NaN and reversed limits
        // are rejected here.
        if limit.lower.is_nan() || limit.upper.is_nan() || limit.lower > limit.upper {
            return Err(invalid(
                "limit lower/upper",
                format!("[{}, {}]", limit.lower, limit.upper),
                "lower <= upper",
            ));
        }
        JointRange {
            lower: limit.lower,
            upper: limit.upper,
        }
    };
    for (field, value) in [
        ("limit velocity", limit.velocity),
        ("limit effort", limit.effort),
    ] {
        if value.is_nan() || value < 0.0 {
            return Err(invalid(field, format!("{value}"), "a non-negative number"));
        }
    }

    let motion = match kind {
        UrdfJointKind::Prismatic => Motion::Translation(axis),
        UrdfJointKind::Revolute | UrdfJointKind::Continuous => Motion::Rotation(axis),
    };
    Ok((
        Segment { origin, motion },
        Some(UrdfJoint {
            name: joint.name.clone(),
            kind,
            axis,
            range,
            velocity: limit.velocity,
            effort: limit.effort,
        }),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn origin_follows_the_urdf_rpy_convention() {
        let rpy = [0.3, -0.7, 1.9];
        let ours = origin_isometry(&[0.0; 3], &rpy);
        let nalgebra_rpy = UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]);
        assert!(ours.rotation.angle_to(&nalgebra_rpy) < 1e-14);
    }

    #[test]
    fn prismatic_and_continuous_joints_and_side_branches() {
        let xml = r#"<robot name="r">
            <link name="a"/><link name="b"/><link name="c"/><link name="side"/>
            <joint name="slide" type="prismatic">
              <parent link="a"/><child link="b"/><axis xyz="0 0 2"/>
              <limit lower="0" upper="1" effort="10" velocity="0.5"/>
            </joint>
            <joint name="spin" type="continuous">
              <parent link="b"/><child link="c"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
            </joint>
            <joint name="branch" type="fixed"><parent link="b"/><child link="side"/></joint>
        </robot>"#;
        let chain = UrdfChain::from_str(xml, "a", "c").unwrap();
        assert_eq!(chain.joint_names(), ["slide", "spin"]);
        assert_eq!(chain.joint_limits()[1].upper, f64::INFINITY);
        let pose = chain.forward(&[0.25, std::f64::consts::FRAC_PI_2]).unwrap();
        assert!((pose.translation.vector - Vector3::new(1.0, 0.0, 0.25)).norm() < 1e-15);
        assert!((pose.rotation * Vector3::x() - Vector3::y()).norm() < 1e-15);
    }

    #[test]
    fn rejects_zero_axis_and_floating_joints() {
        let joint = |kind: &str, axis: &str| {
            format!(
                r#"<robot name="r"><link name="a"/><link name="b"/>
                <joint name="j" type="{kind}"><parent link="a"/><child link="b"/>
                <axis xyz="{axis}"/><limit lower="-1" upper="1" effort="1" velocity="1"/>
                </joint></robot>"#
            )
        };
        let err = UrdfChain::from_str(&joint("revolute", "0 0 0"), "a", "b").unwrap_err();
        assert!(err.to_string().contains("axis xyz"), "{err}");
        let err = UrdfChain::from_str(&joint("floating", "0 0 1"), "a", "b").unwrap_err();
        assert!(err.to_string().contains("floating"), "{err}");
    }
}
