//! Episode recording for the task: which colliders go into the Foxglove 3D replay, how their
//! shapes become log geometry, and where their poses come from while the episode runs
//! without physics (from the kinematics) and with it (from the world).

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::shape::Shape;
use rapier3d::prelude::ColliderHandle;

use crate::log::{BodyGeometry, EpisodeRecorder, Geometry};
use crate::sim::convert::{pose_from_rapier, vector_from_rapier};
use crate::sim::World;

/// What a recorded collider moves with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Owner {
    /// Never moves (the table).
    Fixed(Isometry3<f64>),
    /// The object body; the pose is the collider's in the object frame.
    Object,
    /// Entry `k` of the open hand's colliders (poses in the palm frame).
    Hand(usize),
    /// Arm link `i` (0 = base); the pose is the collider's in the link frame.
    ArmLink(usize),
}

/// One collider of the replay.
#[derive(Debug, Clone)]
pub(super) struct Tracked {
    pub name: String,
    pub collider: ColliderHandle,
    pub owner: Owner,
    pub rel: Isometry3<f64>,
}

/// An episode being recorded.
pub(super) struct Recording {
    pub recorder: EpisodeRecorder,
    pub tracked: Vec<Tracked>,
    /// Physics steps between two pose records during the physics phases.
    pub physics_stride: u64,
    pub physics_count: u64,
}

/// The log geometry of a Rapier shape (cylinders and capsules turned from Rapier's y axis to
/// the log's z axis); `None` for shapes the task does not use.
pub(super) fn geometry_of(shape: &dyn Shape) -> Option<(Isometry3<f64>, Geometry)> {
    let y_to_z = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2),
    );
    if let Some(c) = shape.as_cuboid() {
        return Some((
            Isometry3::identity(),
            Geometry::Box {
                half_extents: vector_from_rapier(c.half_extents),
            },
        ));
    }
    if let Some(b) = shape.as_ball() {
        return Some((
            Isometry3::identity(),
            Geometry::Sphere {
                radius: f64::from(b.radius),
            },
        ));
    }
    if let Some(c) = shape.as_cylinder() {
        return Some((
            y_to_z,
            Geometry::Cylinder {
                radius: f64::from(c.radius),
                half_height: f64::from(c.half_height),
            },
        ));
    }
    if let Some(c) = shape.as_capsule() {
        let (a, b) = (
            vector_from_rapier(c.segment.a),
            vector_from_rapier(c.segment.b),
        );
        let axis = b - a;
        let turn = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        return Some((
            Isometry3::from_parts(Translation3::from((a + b) / 2.0), turn),
            Geometry::Capsule {
                radius: f64::from(c.radius),
                half_height: axis.norm() / 2.0,
            },
        ));
    }
    if let Some(h) = shape.as_convex_polyhedron() {
        let (vertices, triangles) = h.to_trimesh();
        return Some((
            Isometry3::identity(),
            Geometry::Hull {
                vertices: vertices
                    .iter()
                    .map(|v| Point3::from(vector_from_rapier(*v)))
                    .collect(),
                triangles: triangles.into_iter().map(|t| [t[0], t[1], t[2]]).collect(),
            },
        ));
    }
    None
}

impl Recording {
    /// The scene geometry: one body per tracked collider, named like its `/tf` frame.
    pub fn geometry(&self, world: &World) -> Vec<BodyGeometry> {
        let physics = world.physics();
        self.tracked
            .iter()
            .filter_map(|t| {
                let c = physics.colliders.get(t.collider)?;
                let (pose, geometry) = geometry_of(c.shape())?;
                Some(BodyGeometry {
                    name: t.name.clone(),
                    shapes: vec![(pose, geometry)],
                })
            })
            .collect()
    }

    /// Poses of every tracked collider read from the world (valid after a physics step).
    pub fn world_poses(&self, world: &World) -> Vec<(String, Isometry3<f64>)> {
        let physics = world.physics();
        self.tracked
            .iter()
            .filter_map(|t| {
                let c = physics.colliders.get(t.collider)?;
                Some((t.name.clone(), pose_from_rapier(c.position())))
            })
            .collect()
    }

    /// Poses computed from the kinematics (between physics phases the world is not moved).
    pub fn kinematic_poses(
        &self,
        object: &Isometry3<f64>,
        palm: &Isometry3<f64>,
        hand: &[Isometry3<f64>],
        links: &[Isometry3<f64>],
    ) -> Vec<(String, Isometry3<f64>)> {
        self.tracked
            .iter()
            .filter_map(|t| {
                let pose = match t.owner {
                    Owner::Fixed(p) => p,
                    Owner::Object => object * t.rel,
                    Owner::Hand(k) => palm * hand.get(k)?,
                    Owner::ArmLink(i) => links.get(i)? * t.rel,
                };
                Some((t.name.clone(), pose))
            })
            .collect()
    }
}

/// Writes `poses` to `/tf`.
pub(super) fn write_poses(
    recorder: &mut EpisodeRecorder,
    t: f64,
    poses: &[(String, Isometry3<f64>)],
) -> Result<(), crate::log::LogError> {
    let refs: Vec<(&str, Isometry3<f64>)> = poses.iter().map(|(n, p)| (n.as_str(), *p)).collect();
    recorder.body_poses(t, &refs)
}
