//! The iiwa 14 in the physics world, built from the bundled URDF, in one of two [`ArmMode`]s,
//! with a flange mount for the gripper.
//!
//! - [`ArmMode::Dynamic`]: a Rapier reduced-coordinate multibody with joint position motors.
//! - [`ArmMode::Kinematic`]: one kinematic (position-based) rigid body per link, placed by the
//!   URDF's forward kinematics (f64) at the commanded joints at the end of every step. Not the
//!   same multibody with Rapier's *kinematic* joints: that tracks the plan just as exactly,
//!   but Rapier still rebuilds and factors the multibody's mass matrix every substep, a large
//!   share of the grasp scene's step for an arm whose motion is given (profile in
//!   `docs/physics-tuning.md`). The gripper mounts on link 7 with an impulse joint in both
//!   modes ([`SimArm::fix_to_flange`]), where a kinematic body has zero inverse mass as a
//!   kinematic multibody link would.
//!
//! The links collide with the environment in both modes (objects are pushed; a kinematic-mode
//! arm is not pushed back).

use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::{
    ColliderBuilder, FixedJointBuilder, GenericJoint, GenericJointBuilder, ImpulseJointHandle,
    JointAxesMask, JointAxis, MassProperties, Matrix, MotorModel, MultibodyJointHandle, Pose,
    RigidBodyBuilder, RigidBodyHandle, Rotation, Vector,
};

use super::config::ArmDriveConfig;
use super::convert::{pose_from_rapier, pose_to_rapier, vector_to_rapier};
use super::error::SimError;
use super::world::{groups, World};
use crate::arm::urdf::{iiwa14_urdf_str, IIWA14_BASE_LINK, IIWA14_FLANGE_LINK};
use crate::arm::{Joints, JOINT_COUNT};

/// How the arm's joints are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ArmMode {
    /// Joint position motors (stiffness, damping and torque limits of
    /// [`ArmDriveConfig`]) track the commanded joints: the arm has its dynamics, lags under
    /// load and can be stopped by a contact.
    Dynamic,
    /// The joints follow the commands exactly (kinematic link bodies placed by forward
    /// kinematics); contacts act on the environment but never on the arm.
    Kinematic,
}

/// Rigid-body data of one URDF link: mass properties and collision shapes in the link frame.
struct LinkModel {
    name: String,
    mass: MassProperties,
    colliders: Vec<ColliderBuilder>,
}

/// Joint from the parent link frame to the child link frame: fixed origin, then a rotation
/// about `axis`.
struct JointModel {
    origin: Isometry3<f64>,
    axis: Vector3<f64>,
    limits: [f64; 2],
}

/// The iiwa 14 built in a [`World`].
#[derive(Debug, Clone)]
pub struct SimArm {
    mode: ArmMode,
    drive: ArmDriveConfig,
    base_pose: Isometry3<f64>,
    /// Link 0 (fixed) to link 7.
    links: Vec<RigidBodyHandle>,
    /// The multibody's joints (dynamic mode; empty in kinematic mode).
    joints: Vec<MultibodyJointHandle>,
    /// Flange frame in the link-7 frame (the URDF's fixed flange joint).
    flange_in_link7: Isometry3<f64>,
    /// Each joint's origin in its parent link and its axis (the URDF's), for link poses
    /// computed without the physics.
    joint_frames: Vec<(Isometry3<f64>, Vector3<f64>)>,
}

fn origin_of(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

fn link_model(link: &urdf_rs::Link) -> Result<LinkModel, SimError> {
    let inertial = &link.inertial;
    let frame = origin_of(&inertial.origin);
    let i = &inertial.inertia;
    let local = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    // URDF gives the inertia in the inertial frame; Rapier wants it in the link frame.
    let r = frame.rotation.to_rotation_matrix();
    let inertia = r.matrix() * local * r.matrix().transpose();
    let mass = inertial.mass.value;
    if !(mass.is_finite() && mass > 0.0) || inertia.iter().any(|v| !v.is_finite()) {
        return Err(SimError::Model(format!(
            "link '{}' has mass {mass} or a non-finite inertia; the physics needs a positive mass",
            link.name
        )));
    }
    let c = |row: usize| {
        Vector::new(
            inertia[(0, row)] as f32,
            inertia[(1, row)] as f32,
            inertia[(2, row)] as f32,
        )
    };
    let mass = MassProperties::with_inertia_matrix(
        vector_to_rapier(&frame.translation.vector),
        mass as f32,
        Matrix::from_cols(c(0), c(1), c(2)),
    );
    let mut colliders = Vec::new();
    for collision in &link.collision {
        let origin = pose_to_rapier(&origin_of(&collision.origin));
        // Rapier's cylinders and capsules run along y, the URDF's along z.
        let y_to_z = Pose::from_rotation(Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
        let (builder, pose) = match &collision.geometry {
            urdf_rs::Geometry::Cylinder { radius, length } => (
                ColliderBuilder::cylinder(0.5 * *length as f32, *radius as f32),
                origin * y_to_z,
            ),
            urdf_rs::Geometry::Capsule { radius, length } => (
                ColliderBuilder::capsule_y(0.5 * *length as f32, *radius as f32),
                origin * y_to_z,
            ),
            urdf_rs::Geometry::Sphere { radius } => (ColliderBuilder::ball(*radius as f32), origin),
            urdf_rs::Geometry::Box { size } => (
                ColliderBuilder::cuboid(
                    0.5 * size.0[0] as f32,
                    0.5 * size.0[1] as f32,
                    0.5 * size.0[2] as f32,
                ),
                origin,
            ),
            other => {
                return Err(SimError::Model(format!(
                    "link '{}': collision geometry {other:?} is not supported (use primitives)",
                    link.name
                )))
            }
        };
        // Density 0: the link's mass comes from its URDF inertial alone.
        colliders.push(
            builder
                .position(pose)
                .density(0.0)
                .collision_groups(groups::ROBOT),
        );
    }
    Ok(LinkModel {
        name: link.name.clone(),
        mass,
        colliders,
    })
}

/// The arm as read from the URDF.
struct IiwaModel {
    links: Vec<LinkModel>,
    joints: Vec<JointModel>,
    flange_in_link7: Isometry3<f64>,
}

/// Reads the bundled URDF: the 8 link models (link 0..7), the 7 revolute joints and the
/// flange offset in link 7.
fn iiwa_model() -> Result<IiwaModel, SimError> {
    let robot = urdf_rs::read_from_string(iiwa14_urdf_str())
        .map_err(|e| SimError::Model(format!("bundled iiwa URDF: {e}")))?;
    let link = |name: &str| {
        robot
            .links
            .iter()
            .find(|l| l.name == name)
            .ok_or_else(|| SimError::Model(format!("bundled iiwa URDF has no link '{name}'")))
    };
    let mut links = vec![link_model(link(IIWA14_BASE_LINK)?)?];
    let mut joints = Vec::new();
    let mut current = IIWA14_BASE_LINK.to_string();
    let mut flange = None;
    // Walk down from the base: every link of the arm has exactly one child joint.
    while flange.is_none() {
        let joint = robot
            .joints
            .iter()
            .find(|j| j.parent.link == current)
            .ok_or_else(|| SimError::Model(format!("no joint below link '{current}'")))?;
        match joint.joint_type {
            urdf_rs::JointType::Revolute => {
                let axis = Vector3::from(joint.axis.xyz.0);
                if !axis.norm().is_finite() || axis.norm() < 0.5 {
                    return Err(SimError::Model(format!(
                        "joint '{}' has no axis",
                        joint.name
                    )));
                }
                joints.push(JointModel {
                    origin: origin_of(&joint.origin),
                    axis: axis.normalize(),
                    limits: [joint.limit.lower, joint.limit.upper],
                });
                links.push(link_model(link(&joint.child.link)?)?);
            }
            urdf_rs::JointType::Fixed if joint.child.link == IIWA14_FLANGE_LINK => {
                flange = Some(origin_of(&joint.origin));
            }
            _ => {
                return Err(SimError::Model(format!(
                    "joint '{}' of type {:?} is not expected in the iiwa chain",
                    joint.name, joint.joint_type
                )))
            }
        }
        current = joint.child.link.clone();
    }
    if joints.len() != JOINT_COUNT {
        return Err(SimError::Model(format!(
            "the iiwa chain has {} revolute joints, expected {JOINT_COUNT}",
            joints.len()
        )));
    }
    Ok(IiwaModel {
        links,
        joints,
        flange_in_link7: flange.unwrap_or_else(Isometry3::identity),
    })
}

/// The joint frame rotation that maps Rapier's revolute axis (local x) onto `axis`.
fn x_to(axis: &Vector3<f64>) -> Rotation {
    Rotation::from_rotation_arc(Vector::X, vector_to_rapier(axis).normalize())
}

impl SimArm {
    /// Builds the arm in `world` with its base at `base_pose` (world frame) and its joints at
    /// `joints`, driven in `mode` with the world's [`ArmDriveConfig`].
    pub fn build(
        world: &mut World,
        mode: ArmMode,
        base_pose: &Isometry3<f64>,
        joints: &Joints,
    ) -> Result<SimArm, SimError> {
        check_joints("joints", joints)?;
        let IiwaModel {
            links: link_models,
            joints: joint_models,
            flange_in_link7,
        } = iiwa_model()?;
        let drive = world.config().arm.clone();
        let joint_frames = joint_models.iter().map(|j| (j.origin, j.axis)).collect();
        let base = pose_to_rapier(base_pose);
        let gravity_scale = if drive.gravity_compensation { 0.0 } else { 1.0 };
        let built = world.guarded("building the arm", |physics| {
            let mut links = Vec::with_capacity(link_models.len());
            let mut handles = Vec::with_capacity(JOINT_COUNT);
            // Place every link at its zero-joint pose first; the multibody then sets them.
            let mut pose = base;
            for (index, model) in link_models.into_iter().enumerate() {
                if index > 0 {
                    pose *= pose_to_rapier(&joint_models[index - 1].origin);
                }
                let builder = match (index, mode) {
                    (0, _) => RigidBodyBuilder::fixed(),
                    (_, ArmMode::Dynamic) => {
                        RigidBodyBuilder::dynamic().gravity_scale(gravity_scale)
                    }
                    (_, ArmMode::Kinematic) => RigidBodyBuilder::kinematic_position_based(),
                };
                // Sleeping would freeze the kinematic drive and distort timings.
                let body = builder
                    .pose(pose)
                    .additional_mass_properties(model.mass)
                    .can_sleep(false)
                    .user_data(index as u128)
                    .build();
                let handle = physics.bodies.insert(body);
                for collider in model.colliders {
                    physics
                        .colliders
                        .insert_with_parent(collider, handle, &mut physics.bodies);
                }
                let _ = model.name;
                links.push(handle);
            }
            if mode == ArmMode::Kinematic {
                return (links, handles);
            }
            for (i, joint) in joint_models.iter().enumerate() {
                let q = x_to(&joint.axis);
                let mut builder = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                    .local_frame1(pose_to_rapier(&joint.origin) * Pose::from_rotation(q))
                    .local_frame2(Pose::from_rotation(q))
                    .contacts_enabled(false);
                {
                    builder = builder
                        .limits(
                            JointAxis::AngX,
                            [joint.limits[0] as f32, joint.limits[1] as f32],
                        )
                        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
                        .set_motor(
                            JointAxis::AngX,
                            0.0,
                            0.0,
                            drive.stiffness[i] as f32,
                            drive.damping[i] as f32,
                        )
                        .motor_max_force(JointAxis::AngX, drive.max_torque[i] as f32);
                }
                let data: GenericJoint = builder.build();
                handles.push(
                    physics
                        .multibody_joints
                        .insert(links[i], links[i + 1], data, true),
                );
            }
            (links, handles)
        })?;
        let (links, handles) = built;
        let joints_handles = handles
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| SimError::Model("Rapier refused an arm joint".into()))?;
        let mut arm = SimArm {
            mode,
            drive,
            base_pose: *base_pose,
            links,
            joints: joints_handles,
            flange_in_link7,
            joint_frames,
        };
        if let Some(&first) = arm.joints.first() {
            world.guarded("configuring the arm multibody", |physics| {
                if let Some((mb, _)) = physics.multibody_joints.get_mut(first) {
                    mb.set_self_contacts_enabled(false);
                }
            })?;
        }
        arm.reset(world, joints)?;
        Ok(arm)
    }

    /// World poses of links 0..7 at joints `q`, from the URDF's joint origins and axes in
    /// f64 (what the physics places the links at, without touching the world).
    pub fn link_poses(&self, q: &Joints) -> Vec<Isometry3<f64>> {
        let mut pose = self.base_pose;
        let mut out = Vec::with_capacity(self.joint_frames.len() + 1);
        out.push(pose);
        for ((origin, axis), angle) in self.joint_frames.iter().zip(q.iter()) {
            let turn =
                UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(*axis), *angle);
            pose = pose * origin * turn;
            out.push(pose);
        }
        out
    }

    /// The drive mode.
    pub fn mode(&self) -> ArmMode {
        self.mode
    }

    /// Base pose in the world frame.
    pub fn base_pose(&self) -> &Isometry3<f64> {
        &self.base_pose
    }

    /// Body handles of link 0 (fixed base) to link 7.
    pub fn link_bodies(&self) -> &[RigidBodyHandle] {
        &self.links
    }

    /// The body that carries the flange (link 7): attach the gripper to it.
    pub fn flange_body(&self) -> RigidBodyHandle {
        self.links[JOINT_COUNT]
    }

    /// The flange frame in the frame of [`SimArm::flange_body`].
    pub fn flange_in_body(&self) -> &Isometry3<f64> {
        &self.flange_in_link7
    }

    /// Joint positions (rad) read back from the physics: the multibody's coordinates, or (in
    /// kinematic mode) the rotation of each link relative to its parent about the joint axis.
    pub fn joints(&self, world: &World) -> Result<Joints, SimError> {
        let mut q = [0.0; JOINT_COUNT];
        if self.mode == ArmMode::Kinematic {
            let bodies = &world.physics().bodies;
            let pose = |i: usize| {
                bodies
                    .get(self.links[i])
                    .map(|b| pose_from_rapier(b.position()))
                    .ok_or_else(|| unknown("arm link"))
            };
            let mut parent = pose(0)?;
            for (i, (origin, axis)) in self.joint_frames.iter().enumerate() {
                let child = pose(i + 1)?;
                let turn = ((parent * origin).inverse() * child).rotation;
                // The twist about the joint axis (f32 rounding leaves tiny other components).
                let c = turn.quaternion().coords;
                let along = c.x * axis.x + c.y * axis.y + c.z * axis.z;
                q[i] = wrap_angle(2.0 * along.atan2(c.w));
                parent = child;
            }
            return Ok(q);
        }
        for (i, handle) in self.joints.iter().enumerate() {
            let (mb, link) = world
                .physics()
                .multibody_joints
                .get(*handle)
                .ok_or_else(|| unknown("arm joint"))?;
            let link = mb.link(link).ok_or_else(|| unknown("arm link"))?;
            q[i] = f64::from(link.joint.coords()[3]);
        }
        Ok(q)
    }

    /// Flange pose in the world frame.
    pub fn flange_pose(&self, world: &World) -> Result<Isometry3<f64>, SimError> {
        let body = world
            .physics()
            .bodies
            .get(self.flange_body())
            .ok_or_else(|| unknown("flange body"))?;
        Ok(pose_from_rapier(body.position()) * self.flange_in_link7)
    }

    /// Flange pose in the arm's base frame (the frame of the kinematics).
    pub fn flange_pose_in_base(&self, world: &World) -> Result<Isometry3<f64>, SimError> {
        Ok(self.base_pose.inverse() * self.flange_pose(world)?)
    }

    /// Attaches `body` (a dynamic body not yet in a multibody, e.g. the gripper palm) to the
    /// flange with `joint` (a fixed joint for a rigid mount, or any joint with motors). The
    /// joint's first frame is `mount` in the flange frame (e.g. the flange-to-palm transform);
    /// the body then becomes a link of the arm multibody, so it follows the arm in both modes
    /// and never collides with the arm's links.
    ///
    /// Limitation (Rapier 0.36): in [`ArmMode::Kinematic`] nothing attached this way may have
    /// joint limits or motors (the first step panics with an LU dimension mismatch); mount such
    /// a mechanism with [`SimArm::fix_to_flange`] instead.
    pub fn attach_to_flange(
        &self,
        world: &mut World,
        body: RigidBodyHandle,
        mount: &Isometry3<f64>,
        mut joint: GenericJoint,
    ) -> Result<MultibodyJointHandle, SimError> {
        if world.physics().bodies.get(body).is_none() {
            return Err(unknown("body"));
        }
        if self.mode == ArmMode::Kinematic {
            return Err(SimError::invalid(
                "arm mode",
                "kinematic",
                "the dynamic mode (a kinematic arm has no multibody: use fix_to_flange)",
            ));
        }
        joint.set_local_frame1(pose_to_rapier(&(self.flange_in_link7 * mount)));
        let parent = self.flange_body();
        let handle = world.guarded("attaching to the flange", |physics| {
            let handle = physics.multibody_joints.insert(parent, body, joint, true);
            if let Some(h) = handle {
                if let Some((mb, _)) = physics.multibody_joints.get_mut(h) {
                    mb.set_self_contacts_enabled(false);
                }
            }
            handle
        })?;
        handle.ok_or_else(|| {
            SimError::Model("Rapier refused the flange joint (is the body already linked?)".into())
        })
    }

    /// Mounts `body` rigidly on the flange with an *impulse* fixed joint (Rapier's
    /// [`ImpulseJointSet`](rapier3d::prelude::ImpulseJointSet)): `body`'s frame sits at `mount`
    /// in the flange frame, and `body` stays outside the arm multibody (it may be the root of
    /// its own multibody, e.g. the gripper palm with its fingers).
    ///
    /// The mount for the gripper in both modes (and the only one for a kinematic arm, which
    /// has no multibody). A kinematic arm's link 7 has zero inverse mass in the joint, so the
    /// mount acts on `body` alone and makes it follow the flange; a dynamic arm carries the
    /// body's weight through it. The joint is solved iteratively (not exact like a multibody
    /// joint), so it lags by a small, load-dependent amount. (A separate multibody on an
    /// impulse joint also stays clear of a Rapier 0.36 bug: a multibody that mixes kinematic
    /// joints with limited or motorised ones panics with "LU solve matrix dimension mismatch".)
    pub fn fix_to_flange(
        &self,
        world: &mut World,
        body: RigidBodyHandle,
        mount: &Isometry3<f64>,
    ) -> Result<ImpulseJointHandle, SimError> {
        if world.physics().bodies.get(body).is_none() {
            return Err(unknown("body"));
        }
        let joint = FixedJointBuilder::new()
            .local_frame1(pose_to_rapier(&(self.flange_in_link7 * mount)))
            .local_frame2(Pose::IDENTITY)
            .contacts_enabled(false)
            .build();
        let parent = self.flange_body();
        world.guarded("mounting on the flange", |physics| {
            physics.impulse_joints.insert(parent, body, joint, true)
        })
    }

    /// Puts the arm at rest at `joints`: positions set, velocities zeroed, link poses updated.
    pub fn reset(&mut self, world: &mut World, joints: &Joints) -> Result<(), SimError> {
        check_joints("joints", joints)?;
        if self.mode == ArmMode::Kinematic {
            let poses = self.link_poses(joints);
            let links = &self.links;
            return world.guarded("resetting the arm", |physics| {
                for (handle, pose) in links.iter().zip(&poses).skip(1) {
                    if let Some(body) = physics.bodies.get_mut(*handle) {
                        let p = pose_to_rapier(pose);
                        body.set_position(p, true);
                        body.set_next_kinematic_position(p);
                    }
                }
            });
        }
        let current = self.joints(world)?;
        let first = self.joints[0];
        let ok = world.guarded("resetting the arm", |physics| {
            let Some((mb, _)) = physics.multibody_joints.get_mut(first) else {
                return false;
            };
            let mut disp = vec![0.0f32; mb.ndofs()];
            mb.generalized_velocity_mut().fill(0.0);
            // The arm's links come first in the multibody (ids 1..7, one dof each); a gripper
            // appended later keeps its own coordinates.
            for (i, link) in mb.links().skip(1).take(JOINT_COUNT).enumerate() {
                if let Some(d) = disp.get_mut(link.assembly_id()) {
                    *d = (joints[i] - current[i]) as f32;
                }
            }
            mb.apply_displacements(&disp);
            // `true`: the root's fixed joint takes the base body's pose (Rapier starts every
            // multibody root at the origin).
            mb.forward_kinematics(&physics.bodies, true);
            mb.update_rigid_bodies(&mut physics.bodies, true);
            true
        })?;
        if !ok {
            return Err(unknown("arm multibody"));
        }
        Ok(())
    }

    /// Commands the joints for the next step: in [`ArmMode::Dynamic`] the motors' target
    /// positions `q` and velocities `qd`; in [`ArmMode::Kinematic`] the joints reach `q` at the
    /// end of the next step exactly (`qd` is ignored; the velocity that lands on `q` is used).
    pub fn command(&self, world: &mut World, q: &Joints, qd: &Joints) -> Result<(), SimError> {
        check_joints("q", q)?;
        check_joints("qd", qd)?;
        if self.mode == ArmMode::Kinematic {
            let poses = self.link_poses(q);
            let links = &self.links;
            return world.guarded("commanding the arm", |physics| {
                for (handle, pose) in links.iter().zip(&poses).skip(1) {
                    if let Some(body) = physics.bodies.get_mut(*handle) {
                        body.set_next_kinematic_position(pose_to_rapier(pose));
                    }
                }
            });
        }
        let drive = &self.drive;
        let handles = &self.joints;
        world.guarded("commanding the arm", |physics| {
            for (i, handle) in handles.iter().enumerate() {
                let Some((mb, link_id)) = physics.multibody_joints.get_mut(*handle) else {
                    continue;
                };
                if let Some(link) = mb.link_mut(link_id) {
                    link.joint.data.set_motor(
                        JointAxis::AngX,
                        q[i] as f32,
                        qd[i] as f32,
                        drive.stiffness[i] as f32,
                        drive.damping[i] as f32,
                    );
                }
            }
        })
    }
}

/// `a` wrapped into (-pi, pi].
fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    if a > PI {
        a - TAU
    } else if a <= -PI {
        a + TAU
    } else {
        a
    }
}

fn check_joints(field: &str, q: &Joints) -> Result<(), SimError> {
    match q.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(SimError::invalid(
            format!("{field}[{i}]"),
            q[i],
            "a finite number",
        )),
        None => Ok(()),
    }
}

fn unknown(what: &str) -> SimError {
    SimError::UnknownHandle { what: what.into() }
}
