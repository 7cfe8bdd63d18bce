//! Object URDFs: the single-link descriptions of graspable objects that simulators ship (a
//! collision or visual mesh with a `scale`, an inertial mass, a friction coefficient).
//!
//! The text goes through the same guards as the arm's reader ([`crate::arm::urdf`]): files
//! larger than [`MAX_URDF_BYTES`](crate::arm::urdf::MAX_URDF_BYTES) are refused unread, elements nested deeper than
//! [`MAX_URDF_DEPTH`] are refused before urdf-rs recurses into them, and every mesh path must
//! stay inside the URDF's folder ([`check_model_path`]). A `package://NAME/PATH` reference
//! resolves against the nearest folder named `NAME` that holds the URDF (the package root of
//! a ROS layout such as `NAME/urdf/object.urdf` with `NAME/meshes/object.obj`), or against the
//! URDF's own folder when no such folder is found; `PATH` may not climb out of it.
//!
//! Friction is not part of the URDF standard; the two common extensions are read: PyBullet's
//! `<contact><lateral_friction value="..."/></contact>` inside the link and Gazebo's
//! `<gazebo><mu1>...</mu1></gazebo>` (or `<mu>`).

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use quick_xml::events::Event;
use thiserror::Error;

use crate::arm::urdf::{check_model_path, parse_robot, read_urdf_text, UrdfError, MAX_URDF_DEPTH};
use crate::float_text::Compact;

/// Largest offset of a geometry origin accepted, metres (the arm's reader has the same cap on
/// joint origins): beyond it a file is broken, not a description of a graspable object.
const MAX_ORIGIN_OFFSET: f64 = 1000.0;

/// Largest friction coefficient accepted from a file (the task's own friction settings end
/// there too).
pub const MAX_FRICTION: f64 = 10.0;

/// Why an object URDF could not be used.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ObjectUrdfError {
    /// The file could not be read or parsed, or it breaks a rule of the URDF reader (size,
    /// depth, a mesh path outside the folder).
    #[error(transparent)]
    Urdf(#[from] UrdfError),
    /// The description is not one object: no link with a mesh, several, or several meshes.
    #[error("object URDF {file}: {message}")]
    NotAnObject {
        /// The file (or the label of the text).
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A value of the object's link is out of range.
    #[error("object URDF {file}: link '{link}': invalid {field} = {value}; expected {expected}")]
    Invalid {
        /// The file (or the label of the text).
        file: String,
        /// The link.
        link: String,
        /// The element or attribute.
        field: String,
        /// The value found.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
}

/// What an object URDF says about its object.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectUrdf {
    /// The `<robot name>`.
    pub robot: String,
    /// The link holding the object's geometry.
    pub link: String,
    /// The mesh `filename` as written.
    pub mesh_reference: String,
    /// The mesh path relative to its root (the URDF's folder, or the package root for a
    /// `package://` reference, whose package name is [`ObjectUrdf::package`]).
    pub mesh_path: PathBuf,
    /// The package of a `package://NAME/PATH` reference.
    pub package: Option<String>,
    /// The mesh `scale` (1 1 1 when absent).
    pub scale: [f64; 3],
    /// The geometry's `<origin>` in the link frame.
    pub origin: Isometry3<f64>,
    /// The inertial mass, kg; `None` when the link gives none (or 0).
    pub mass: Option<f64>,
    /// The friction coefficient of a `<contact>` or `<gazebo>` element, if any.
    pub friction: Option<f64>,
    /// Whether the mesh is the collision geometry (else the visual one).
    pub from_collision: bool,
}

/// Reads the object URDF at `path` (at most
/// [`MAX_URDF_BYTES`](crate::arm::urdf::MAX_URDF_BYTES)) and returns it with the path
/// of its mesh file (which this does not open).
pub fn read_object_urdf(path: &Path) -> Result<(ObjectUrdf, PathBuf), ObjectUrdfError> {
    let xml = read_urdf_text(path)?;
    let file = path.display().to_string();
    let urdf = parse_object_urdf(&xml, &file)?;
    let mesh = urdf.mesh_file(path);
    Ok((urdf, mesh))
}

/// Parses object URDF text that came from `file` (used in messages only; nothing is read).
pub fn parse_object_urdf(xml: &str, file: &str) -> Result<ObjectUrdf, ObjectUrdfError> {
    let robot = parse_robot(xml, file)?;
    let not_object = |message: String| ObjectUrdfError::NotAnObject {
        file: file.to_string(),
        message,
    };
    let has_mesh = |l: &urdf_rs::Link| {
        l.collision
            .iter()
            .map(|c| &c.geometry)
            .chain(l.visual.iter().map(|v| &v.geometry))
            .any(|g| matches!(g, urdf_rs::Geometry::Mesh { .. }))
    };
    let with_mesh: Vec<&urdf_rs::Link> = robot.links.iter().filter(|l| has_mesh(l)).collect();
    let link = match with_mesh.as_slice() {
        [one] => *one,
        [] => {
            return Err(not_object(
                "no link has a mesh geometry (an object URDF names its mesh in a <collision> \
                 or <visual> <geometry><mesh filename=.../>; boxes, cylinders and spheres are \
                 not read)"
                    .into(),
            ))
        }
        many => {
            let names: Vec<&str> = many.iter().map(|l| l.name.as_str()).collect();
            return Err(not_object(format!(
                "{} links have mesh geometry ({}); an object URDF has one",
                many.len(),
                names.join(", ")
            )));
        }
    };
    let collision = meshes(link.collision.iter().map(|c| (&c.geometry, &c.origin)));
    let visual = meshes(link.visual.iter().map(|v| (&v.geometry, &v.origin)));
    let (chosen, from_collision, kind) = if collision.is_empty() {
        (visual, false, "visual")
    } else {
        (collision, true, "collision")
    };
    let (reference, scale, pose) = match chosen.as_slice() {
        [one] => *one,
        many => {
            return Err(not_object(format!(
                "link '{}' has {} {kind} meshes; one is supported (merge them into one file)",
                link.name,
                many.len()
            )))
        }
    };
    let invalid = |field: &str, value: String, expected: &str| ObjectUrdfError::Invalid {
        file: file.to_string(),
        link: link.name.clone(),
        field: field.to_string(),
        value,
        expected: expected.to_string(),
    };
    // parse_robot has checked every mesh path already; this gives the relative path.
    let mesh_path = check_model_path(reference).map_err(|reason| {
        invalid(
            "mesh filename",
            format!("{reference:?}"),
            &format!("a path inside the URDF's folder (it {reason})"),
        )
    })?;
    let package = reference
        .strip_prefix("package://")
        .and_then(|rest| rest.split('/').next())
        .map(str::to_string);
    let scale = scale.map_or([1.0; 3], |s| s.0);
    if !scale.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Err(invalid(
            "mesh scale",
            format!("{scale:?}"),
            "three positive finite factors (a negative factor would mirror the mesh)",
        ));
    }
    let (xyz, rpy) = (pose.xyz.0, pose.rpy.0);
    if !xyz
        .iter()
        .chain(rpy.iter())
        .all(|v| v.is_finite() && v.abs() <= MAX_ORIGIN_OFFSET)
    {
        return Err(invalid(
            &format!("{kind} origin"),
            format!("xyz {xyz:?} rpy {rpy:?}"),
            &format!("finite values of at most {MAX_ORIGIN_OFFSET} in magnitude"),
        ));
    }
    let origin = Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    );
    let m = link.inertial.mass.value;
    let mass = if m == 0.0 {
        None
    } else if m.is_finite() && m > 0.0 {
        Some(m)
    } else {
        return Err(invalid(
            "inertial mass",
            Compact(m).to_string(),
            "a positive finite mass in kg (or none)",
        ));
    };
    let friction = match friction_of(xml, file)? {
        Some(mu) if !(mu.is_finite() && (0.0..=MAX_FRICTION).contains(&mu)) => {
            return Err(invalid(
                "friction",
                Compact(mu).to_string(),
                &format!("a finite coefficient in [0, {MAX_FRICTION}]"),
            ))
        }
        other => other,
    };
    Ok(ObjectUrdf {
        robot: robot.name.clone(),
        link: link.name.clone(),
        mesh_reference: reference.clone(),
        mesh_path,
        package,
        scale,
        origin,
        mass,
        friction,
        from_collision,
    })
}

impl ObjectUrdf {
    /// The mesh file of the URDF at `urdf_path` (see the module docs for `package://`).
    pub fn mesh_file(&self, urdf_path: &Path) -> PathBuf {
        let folder = urdf_path.parent().unwrap_or(Path::new(""));
        match &self.package {
            None => folder.join(&self.mesh_path),
            Some(package) => {
                // mesh_path is NAME/PATH; the root is the folder called NAME around the URDF.
                let inner: PathBuf = self.mesh_path.components().skip(1).collect();
                let root = folder
                    .ancestors()
                    .find(|a| a.file_name().is_some_and(|n| n == package.as_str()))
                    .unwrap_or(folder);
                root.join(inner)
            }
        }
    }
}

/// The mesh geometries among `geometries`, as (filename, scale, origin).
fn meshes<'a>(
    geometries: impl Iterator<Item = (&'a urdf_rs::Geometry, &'a urdf_rs::Pose)>,
) -> Vec<(&'a String, Option<urdf_rs::Vec3>, &'a urdf_rs::Pose)> {
    geometries
        .filter_map(|(g, pose)| match g {
            urdf_rs::Geometry::Mesh { filename, scale } => Some((filename, *scale, pose)),
            _ => None,
        })
        .collect()
}

/// The friction coefficient of PyBullet's `<contact><lateral_friction value=.../>` or of
/// Gazebo's `<gazebo>` `<mu1>` / `<mu>`, the first found (contact before gazebo).
fn friction_of(xml: &str, file: &str) -> Result<Option<f64>, ObjectUrdfError> {
    let mut reader = quick_xml::Reader::from_str(xml);
    let mut stack: Vec<Vec<u8>> = Vec::new();
    let mut contact: Option<f64> = None;
    let mut gazebo: Option<f64> = None;
    let parse_error = |message: String| {
        ObjectUrdfError::Urdf(UrdfError::Parse {
            file: file.to_string(),
            message,
        })
    };
    let number = |text: &str, what: &str| {
        text.trim().parse::<f64>().map_err(|_| {
            parse_error(format!(
                "{what} {:?} is not a number",
                text.chars().take(40).collect::<String>()
            ))
        })
    };
    loop {
        let event = reader
            .read_event()
            .map_err(|e| parse_error(e.to_string()))?;
        let is_start = matches!(event, Event::Start(_));
        match event {
            Event::Start(e) | Event::Empty(e)
                if e.local_name().as_ref() == b"lateral_friction"
                    && stack.last().is_some_and(|p| p == b"contact")
                    && contact.is_none() =>
            {
                if let Ok(Some(value)) = e.try_get_attribute("value") {
                    let text = value
                        .unescape_value()
                        .map_err(|e| parse_error(e.to_string()))?;
                    contact = Some(number(&text, "lateral_friction value")?);
                }
                if is_start {
                    stack.push(b"lateral_friction".to_vec());
                }
            }
            Event::Start(e) => {
                if stack.len() > MAX_URDF_DEPTH {
                    return Err(parse_error(format!(
                        "elements nested more than {MAX_URDF_DEPTH} deep"
                    )));
                }
                stack.push(e.local_name().as_ref().to_vec());
            }
            Event::End(_) => {
                stack.pop();
            }
            Event::Text(t) if gazebo.is_none() => {
                let inside_gazebo = stack.iter().any(|s| s == b"gazebo");
                if inside_gazebo && matches!(stack.last().map(Vec::as_slice), Some(b"mu1" | b"mu"))
                {
                    let text = t.decode().map_err(|e| parse_error(e.to_string()))?;
                    if !text.trim().is_empty() {
                        gazebo = Some(number(&text, "gazebo mu")?);
                    }
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    Ok(contact.or(gazebo))
}

#[cfg(test)]
mod tests {
    use super::*;

    const MUG: &str = r#"<?xml version="1.0"?>
<robot name="mug">
  <link name="base_link">
    <contact><lateral_friction value="0.8"/><rolling_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0"/><mass value="0.25"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><mesh filename="meshes/mug_visual.obj" scale="0.001 0.001 0.001"/></geometry></visual>
    <collision><origin rpy="1.5707963267948966 0 0"/>
      <geometry><mesh filename="meshes/mug.stl" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
</robot>"#;

    #[test]
    fn reads_the_collision_mesh_scale_mass_and_friction() {
        let u = parse_object_urdf(MUG, "mug.urdf").unwrap();
        assert_eq!(u.link, "base_link");
        assert_eq!(u.mesh_path, Path::new("meshes/mug.stl"));
        assert!(u.from_collision);
        assert_eq!(u.scale, [0.001; 3]);
        assert_eq!(u.mass, Some(0.25));
        assert_eq!(u.friction, Some(0.8));
        let up = u.origin * nalgebra::Point3::new(0.0, 1.0, 0.0);
        assert!((up.z - 1.0).abs() < 1e-12, "{up}");
        assert_eq!(
            u.mesh_file(Path::new("/data/mug/mug.urdf")),
            Path::new("/data/mug/meshes/mug.stl")
        );
    }

    #[test]
    fn gazebo_friction_visual_fallback_and_packages() {
        let xml = r#"<robot name="duck">
  <link name="duck"><visual><geometry><mesh filename="package://ducks/meshes/duck.obj"/></geometry></visual></link>
  <gazebo reference="duck"><mu1>0.6</mu1><mu2>0.6</mu2></gazebo>
</robot>"#;
        let u = parse_object_urdf(xml, "duck.urdf").unwrap();
        assert!(!u.from_collision);
        assert_eq!(u.friction, Some(0.6));
        assert_eq!(u.mass, None);
        assert_eq!(u.package.as_deref(), Some("ducks"));
        assert_eq!(
            u.mesh_file(Path::new("/ws/ducks/urdf/duck.urdf")),
            Path::new("/ws/ducks/meshes/duck.obj")
        );
        // Without a folder of the package's name the URDF's own folder is the root.
        assert_eq!(
            u.mesh_file(Path::new("/tmp/x/duck.urdf")),
            Path::new("/tmp/x/meshes/duck.obj")
        );
    }

    #[test]
    fn refuses_what_is_not_one_object() {
        let e =
            parse_object_urdf(r#"<robot name="r"><link name="a"/></robot>"#, "r.urdf").unwrap_err();
        assert!(e.to_string().contains("no link has a mesh"), "{e}");
        let two = r#"<robot name="r">
  <link name="a"><visual><geometry><mesh filename="a.obj"/></geometry></visual></link>
  <link name="b"><visual><geometry><mesh filename="b.obj"/></geometry></visual></link></robot>"#;
        let e = parse_object_urdf(two, "r.urdf").unwrap_err();
        assert!(
            e.to_string().contains("2 links have mesh geometry (a, b)"),
            "{e}"
        );
        let mirrored = MUG.replace(
            "scale=\"0.001 0.001 0.001\"/></geometry></collision>",
            "scale=\"-1 1 1\"/></geometry></collision>",
        );
        let e = parse_object_urdf(&mirrored, "mug.urdf").unwrap_err();
        assert!(
            e.to_string().contains("mesh scale") && e.to_string().contains("mirror"),
            "{e}"
        );
        let heavy = MUG.replace("<mass value=\"0.25\"/>", "<mass value=\"-2\"/>");
        let e = parse_object_urdf(&heavy, "mug.urdf").unwrap_err();
        assert!(e.to_string().contains("inertial mass = -2"), "{e}");
        let slippery = MUG.replace("value=\"0.8\"", "value=\"nan\"");
        let e = parse_object_urdf(&slippery, "mug.urdf").unwrap_err();
        assert!(e.to_string().contains("friction = NaN"), "{e}");
    }

    #[test]
    fn keeps_the_arm_readers_safety_rules() {
        let escaping = MUG.replace("meshes/mug.stl", "../../etc/passwd");
        let e = parse_object_urdf(&escaping, "mug.urdf").unwrap_err();
        assert!(e.to_string().contains("inside its folder"), "{e}");
        let absolute = MUG.replace("meshes/mug.stl", "/etc/passwd");
        assert!(parse_object_urdf(&absolute, "mug.urdf").is_err());
        let deep = format!(
            "<robot name=\"r\">{}{}</robot>",
            "<a>".repeat(MAX_URDF_DEPTH + 1),
            "</a>".repeat(MAX_URDF_DEPTH + 1)
        );
        let e = parse_object_urdf(&deep, "deep.urdf").unwrap_err();
        assert!(e.to_string().contains("nested more than"), "{e}");
    }
}
