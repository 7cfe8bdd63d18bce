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
use std::path::{Component, Path, PathBuf};

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use thiserror::Error;

use super::model::JointRange;
use crate::bounded_read::{self, FileKind, ReadError};
use crate::float_text::Compact;

/// The bundled iiwa 14 R820 description, embedded at compile time so that the chain can be
/// built without the source tree (an installed library or a Python wheel has no `assets/`).
const IIWA14_URDF: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../assets/iiwa14/iiwa14.urdf"
));

/// Name given to URDF text that did not come from a file, used in error messages.
const STRING_SOURCE: &str = "<string>";

/// Largest URDF file read, bytes. Real descriptions (xacro output included) are well below a
/// megabyte; the cap keeps a wrong path (a disk image, a log) from being read into memory.
pub const MAX_URDF_BYTES: u64 = 64 << 20;

/// Deepest element nesting accepted. A URDF needs five levels (robot, link, visual, geometry,
/// mesh); urdf-rs walks, prints and drops its element tree recursively, so a hostile file
/// nested thousands deep would overflow the stack before it could report anything.
pub const MAX_URDF_DEPTH: usize = 64;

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
    /// The file is larger than [`MAX_URDF_BYTES`].
    #[error("URDF file {path} is {bytes} bytes, above the limit of {limit} bytes")]
    TooLarge {
        /// Path that was given.
        path: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        limit: u64,
    },
    /// The path names something other than a regular file (a FIFO, a device, a directory),
    /// refused before anything is read.
    #[error("URDF file {path}: not a regular file ({kind})")]
    NotRegularFile {
        /// Path that was given.
        path: String,
        /// What it is.
        kind: FileKind,
    },
    /// The elements are nested deeper than [`MAX_URDF_DEPTH`].
    #[error("URDF {file}: line {line}: elements nested more than {limit} deep")]
    TooDeep {
        /// File the text came from, or `<string>`.
        file: String,
        /// 1-based line of the element that went past the limit.
        line: usize,
        /// The limit.
        limit: usize,
    },
    /// A file named inside the URDF (a mesh) would lie outside the URDF's folder: an absolute
    /// path, a path that climbs out with `..`, or a URL.
    #[error(
        "URDF {file}{}: link '{link}' names the mesh file {path:?}, which {reason}; \
         files named in a URDF must lie inside its folder",
        line.map(|l| format!(": line {l}")).unwrap_or_default()
    )]
    UnsafePath {
        /// File the URDF came from, or `<string>`.
        file: String,
        /// 1-based line of the reference, where it could be found in the text.
        line: Option<usize>,
        /// Link whose visual or collision geometry names the file.
        link: String,
        /// The path as written in the URDF.
        path: String,
        /// What is wrong with it.
        reason: String,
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
        "URDF {file}: joint '{joint}' has unsupported type {joint_type}; expected revolute, continuous, prismatic or fixed"
    )]
    UnsupportedJoint {
        /// File the URDF came from, or `<string>`.
        file: String,
        /// Name of the joint.
        joint: String,
        /// Its type as written in the URDF.
        joint_type: String,
    },
    /// A joint of the URDF has a value the kinematics cannot use (zero axis, non-finite origin,
    /// reversed limits).
    #[error("URDF {file}: joint '{joint}': invalid {field} = {value}; expected {expected}")]
    InvalidJoint {
        /// File the URDF came from, or `<string>`.
        file: String,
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
    ///
    /// Files larger than [`MAX_URDF_BYTES`] are refused unread; mesh files named in the URDF
    /// must lie inside its folder (see [`check_model_path`]), although the chain itself never
    /// opens them.
    pub fn from_file(path: impl AsRef<Path>, base: &str, tip: &str) -> Result<Self, UrdfError> {
        let path = path.as_ref();
        let xml = read_urdf_text(path)?;
        Self::from_named_str(&xml, &path.display().to_string(), base, tip)
    }

    /// Parses URDF text and extracts the chain from link `base` to link `tip`.
    ///
    /// Named `from_str` after the URDF convention of reading "from string"; it takes the link
    /// names as well, so it is not the `FromStr` trait.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(xml: &str, base: &str, tip: &str) -> Result<Self, UrdfError> {
        Self::from_named_str(xml, STRING_SOURCE, base, tip)
    }

    /// The bundled iiwa 14 R820 from [`IIWA14_BASE_LINK`] to [`IIWA14_FLANGE_LINK`]: seven
    /// revolute joints whose flange pose equals the DH model's.
    ///
    /// Uses the embedded copy of the asset, so it works without the source tree.
    pub fn iiwa14() -> Result<Self, UrdfError> {
        Self::from_named_str(
            IIWA14_URDF,
            "assets/iiwa14/iiwa14.urdf (embedded)",
            IIWA14_BASE_LINK,
            IIWA14_FLANGE_LINK,
        )
    }

    /// Parses URDF text that came from `file` (used in error messages only; nothing is read
    /// from disk) and extracts the chain from link `base` to link `tip`.
    ///
    /// This is what [`UrdfChain::from_file`] does after reading the file; it exists so that
    /// text from elsewhere (an archive, a network message, a fuzzer) is checked the same way
    /// and its errors still name where it came from.
    pub fn from_named_str(xml: &str, file: &str, base: &str, tip: &str) -> Result<Self, UrdfError> {
        let robot = parse_robot(xml, file)?;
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
            let (segment, movable) = segment_of(joint, file)?;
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
                value: Compact(q[i]).to_string(),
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
        // Finite origins and coordinates can still overflow (a prismatic joint at 1e308 m);
        // an infinite pose must not reach a caller as if it were one.
        let finite = pose.translation.vector.iter().all(|v| v.is_finite())
            && pose.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(UrdfError::InvalidInput {
                field: "q".into(),
                value: format!("{q:?}"),
                expected: "joint positions whose tip pose is finite".into(),
            });
        }
        Ok(pose)
    }
}

/// The text of the URDF file at `path`: a regular file of at most [`MAX_URDF_BYTES`], UTF-8.
/// Reading it here rather than in urdf-rs keeps I/O failures apart from parse failures and
/// lets both name the file.
pub(crate) fn read_urdf_text(path: &Path) -> Result<String, UrdfError> {
    let file = path.display().to_string();
    let bytes = bounded_read::read_regular(path, MAX_URDF_BYTES).map_err(|e| match e {
        ReadError::Io(e) => UrdfError::Io {
            path: file.clone(),
            message: e.to_string(),
        },
        ReadError::NotRegular(kind) => UrdfError::NotRegularFile {
            path: file.clone(),
            kind,
        },
        ReadError::TooLarge { bytes, limit } => UrdfError::TooLarge {
            path: file.clone(),
            bytes,
            limit,
        },
    })?;
    String::from_utf8(bytes).map_err(|e| UrdfError::Io {
        path: file.clone(),
        message: format!(
            "stream did not contain valid UTF-8 (at byte {})",
            e.utf8_error().valid_up_to()
        ),
    })
}

/// Parses URDF text with urdf-rs after the checks urdf-rs does not make: an empty document,
/// nesting deep enough to overflow its recursion, and mesh paths that leave the folder.
/// The object URDF reader ([`crate::objects::urdf_object`]) shares it, so that both readers
/// keep the same rules.
pub(crate) fn parse_robot(xml: &str, file: &str) -> Result<urdf_rs::Robot, UrdfError> {
    // urdf-rs accepts an empty document as a robot without links in some versions; an empty
    // file is always a mistake, so say so plainly.
    if xml.trim().is_empty() {
        return Err(UrdfError::Parse {
            file: file.into(),
            message: "the document is empty".into(),
        });
    }
    if let Some(line) = nesting_beyond(xml, MAX_URDF_DEPTH) {
        return Err(UrdfError::TooDeep {
            file: file.into(),
            line,
            limit: MAX_URDF_DEPTH,
        });
    }
    let robot = urdf_rs::read_from_string(xml).map_err(|e| UrdfError::Parse {
        file: file.into(),
        message: e.to_string(),
    })?;
    check_mesh_paths(&robot, xml, file)?;
    Ok(robot)
}

/// The 1-based line of the first element nested deeper than `limit`, if any.
///
/// A lexical scan (comments, CDATA, processing instructions, declarations and quoted attribute
/// values skipped): it over-counts only in documents the XML parser rejects anyway, so every
/// document it lets through is at most `limit` deep.
fn nesting_beyond(xml: &str, limit: usize) -> Option<usize> {
    let bytes = xml.as_bytes();
    let line_at = |i: usize| bytes[..i].iter().filter(|&&b| b == b'\n').count() + 1;
    let skip_past = |from: usize, end: &[u8]| {
        bytes[from..]
            .windows(end.len())
            .position(|w| w == end)
            .map_or(bytes.len(), |p| from + p + end.len())
    };
    let mut depth = 0usize;
    let mut i = 0usize;
    while i < bytes.len() {
        if bytes[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &bytes[i..];
        if rest.starts_with(b"<!--") {
            i = skip_past(i + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = skip_past(i + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = skip_past(i + 2, b"?>");
        } else if rest.starts_with(b"<!") || rest.starts_with(b"</") {
            if rest.starts_with(b"</") {
                depth = depth.saturating_sub(1);
            }
            i = skip_past(i + 2, b">");
        } else {
            // An opening tag: find its end outside quoted attribute values.
            let start = i;
            let mut quote = None;
            let mut j = i + 1;
            let mut self_closing = false;
            while j < bytes.len() {
                let b = bytes[j];
                match quote {
                    Some(q) if b == q => quote = None,
                    Some(_) => {}
                    None if b == b'"' || b == b'\'' => quote = Some(b),
                    None if b == b'>' => {
                        self_closing = bytes[j - 1] == b'/';
                        break;
                    }
                    None => {}
                }
                j += 1;
            }
            if !self_closing {
                depth += 1;
                if depth > limit {
                    return Some(line_at(start));
                }
            }
            i = j + 1;
        }
    }
    None
}

/// Checks every mesh file named by a link's visual or collision geometry with
/// [`check_model_path`].
fn check_mesh_paths(robot: &urdf_rs::Robot, xml: &str, file: &str) -> Result<(), UrdfError> {
    for link in &robot.links {
        let geometries = link
            .visual
            .iter()
            .map(|v| &v.geometry)
            .chain(link.collision.iter().map(|c| &c.geometry));
        for geometry in geometries {
            if let urdf_rs::Geometry::Mesh { filename, .. } = geometry {
                if let Err(reason) = check_model_path(filename) {
                    // The line helps in a long file; the attribute may be written with
                    // entities or other quotes, in which case it is simply not given.
                    let line = [format!("\"{filename}\""), format!("'{filename}'")]
                        .iter()
                        .find_map(|needle| xml.find(needle.as_str()))
                        .map(|at| xml[..at].matches('\n').count() + 1);
                    return Err(UrdfError::UnsafePath {
                        file: file.into(),
                        line,
                        link: link.name.clone(),
                        path: filename.clone(),
                        reason,
                    });
                }
            }
        }
    }
    Ok(())
}

/// Checks a file reference written inside a model file (a URDF mesh `filename`) and returns
/// it as a relative path that stays inside the model's folder, or why it does not.
///
/// Accepted: relative paths whose `..` never climb above the folder (`meshes/palm.stl`,
/// `a/../b.stl`), and ROS `package://NAME/PATH` references whose PATH obeys the same rule
/// (returned as `NAME/PATH`, relative to the package root). Refused: empty names, absolute
/// paths (`/etc/passwd`, `C:\x`, `\\server\share`), `file://` and every other URL scheme, and
/// NUL bytes. The check is lexical, so it holds whatever exists on disk; symbolic links inside
/// the folder are the folder owner's choice.
pub fn check_model_path(reference: &str) -> Result<PathBuf, String> {
    if reference.is_empty() {
        return Err("is empty".into());
    }
    if reference.contains('\0') {
        return Err("contains a NUL byte".into());
    }
    let relative = if let Some(rest) = reference.strip_prefix("package://") {
        let (package, path) = rest.split_once('/').unwrap_or((rest, ""));
        if package.is_empty() || package == "." || package == ".." || package.contains('\\') {
            return Err(format!("names no valid package ({package:?})"));
        }
        if path.is_empty() {
            return Err("names a package but no file in it".into());
        }
        let inner = check_relative(path)?;
        return Ok(Path::new(package).join(inner));
    } else if let Some((scheme, _)) = reference.split_once("://") {
        return Err(format!(
            "is a {scheme}:// URL, not a path inside the folder"
        ));
    } else {
        reference
    };
    check_relative(relative)
}

/// The lexical part of [`check_model_path`]: `path` relative and never above its start.
fn check_relative(path: &str) -> Result<PathBuf, String> {
    let bytes = path.as_bytes();
    // Judged on the text rather than with `Path::is_absolute`, so that a Windows path in a
    // file read on Linux (or the reverse) is refused too.
    let drive = bytes.len() >= 2 && bytes[0].is_ascii_alphabetic() && bytes[1] == b':';
    if path.starts_with('/') || path.starts_with('\\') || drive {
        return Err("is an absolute path".into());
    }
    let mut parts: Vec<&str> = Vec::new();
    for part in path.split(['/', '\\']) {
        match part {
            "" | "." => {}
            ".." => {
                if parts.pop().is_none() {
                    return Err("climbs out of the folder with '..'".into());
                }
            }
            other => parts.push(other),
        }
    }
    if parts.is_empty() {
        return Err("names the folder itself, not a file".into());
    }
    let resolved: PathBuf = parts.iter().collect();
    // Belt and braces: nothing above should leave a root, prefix or parent component.
    if resolved
        .components()
        .any(|c| !matches!(c, Component::Normal(_)))
    {
        return Err("is not a plain relative path".into());
    }
    Ok(resolved)
}

/// Largest joint origin offset accepted, metres (see [`segment_of`]).
const MAX_ORIGIN_OFFSET: f64 = 1000.0;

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
fn segment_of(
    joint: &urdf_rs::Joint,
    file: &str,
) -> Result<(Segment, Option<UrdfJoint>), UrdfError> {
    use urdf_rs::JointType;

    let invalid = |field: &str, value: String, expected: &str| UrdfError::InvalidJoint {
        file: file.into(),
        joint: joint.name.clone(),
        field: field.into(),
        value,
        expected: expected.into(),
    };
    // urdf-rs parses "nan" and "inf" as numbers; a non-finite origin would silently poison
    // every pose downstream. Offsets are bounded too: a chain of 1e308 m offsets overflows to
    // an infinite pose, and no robot is a kilometre long.
    let (xyz, rpy) = (&joint.origin.xyz.0, &joint.origin.rpy.0);
    // `is_finite` first: NaN fails every comparison.
    if xyz
        .iter()
        .any(|v| !v.is_finite() || v.abs() > MAX_ORIGIN_OFFSET)
    {
        return Err(invalid(
            "origin xyz",
            format!("{xyz:?}"),
            "three finite numbers within +-1000 m",
        ));
    }
    if rpy.iter().any(|v| !v.is_finite()) {
        return Err(invalid(
            "origin rpy",
            format!("{rpy:?}"),
            "three finite numbers",
        ));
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
                file: file.into(),
                joint: joint.name.clone(),
                joint_type: format!("{other:?}").to_lowercase(),
            })
        }
    };
    // A mimic joint is driven by another joint; treating it as an independent coordinate
    // would give a chain with the wrong number of degrees of freedom.
    if let Some(mimic) = &joint.mimic {
        return Err(UrdfError::UnsupportedJoint {
            file: file.into(),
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
        // A revolute or prismatic joint has a range; one without bounds is a continuous
        // joint, and an infinite bound would reach the kinematics and the physics as a limit.
        for (field, value) in [("limit lower", limit.lower), ("limit upper", limit.upper)] {
            if !value.is_finite() {
                return Err(invalid(
                    field,
                    Compact(value).to_string(),
                    &format!(
                        "a finite number (a {} joint has finite limits; an unbounded revolute \
                         joint is type=\"continuous\")",
                        format!("{:?}", joint.joint_type).to_lowercase()
                    ),
                ));
            }
        }
        if limit.lower > limit.upper {
            return Err(invalid(
                "limit lower/upper",
                format!("[{}, {}]", Compact(limit.lower), Compact(limit.upper)),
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
            return Err(invalid(
                field,
                Compact(value).to_string(),
                "a non-negative number",
            ));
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
