//! The things around the robot: a static table and dynamic objects built from
//! [`ObjectModel`]s (compounds of convex pieces with the model's mass properties and
//! material), with pose read-back.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::{
    Collider, ColliderBuilder, ColliderHandle, MassProperties, Matrix, Pose, RigidBodyBuilder,
    RigidBodyHandle, Rotation, Vector,
};

use super::convert::{pose_from_rapier, pose_to_rapier, vector_to_rapier};
use super::error::SimError;
use super::world::{groups, World};
use crate::objects::{ConvexShape, ObjectModel, Primitive};

/// A static table: a box whose top face is at `top_z` (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table {
    /// The fixed body.
    pub body: RigidBodyHandle,
    /// Its box collider.
    pub collider: ColliderHandle,
    /// Height of the top face, m.
    pub top_z: f64,
}

impl Table {
    /// Adds a table `size` (x, y, thickness; m) centred on `center_xy` with its top at `top_z`,
    /// friction and restitution from the world's configuration.
    pub fn add(
        world: &mut World,
        center_xy: [f64; 2],
        size: [f64; 3],
        top_z: f64,
    ) -> Result<Self, SimError> {
        for (i, v) in size.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err(SimError::invalid(format!("table size[{i}]"), v, "> 0 m"));
            }
        }
        if !(top_z.is_finite() && center_xy.iter().all(|v| v.is_finite())) {
            return Err(SimError::invalid("table position", top_z, "finite"));
        }
        let (friction, restitution) = (world.config().friction, world.config().restitution);
        let center = Vector3::new(center_xy[0], center_xy[1], top_z - size[2] / 2.0);
        world.guarded("adding the table", |physics| {
            let body = physics.bodies.insert(
                RigidBodyBuilder::fixed()
                    .translation(vector_to_rapier(&center))
                    .build(),
            );
            let collider = ColliderBuilder::cuboid(
                (size[0] / 2.0) as f32,
                (size[1] / 2.0) as f32,
                (size[2] / 2.0) as f32,
            )
            .friction(friction as f32)
            .restitution(restitution as f32)
            .collision_groups(groups::TABLE)
            .build();
            let collider =
                physics
                    .colliders
                    .insert_with_parent(collider, body, &mut physics.bodies);
            Table {
                body,
                collider,
                top_z,
            }
        })
    }
}

/// An object in the world: one dynamic body with a collider per convex piece.
#[derive(Debug, Clone, PartialEq)]
pub struct SimObject {
    /// The object's name (from its model).
    pub name: String,
    /// The dynamic body; its frame is the model's object frame.
    pub body: RigidBodyHandle,
    /// One collider per convex piece.
    pub colliders: Vec<ColliderHandle>,
}

/// Rapier's cylinders and capsules run along y, the object models' along z.
fn y_to_z() -> Rotation {
    Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2)
}

/// The collider of one convex piece at `pose` in the object frame; `None` for a hull Rapier
/// cannot build (degenerate after the f32 rounding).
fn piece_collider(shape: &ConvexShape, pose: &Isometry3<f64>) -> Option<ColliderBuilder> {
    let pose = pose_to_rapier(pose);
    let (builder, local) = match shape {
        ConvexShape::Primitive(p) => match *p {
            Primitive::Cuboid { half_extents: h } => (
                ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32),
                Pose::IDENTITY,
            ),
            Primitive::Cylinder {
                radius,
                half_height,
            } => (
                ColliderBuilder::cylinder(half_height as f32, radius as f32),
                Pose::from_rotation(y_to_z()),
            ),
            Primitive::Sphere { radius } => (ColliderBuilder::ball(radius as f32), Pose::IDENTITY),
            Primitive::Capsule {
                radius,
                half_height,
            } => (
                ColliderBuilder::capsule_z(half_height as f32, radius as f32),
                Pose::IDENTITY,
            ),
        },
        ConvexShape::Hull(h) => {
            let points: Vec<Vector> = h
                .vertices
                .iter()
                .map(|p| vector_to_rapier(&p.coords))
                .collect();
            (ColliderBuilder::convex_hull(&points)?, Pose::IDENTITY)
        }
    };
    Some(builder.position(pose * local))
}

impl SimObject {
    /// Moves the object by `delta` (world frame, m), its velocity kept.
    pub fn translate(&self, world: &mut World, delta: &Vector3<f64>) -> Result<(), SimError> {
        if !delta.iter().all(|v| v.is_finite()) {
            return Err(SimError::invalid(
                "object translation",
                format!("{delta:?}"),
                "finite",
            ));
        }
        let d = vector_to_rapier(delta);
        let body = self.body;
        let found = world.guarded("moving the object", |physics| {
            let Some(b) = physics.bodies.get_mut(body) else {
                return false;
            };
            let mut p = *b.position();
            p.translation += d;
            b.set_position(p, false);
            true
        })?;
        if found {
            Ok(())
        } else {
            Err(SimError::UnknownHandle {
                what: "object body".into(),
            })
        }
    }

    /// Adds `model` as a dynamic body at `pose` (world frame of the object frame: z up, resting
    /// on its z = 0 plane). Mass, centre of mass and inertia are the model's; friction and
    /// restitution its material's.
    pub fn add(
        world: &mut World,
        model: &ObjectModel,
        pose: &Isometry3<f64>,
    ) -> Result<Self, SimError> {
        let finite = pose.translation.vector.iter().all(|v| v.is_finite())
            && pose.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(SimError::invalid(
                "object pose",
                format!("{pose:?}"),
                "finite",
            ));
        }
        let mp = &model.mass_properties;
        if !mp.is_physical() {
            return Err(SimError::Model(format!(
                "object {} has unphysical mass properties",
                model.name
            )));
        }
        let m = &model.material;
        let mut colliders: Vec<Collider> = Vec::with_capacity(model.pieces.len());
        for (i, piece) in model.pieces.iter().enumerate() {
            let builder = piece_collider(&piece.shape, &piece.pose).ok_or_else(|| {
                SimError::Model(format!(
                    "object {}: piece {i} is not a valid convex hull",
                    model.name
                ))
            })?;
            colliders.push(
                builder
                    .density(0.0)
                    .friction(m.friction as f32)
                    .restitution(m.restitution as f32)
                    .collision_groups(groups::OBJECT)
                    .build(),
            );
        }
        let c = |j: usize| {
            let col = mp.inertia.column(j);
            Vector::new(col[0] as f32, col[1] as f32, col[2] as f32)
        };
        let mass = MassProperties::with_inertia_matrix(
            vector_to_rapier(&mp.center_of_mass.coords),
            mp.mass as f32,
            Matrix::from_cols(c(0), c(1), c(2)),
        );
        let body = RigidBodyBuilder::dynamic()
            .pose(pose_to_rapier(pose))
            .additional_mass_properties(mass)
            .can_sleep(false)
            .ccd_enabled(world.config().object_ccd)
            .build();
        let name = model.name.clone();
        world.guarded("adding an object", |physics| {
            let body = physics.bodies.insert(body);
            let colliders = colliders
                .into_iter()
                .map(|c| {
                    physics
                        .colliders
                        .insert_with_parent(c, body, &mut physics.bodies)
                })
                .collect();
            SimObject {
                name,
                body,
                colliders,
            }
        })
    }

    /// The object frame's pose in the world frame.
    pub fn pose(&self, world: &World) -> Result<Isometry3<f64>, SimError> {
        let body =
            world
                .physics()
                .bodies
                .get(self.body)
                .ok_or_else(|| SimError::UnknownHandle {
                    what: "object body".into(),
                })?;
        Ok(pose_from_rapier(body.position()))
    }
}

/// The object pose that puts `model` on a table top at `top_z`, centred at `xy`, turned about
/// z so that its grasp width (the narrower horizontal extent) lies along world x, the axis the
/// top-down gripper closes across.
pub fn resting_pose(model: &ObjectModel, xy: [f64; 2], top_z: f64) -> Isometry3<f64> {
    let e = model.aabb.extents();
    let yaw = if e.x > e.y {
        std::f64::consts::FRAC_PI_2
    } else {
        0.0
    };
    Isometry3::from_parts(
        Translation3::new(xy[0], xy[1], top_z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}
