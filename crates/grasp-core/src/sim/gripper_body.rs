//! The Robotiq 3-Finger gripper in the physics world: palm, scissor bases and nine phalanges,
//! driven by the [`Gripper`] controller's joint commands, with per-phalanx contact flags
//! computed from real contact forces.
//!
//! # Bodies and joints
//!
//! Three Rapier multibodies: the palm with finger A's three phalanges, and fingers B and C,
//! each rooted at its scissor base; the two scissor joints (palm to base) are impulse joints
//! with position motors. The phalanx joints, which carry the grip, stay exact multibody
//! joints. Why not one multibody: Rapier rebuilds and LU-factors a multibody's mass matrix every
//! substep, at a cost that grows with the square and cube of its dofs, so three chains of 9
//! dofs cost a fraction of one of 17 (profiles and step times in `docs/physics-tuning.md`).
//! Measured by the `hold` report: with 10 g scissor bases the impulse joints were too soft
//! against the 126 g proximal phalanges (20 of 24 held: the sphere, the disc and cube_40
//! slipped 10-19 mm); with 150 g bases (taken from the palm's mass, so the hand weighs the
//! same) 23 of 24 hold, one more than the single multibody did.
//!
//! Why this hand and not a cheaper one: two cheaper hands were built and measured (every
//! phalanx a body on a motorised revolute impulse joint; a kinematic palm carrying 3-dof
//! finger multibodies, the palm's motion given to the finger contacts as surface velocity).
//! Both cost less per step, and both squeeze most objects up out of the grasp or drop them:
//! 6 and 9 of 24 held, against this hand's 23 (`docs/physics-tuning.md`). Among the hands
//! tried, Rapier's per-substep multibody work and its scalar joint rows set the cost of those
//! that hold.
//!
//! # Frames
//!
//! The palm frame is the one of `assets/robotiq3f/robotiq3f.urdf` (public URDF convention):
//! `+y` is the approach direction (palm normal, towards the object), `+x` points to finger A,
//! `+z` to finger B. The mount (flange coupling) is the palm's back face at
//! [`PALM_MOUNT_IN_PALM`] with the flange `z` axis along palm `+y`; the tool point lies 150 mm
//! further along the approach axis at [`TOOL_POINT_IN_PALM`], which is where the arm module's
//! default tool transform (0.150 m past the flange) lands. Phalanx joint angles are the
//! thesis's `theta1..3` (zero open, positive closing); at zero each finger is splayed
//! [`FINGER_SPLAY_DEG`] outwards, which opens the fingertips to about 158 mm between their
//! inner faces.
//!
//! # Mounting
//!
//! - [`GripperBody::build_floating`]: for gripper-only scenes the palm is the last link of a
//!   fixed world anchor followed by three motorised prismatic joints (world X, Y, Z). A
//!   kinematic multibody root does not follow `set_next_kinematic_translation` in Rapier 0.36,
//!   a motorised prismatic chain does; [`GripperBody::set_palm_target`] commands it and the
//!   `sim_hold` test measures how closely it follows.
//! - [`GripperBody::build_on_arm`]: the palm is the dynamic root of its multibody (with
//!   finger A), and the palm is held on the arm's flange link by a fixed
//!   *impulse* joint ([`SimArm::fix_to_flange`]); the collision groups keep gripper and arm
//!   apart. The same mount serves both arm modes: a kinematic arm's link 7 is a kinematic body
//!   (zero inverse mass in the joint, so the palm follows the flange, with position drift
//!   corrected each substep), and a dynamic arm carries the gripper's weight through the
//!   joint. Making palm and fingers links of the dynamic arm's multibody
//!   ([`SimArm::attach_to_flange`]) would couple the gripper's 17 dofs into the arm's mass
//!   matrix, which Rapier rebuilds and factors every substep.
//!
//! # Contacts
//!
//! Each phalanx has one collider. [`GripperBody::sense`] sums the normal impulses of every
//! contact manifold on that collider (Rapier's narrow phase, the impulses the solver applied
//! during the last step) and divides by the timestep: the phalanx's normal contact force. A
//! force above [`GripperBodyConfig::contact_threshold_n`] is a contact for the state machine.
//! Contacts with the table count like contacts with an object (the real device cannot tell
//! them apart either).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::prelude::{
    ColliderBuilder, ColliderHandle, GenericJoint, GenericJointBuilder, ImpulseJointHandle,
    JointAxesMask, JointAxis, MassProperties, MotorModel, MultibodyJointHandle, Pose,
    RigidBodyBuilder, RigidBodyHandle, Rotation, Vector,
};
use serde::{Deserialize, Serialize};

use super::arm::SimArm;
use super::convert::{pose_from_rapier, pose_to_rapier, rotation_from_rapier, vector_to_rapier};
use super::error::SimError;
use super::world::{groups, StepPhase, World};
use crate::gripper::model::{
    FINGER_BASES, JOINT_RANGES, PALM_MASS, PALM_TO_JOINT1, PHALANX_LENGTHS, PHALANX_MASSES,
    SCISSOR_PINCH_DEG, SCISSOR_WIDE_DEG,
};
use crate::gripper::{FingerId, FingerState, Gripper, GripperContacts, GripperOutputs};

/// Outward splay of each finger at `theta1 = 0`, degrees (the fixed rotation in joint 1's
/// origin in the URDF). Chosen so the open hand spans about 158 mm between the inner faces of
/// the fingertips (Robotiq quotes a 155 mm aperture). Measured by `sim_hold`: at 15 degrees
/// (143 mm) the distal pads already touched the top edge of the 130 mm hardcover book while
/// the fingertips hung 5 mm above the table, so the close stopped before it began.
pub const FINGER_SPLAY_DEG: f64 = 18.0;
/// Thickness of a phalanx in its closing direction, m (box collision shape).
pub const PHALANX_THICKNESS: f64 = 0.018;
/// Width of a phalanx along its joint axis, m. 32 mm leaves B's and C's inner edges 20 mm
/// either side of A's plane (A passes between them with 4 mm to spare on each side): with
/// 22 mm, a 40 mm cube and the 50 mm sphere slip between B and C untouched.
pub const PHALANX_WIDTH: f64 = 0.032;
/// The mount point (flange coupling face) in the palm frame, m.
pub const PALM_MOUNT_IN_PALM: [f64; 3] = [0.0, -0.055, 0.0];
/// The tool point in the palm frame, m: 150 mm past the mount along the approach axis.
pub const TOOL_POINT_IN_PALM: [f64; 3] = [0.0, 0.095, 0.0];
/// Palm collision box: half extents, m (x 140 mm, y from the mount face to the finger bases at
/// y = 21.4 mm, z 120 mm).
const PALM_HALF_EXTENTS: [f64; 3] = [0.070, 0.0382, 0.060];
/// Centre of the palm box in the palm frame, m.
const PALM_CENTER_Y: f64 = -0.0168;
/// Mass of each scissor base of fingers B and C, kg, taken out of the palm's mass (the
/// manufacturer counts the bases in the palm). 150 g rather than a token mass keeps the
/// impulse scissor joint stiff under the finger's load (module docs, `hold` report).
const SCISSOR_LINK_MASS: f64 = 0.150;
/// Mass of each prismatic drive carriage of the floating palm, kg (gravity-free, see
/// [`GripperBody::build_floating`]).
const CARRIAGE_MASS: f64 = 0.5;

/// The palm frame from the flange (mount) frame: the inverse of the URDF's `palm_mount` joint
/// (mount at palm y = -55 mm, flange z along palm +y).
pub fn palm_in_mount() -> Isometry3<f64> {
    mount_in_palm().inverse()
}

/// The mount (flange) frame in the palm frame.
pub fn mount_in_palm() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(Vector3::from(PALM_MOUNT_IN_PALM)),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2),
    )
}

/// The palm orientation of a top-down grasp: approach (palm +y) along world -z, finger A
/// towards world +x, finger B towards world +y.
pub fn top_down_rotation() -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2)
}

/// Gripper-specific physics parameters (what [`PhysicsConfig`](super::PhysicsConfig) does not
/// cover), with the measurements behind the defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GripperBodyConfig {
    /// Position gain of the phalanx joint motors, N m/rad (force-based motor model). The
    /// torque stays capped at the controller's `max_torque`, so this only sets how stiffly a
    /// free link tracks the state machine's angles. Measured by `sim_hold`'s empty close at 20
    /// (damping 0.2, velocity feed-forward): RMSE 0.28 / 0.28 / 0.14 degrees on links 1 / 2 / 3.
    pub finger_stiffness: f64,
    /// Velocity gain of the phalanx joint motors, N m s/rad.
    pub finger_damping: f64,
    /// Factor on the controller's joint torque limits (grip force times lever arm). 1 keeps
    /// the SPEC force mapping.
    pub torque_scale: f64,
    /// Normal contact force above which a phalanx reports a contact, N.
    pub contact_threshold_n: f64,
    /// Normal contact force above which a phalanx of an opening finger reports a contact,
    /// N. The real device stops opening when its motor stalls: an object merely leaning on a
    /// finger it lets go of (a 150 g cube weighs 1.5 N) does not stop it, an obstacle pushing
    /// back with about the weakest grip force (15 N) does.
    pub opening_contact_threshold_n: f64,
    /// Friction coefficient of the phalanx pads (combined with the object's by Rapier's
    /// average rule). 1.5, measured by the `hold` report: it held more objects than 1.0, and
    /// more than 2.0 at 8 substeps (`docs/physics-tuning.md`).
    pub pad_friction: f64,
    /// Position gain of the floating palm's prismatic drives, N/m.
    pub drive_stiffness: f64,
    /// Velocity gain of the floating palm's prismatic drives, N s/m.
    pub drive_damping: f64,
    /// Force limit of each prismatic drive, N.
    pub drive_max_force: f64,
    /// Gain and torque limit of the scissor motors come from the controller; this is their
    /// position gain, N m/rad.
    pub scissor_stiffness: f64,
    /// Velocity gain of the scissor motors, N m s/rad.
    pub scissor_damping: f64,
}

impl Default for GripperBodyConfig {
    fn default() -> Self {
        GripperBodyConfig {
            finger_stiffness: 20.0,
            finger_damping: 0.2,
            torque_scale: 1.0,
            contact_threshold_n: 0.5,
            opening_contact_threshold_n: 15.0,
            pad_friction: 1.5,
            drive_stiffness: 4.0e4,
            drive_damping: 2.0e3,
            drive_max_force: 1.0e3,
            scissor_stiffness: 50.0,
            scissor_damping: 0.5,
        }
    }
}

impl GripperBodyConfig {
    /// Checks every field; the error names the field and the allowed range.
    pub fn validate(&self) -> Result<(), SimError> {
        let fields = [
            ("finger_stiffness", self.finger_stiffness, 0.0, 1.0e6),
            ("finger_damping", self.finger_damping, 0.0, 1.0e4),
            ("torque_scale", self.torque_scale, 0.0, 100.0),
            ("contact_threshold_n", self.contact_threshold_n, 0.0, 1.0e3),
            (
                "opening_contact_threshold_n",
                self.opening_contact_threshold_n,
                0.0,
                1.0e4,
            ),
            ("pad_friction", self.pad_friction, 0.0, 10.0),
            ("drive_stiffness", self.drive_stiffness, 0.0, 1.0e8),
            ("drive_damping", self.drive_damping, 0.0, 1.0e7),
            ("drive_max_force", self.drive_max_force, 0.0, 1.0e6),
            ("scissor_stiffness", self.scissor_stiffness, 0.0, 1.0e6),
            ("scissor_damping", self.scissor_damping, 0.0, 1.0e4),
        ];
        for (name, value, lo, hi) in fields {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(SimError::invalid(
                    format!("gripper.{name}"),
                    value,
                    format!("[{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }
}

/// Contact forces and flags of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct PhalanxContacts {
    /// Normal contact force on each phalanx, fingers A, B, C by links 1..3, N.
    pub forces: [[f64; 3]; 3],
    /// The flags for [`Gripper::step`]: force above the threshold.
    pub contacts: GripperContacts,
}

impl PhalanxContacts {
    /// Number of phalanges in contact.
    pub fn count(&self) -> usize {
        self.contacts
            .fingers
            .iter()
            .flatten()
            .filter(|&&c| c)
            .count()
    }
}

/// How the palm is held.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mount {
    /// Fixed anchor + prismatic X, Y, Z drives: the joints and the palm position at zero.
    Floating {
        drives: [MultibodyJointHandle; 3],
        origin: Vector3<f64>,
    },
    /// Fixed impulse joint to the arm's flange.
    Arm,
}

/// The gripper's bodies, colliders and joints in a [`World`].
#[derive(Debug, Clone)]
pub struct GripperBody {
    config: GripperBodyConfig,
    mount: Mount,
    palm: RigidBodyHandle,
    palm_collider: ColliderHandle,
    phalanges: [[RigidBodyHandle; 3]; 3],
    colliders: [[ColliderHandle; 3]; 3],
    finger_joints: [[MultibodyJointHandle; 3]; 3],
    scissor_joints: [ImpulseJointHandle; 2],
    scissor_bases: [RigidBodyHandle; 2],
    dt: f64,
}

fn unknown(what: &str) -> SimError {
    SimError::UnknownHandle { what: what.into() }
}

/// Rotation taking Rapier's joint x axis onto `axis`.
fn x_to(axis: Vector) -> Rotation {
    Rotation::from_rotation_arc(Vector::X, axis.normalize())
}

/// Mass properties of a box of `mass` with full edges `size`, centred at `center`.
fn box_mass(mass: f64, size: [f64; 3], center: Vector) -> MassProperties {
    let [x, y, z] = size.map(|s| s * s);
    let m = mass / 12.0;
    MassProperties::new(
        center,
        mass as f32,
        Vector::new(
            (m * (y + z)) as f32,
            (m * (x + z)) as f32,
            (m * (x + y)) as f32,
        ),
    )
}

/// A revolute multibody joint about `axis` (in both bodies' frames at zero), `frame1` in the
/// parent, the child frame at the joint, limited to `range`, with a force-based position
/// motor.
fn revolute(
    frame1: Pose,
    axis: Vector,
    range: [f64; 2],
    stiffness: f64,
    damping: f64,
) -> GenericJoint {
    let q = x_to(axis);
    GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
        .local_frame1(frame1 * Pose::from_rotation(q))
        .local_frame2(Pose::from_rotation(q))
        .contacts_enabled(false)
        .limits(JointAxis::AngX, [range[0] as f32, range[1] as f32])
        .motor_model(JointAxis::AngX, MotorModel::ForceBased)
        .set_motor(JointAxis::AngX, 0.0, 0.0, stiffness as f32, damping as f32)
        .motor_max_force(JointAxis::AngX, 0.0)
        .build()
}

/// What [`build_fingers`] made.
struct Fingers {
    phalanges: [[RigidBodyHandle; 3]; 3],
    colliders: [[ColliderHandle; 3]; 3],
    joints: [[Option<MultibodyJointHandle>; 3]; 3],
    scissors: [ImpulseJointHandle; 2],
    scissor_bases: [RigidBodyHandle; 2],
}

fn phalanx_collider(k: usize, friction: f64) -> rapier3d::prelude::Collider {
    let l = PHALANX_LENGTHS[k];
    ColliderBuilder::cuboid(
        (PHALANX_THICKNESS / 2.0) as f32,
        (l / 2.0) as f32,
        (PHALANX_WIDTH / 2.0) as f32,
    )
    .translation(Vector::new(0.0, (l / 2.0) as f32, 0.0))
    .density(0.0)
    .friction(friction as f32)
    .restitution(0.0)
    .collision_groups(groups::GRIPPER)
    .build()
}

/// Adds the scissor bases and phalanges under `palm` (already in the world) at the palm pose
/// `palm_pose`. Finger frames: A's chain starts at its base; B's and C's bases are turned by
/// 180 degrees about the palm y axis so that every finger closes about its own +z towards its
/// own -x (which is towards the palm centre for all three).
fn build_fingers(
    physics: &mut rapier3d::prelude::PhysicsWorld,
    palm: RigidBodyHandle,
    palm_pose: Pose,
    config: &GripperBodyConfig,
) -> Fingers {
    let splay = Rotation::from_rotation_z(-(FINGER_SPLAY_DEG.to_radians() as f32));
    let mut phalanges = [[RigidBodyHandle::invalid(); 3]; 3];
    let mut colliders = [[ColliderHandle::invalid(); 3]; 3];
    let mut joints = [[None; 3]; 3];
    let mut scissors = [ImpulseJointHandle::invalid(); 2];
    let mut scissor_bases = [RigidBodyHandle::invalid(); 2];
    for (f, base) in FINGER_BASES.iter().enumerate() {
        let base_t = vector_to_rapier(&Vector3::from(*base));
        // Parent of joint 1 and the joint-1 frame in that parent.
        let (mut parent, mut frame1, mut parent_pose) = if f == 0 {
            (
                palm,
                Pose::from_parts(base_t + Vector::new(0.0, PALM_TO_JOINT1 as f32, 0.0), splay),
                palm_pose,
            )
        } else {
            let flip = Rotation::from_rotation_y(std::f32::consts::PI);
            let scissor_frame = Pose::from_parts(base_t, flip);
            let pose = palm_pose * scissor_frame;
            let body = RigidBodyBuilder::dynamic()
                .pose(pose)
                .additional_mass_properties(box_mass(
                    SCISSOR_LINK_MASS,
                    [PHALANX_THICKNESS, PALM_TO_JOINT1, PHALANX_WIDTH],
                    Vector::new(0.0, (PALM_TO_JOINT1 / 2.0) as f32, 0.0),
                ))
                .can_sleep(false)
                .build();
            let handle = physics.bodies.insert(body);
            // B turns by +angle about palm +y, C by +angle about palm -y (both: towards each
            // other for positive angles), matching `ScissorOutput::rotation`.
            let axis = if f == 1 { Vector::Y } else { -Vector::Y };
            let joint = revolute(
                scissor_frame,
                axis,
                [
                    SCISSOR_WIDE_DEG.to_radians(),
                    SCISSOR_PINCH_DEG.to_radians(),
                ],
                config.scissor_stiffness,
                config.scissor_damping,
            );
            // An impulse joint, so that B and C are multibodies of their own (rooted at their
            // scissor bases) instead of links of the palm's: the cost of Rapier's multibody
            // step grows with the square (mass matrix) and cube (its factorisation) of the
            // dofs, and three chains of 9 dofs cost a fraction of one of 17.
            scissors[f - 1] = physics.impulse_joints.insert(palm, handle, joint, true);
            scissor_bases[f - 1] = handle;
            (
                handle,
                Pose::from_parts(Vector::new(0.0, PALM_TO_JOINT1 as f32, 0.0), splay),
                pose,
            )
        };
        for k in 0..3 {
            let pose = parent_pose * frame1;
            let l = PHALANX_LENGTHS[k];
            let body = RigidBodyBuilder::dynamic()
                .pose(pose)
                .additional_mass_properties(box_mass(
                    PHALANX_MASSES[k],
                    [PHALANX_THICKNESS, l, PHALANX_WIDTH],
                    Vector::new(0.0, (l / 2.0) as f32, 0.0),
                ))
                .can_sleep(false)
                .build();
            let handle = physics.bodies.insert(body);
            colliders[f][k] = physics.colliders.insert_with_parent(
                phalanx_collider(k, config.pad_friction),
                handle,
                &mut physics.bodies,
            );
            let joint = revolute(
                frame1,
                Vector::Z,
                JOINT_RANGES[k],
                config.finger_stiffness,
                config.finger_damping,
            );
            joints[f][k] = physics.multibody_joints.insert(parent, handle, joint, true);
            phalanges[f][k] = handle;
            parent = handle;
            parent_pose = pose;
            frame1 = Pose::from_translation(Vector::new(0.0, l as f32, 0.0));
        }
    }
    // Each finger chain's multibody: no self-contacts, and the root's free joint (which
    // Rapier starts at the origin) takes the root body's pose.
    for first in joints.iter().filter_map(|j| j[0]) {
        if let Some((mb, _)) = physics.multibody_joints.get_mut(first) {
            mb.set_self_contacts_enabled(false);
            mb.forward_kinematics(&physics.bodies, true);
            mb.update_rigid_bodies(&mut physics.bodies, true);
        }
    }
    Fingers {
        phalanges,
        colliders,
        joints,
        scissors,
        scissor_bases,
    }
}

fn palm_body(pose: Pose, gravity_scale: f32) -> rapier3d::prelude::RigidBody {
    RigidBodyBuilder::dynamic()
        .pose(pose)
        .gravity_scale(gravity_scale)
        .additional_mass_properties(box_mass(
            PALM_MASS - 2.0 * SCISSOR_LINK_MASS,
            PALM_HALF_EXTENTS.map(|h| 2.0 * h),
            Vector::new(0.0, PALM_CENTER_Y as f32, 0.0),
        ))
        .can_sleep(false)
        .build()
}

fn palm_collider(friction: f64) -> rapier3d::prelude::Collider {
    let [hx, hy, hz] = PALM_HALF_EXTENTS.map(|h| h as f32);
    ColliderBuilder::cuboid(hx, hy, hz)
        .translation(Vector::new(0.0, PALM_CENTER_Y as f32, 0.0))
        .density(0.0)
        .friction(friction as f32)
        .collision_groups(groups::GRIPPER)
        .build()
}

fn all_some<T: Copy, const N: usize>(v: [Option<T>; N], what: &str) -> Result<[T; N], SimError> {
    let mut out = Vec::with_capacity(N);
    for x in v {
        out.push(x.ok_or_else(|| SimError::Model(format!("Rapier refused a {what} joint")))?);
    }
    out.try_into()
        .map_err(|_| SimError::Model(format!("{what} joints")))
}

impl GripperBody {
    /// A free-floating gripper for gripper-only scenes: palm at `palm_pose` (world frame; its
    /// orientation stays fixed), held by a fixed anchor and three motorised prismatic joints
    /// along world X, Y, Z. Palm and carriages are gravity-free (the drive's gravity
    /// compensation, as a robot controller would do), the fingers are not.
    pub fn build_floating(
        world: &mut World,
        palm_pose: &Isometry3<f64>,
        config: &GripperBodyConfig,
    ) -> Result<Self, SimError> {
        config.validate()?;
        check_pose(palm_pose)?;
        let cfg = config.clone();
        let pose = pose_to_rapier(palm_pose);
        let origin = palm_pose.translation.vector;
        let built = world.guarded("building the floating gripper", |physics| {
            let anchor_pose = Pose::from_translation(pose.translation);
            let anchor = physics
                .bodies
                .insert(RigidBodyBuilder::fixed().pose(anchor_pose).build());
            let mut parent = anchor;
            let mut drives = [None; 3];
            let mut palm = anchor;
            for (i, axis) in [Vector::X, Vector::Y, Vector::Z].into_iter().enumerate() {
                let q = x_to(axis);
                let last = i == 2;
                let body = if last {
                    palm_body(pose, 0.0)
                } else {
                    RigidBodyBuilder::dynamic()
                        .pose(anchor_pose)
                        .gravity_scale(0.0)
                        .additional_mass_properties(MassProperties::new(
                            Vector::ZERO,
                            CARRIAGE_MASS as f32,
                            Vector::splat(1e-3),
                        ))
                        .can_sleep(false)
                        .build()
                };
                let handle = physics.bodies.insert(body);
                // The palm's frame is rotated; the drive frame in it undoes that rotation.
                let frame2 = if last {
                    Pose::from_rotation(pose.rotation.inverse() * q)
                } else {
                    Pose::from_rotation(q)
                };
                let joint = GenericJointBuilder::new(JointAxesMask::LOCKED_PRISMATIC_AXES)
                    .local_frame1(Pose::from_rotation(q))
                    .local_frame2(frame2)
                    .contacts_enabled(false)
                    .motor_model(JointAxis::LinX, MotorModel::ForceBased)
                    .set_motor(
                        JointAxis::LinX,
                        0.0,
                        0.0,
                        cfg.drive_stiffness as f32,
                        cfg.drive_damping as f32,
                    )
                    .motor_max_force(JointAxis::LinX, cfg.drive_max_force as f32)
                    .build();
                drives[i] = physics.multibody_joints.insert(parent, handle, joint, true);
                parent = handle;
                palm = handle;
            }
            let palm_collider = physics.colliders.insert_with_parent(
                palm_collider(cfg.pad_friction),
                palm,
                &mut physics.bodies,
            );
            let fingers = build_fingers(physics, palm, pose, &cfg);
            if let Some(h) = drives[0] {
                if let Some((mb, _)) = physics.multibody_joints.get_mut(h) {
                    mb.set_self_contacts_enabled(false);
                }
            }
            (drives, palm, palm_collider, fingers)
        })?;
        let (drives, palm, palm_collider, fingers) = built;
        Self::assemble(
            world,
            config,
            Mount::Floating {
                drives: all_some(drives, "palm drive")?,
                origin,
            },
            palm,
            palm_collider,
            fingers,
        )
    }

    /// The gripper mounted on the arm's flange: the palm frame is `palm_in_flange` in the
    /// flange frame (normally [`palm_in_mount`]: the mount face on the flange). The palm
    /// (dynamic, gravity-affected) roots the multibody of finger A and carries B and C through
    /// their scissor joints; a fixed impulse joint holds it on the flange link
    /// ([`SimArm::fix_to_flange`]); it follows the arm in both arm modes.
    pub fn build_on_arm(
        world: &mut World,
        arm: &SimArm,
        palm_in_flange: &Isometry3<f64>,
        config: &GripperBodyConfig,
    ) -> Result<Self, SimError> {
        config.validate()?;
        check_pose(palm_in_flange)?;
        let palm_pose = pose_to_rapier(&(arm.flange_pose(world)? * palm_in_flange));
        let cfg = config.clone();
        let (palm, palm_collider, fingers) = world.guarded("building the gripper", |physics| {
            let palm = physics.bodies.insert(palm_body(palm_pose, 1.0));
            let c = physics.colliders.insert_with_parent(
                palm_collider(cfg.pad_friction),
                palm,
                &mut physics.bodies,
            );
            let fingers = build_fingers(physics, palm, palm_pose, &cfg);
            (palm, c, fingers)
        })?;
        arm.fix_to_flange(world, palm, palm_in_flange)?;
        Self::assemble(world, config, Mount::Arm, palm, palm_collider, fingers)
    }

    fn assemble(
        world: &World,
        config: &GripperBodyConfig,
        mount: Mount,
        palm: RigidBodyHandle,
        palm_collider: ColliderHandle,
        fingers: Fingers,
    ) -> Result<Self, SimError> {
        let mut finger_joints = [[None; 3]; 3];
        for (f, joints) in fingers.joints.iter().enumerate() {
            finger_joints[f] = *joints;
        }
        let finger_joints = [
            all_some(finger_joints[0], "finger")?,
            all_some(finger_joints[1], "finger")?,
            all_some(finger_joints[2], "finger")?,
        ];
        Ok(GripperBody {
            config: config.clone(),
            mount,
            palm,
            palm_collider,
            phalanges: fingers.phalanges,
            colliders: fingers.colliders,
            finger_joints,
            scissor_joints: fingers.scissors,
            scissor_bases: fingers.scissor_bases,
            dt: world.config().timestep_s,
        })
    }

    /// The parameters it was built with.
    pub fn config(&self) -> &GripperBodyConfig {
        &self.config
    }

    /// The palm body.
    pub fn palm(&self) -> RigidBodyHandle {
        self.palm
    }

    /// The palm's collider.
    pub fn palm_collider(&self) -> ColliderHandle {
        self.palm_collider
    }

    /// Phalanx bodies, fingers A, B, C by links 1..3.
    pub fn phalanges(&self) -> &[[RigidBodyHandle; 3]; 3] {
        &self.phalanges
    }

    /// Phalanx colliders, fingers A, B, C by links 1..3.
    pub fn phalanx_colliders(&self) -> &[[ColliderHandle; 3]; 3] {
        &self.colliders
    }

    /// Whether `c` is one of the gripper's colliders.
    pub fn is_own_collider(&self, c: ColliderHandle) -> bool {
        c == self.palm_collider || self.colliders.iter().flatten().any(|&x| x == c)
    }

    /// The palm pose in the world frame.
    pub fn palm_pose(&self, world: &World) -> Result<Isometry3<f64>, SimError> {
        let body = world
            .physics()
            .bodies
            .get(self.palm)
            .ok_or_else(|| unknown("palm body"))?;
        Ok(pose_from_rapier(body.position()))
    }

    /// The tool point in the world frame.
    pub fn tool_point(&self, world: &World) -> Result<Vector3<f64>, SimError> {
        Ok(
            (self.palm_pose(world)? * nalgebra::Point3::from(Vector3::from(TOOL_POINT_IN_PALM)))
                .coords,
        )
    }

    /// Simulated joint angles theta1..3 of fingers A, B, C, radians.
    pub fn joint_angles(&self, world: &World) -> Result<[[f64; 3]; 3], SimError> {
        let mut out = [[0.0; 3]; 3];
        for (f, joints) in self.finger_joints.iter().enumerate() {
            for (k, h) in joints.iter().enumerate() {
                out[f][k] = joint_coordinate(world, *h, 3)?;
            }
        }
        Ok(out)
    }

    /// Simulated scissor angles of B and C, radians (positive towards each other).
    pub fn scissor_angles(&self, world: &World) -> Result<[f64; 2], SimError> {
        Ok([
            revolute_angle(world, self.scissor_joints[0])?,
            revolute_angle(world, self.scissor_joints[1])?,
        ])
    }

    /// Whether any collider of the gripper comes within `margin` (m) of a collider that is not
    /// the gripper's, by their bounding boxes (the narrow phase's candidate pairs of the last
    /// step). While nothing is near, the fingers move in free air.
    pub fn near_anything(&self, world: &World, margin: f64) -> bool {
        let physics = world.physics();
        let margin = margin as f32;
        std::iter::once(self.palm_collider)
            .chain(self.colliders.iter().flatten().copied())
            .any(|h| {
                let Some(own) = physics.colliders.get(h) else {
                    return false;
                };
                let own_box = own.compute_aabb().loosened(margin);
                physics.narrow_phase.contact_pairs_with(h).any(|pair| {
                    let other = if pair.collider1 == h {
                        pair.collider2
                    } else {
                        pair.collider1
                    };
                    !self.is_own_collider(other)
                        && physics
                            .colliders
                            .get(other)
                            .is_some_and(|o| own_box.intersects(&o.compute_aabb()))
                })
            })
    }

    /// Commands the floating palm: its position (world frame, m) and velocity (m/s) for the
    /// next step. Fails for a gripper mounted on the arm (move the arm instead).
    pub fn set_palm_target(
        &self,
        world: &mut World,
        position: &Vector3<f64>,
        velocity: &Vector3<f64>,
    ) -> Result<(), SimError> {
        let Mount::Floating { drives, origin } = self.mount else {
            return Err(SimError::invalid(
                "palm target",
                "a gripper on the arm",
                "a floating gripper",
            ));
        };
        for (i, (p, v)) in position.iter().zip(velocity.iter()).enumerate() {
            if !p.is_finite() || !v.is_finite() {
                return Err(SimError::invalid(
                    format!("palm target[{i}]"),
                    format!("{p} m, {v} m/s"),
                    "finite numbers",
                ));
            }
        }
        let (k, d) = (self.config.drive_stiffness, self.config.drive_damping);
        world.guarded("commanding the palm", |physics| {
            for (i, h) in drives.iter().enumerate() {
                if let Some((mb, link)) = physics.multibody_joints.get_mut(*h) {
                    if let Some(link) = mb.link_mut(link) {
                        link.joint.data.set_motor(
                            JointAxis::LinX,
                            (position[i] - origin[i]) as f32,
                            velocity[i] as f32,
                            k as f32,
                            d as f32,
                        );
                    }
                }
            }
        })
    }

    /// Puts the gripper of an arm mount at rest with its palm at `palm_pose` (world frame),
    /// the finger and scissor joints where they are. Used together with
    /// [`SimArm::reset`](super::SimArm::reset) to place the arm and the hand at once: a reset
    /// arm alone would leave the hand behind and the flange mount would yank it across.
    pub fn teleport(&self, world: &mut World, palm_pose: &Isometry3<f64>) -> Result<(), SimError> {
        check_pose(palm_pose)?;
        let pose = pose_to_rapier(palm_pose);
        let palm = self.palm;
        let bases = self.scissor_bases;
        let chains = self.finger_joints.map(|j| j[0]);
        let ok = world.guarded("placing the gripper", |physics| {
            let Some(old_palm) = physics.bodies.get(palm).map(|b| *b.position()) else {
                return false;
            };
            // The palm and the two scissor bases (the roots of the three finger chains) keep
            // their poses relative to each other.
            let mut roots = vec![(palm, pose)];
            for base in bases {
                let Some(b) = physics.bodies.get(base) else {
                    return false;
                };
                roots.push((base, pose * old_palm.inverse() * *b.position()));
            }
            for (handle, p) in roots {
                let Some(body) = physics.bodies.get_mut(handle) else {
                    return false;
                };
                body.set_position(p, true);
                body.set_linvel(Vector::ZERO, true);
                body.set_angvel(Vector::ZERO, true);
            }
            follow_roots(physics, chains, true)
        })?;
        if ok {
            Ok(())
        } else {
            Err(unknown("gripper multibody"))
        }
    }

    /// Moves the gripper of an arm mount by `delta` (world frame, m) without changing its
    /// velocities or its joints: the palm and the scissor bases (the roots of the three finger
    /// chains) are translated and the chains follow. Used with the arm moved by the same
    /// translation to leave out steps of a constant-speed lift
    /// ([`crate::sim::grasp::HandCarrier::skip_lift`]). Fails for a floating gripper.
    pub fn translate(&self, world: &mut World, delta: &Vector3<f64>) -> Result<(), SimError> {
        if !matches!(self.mount, Mount::Arm) {
            return Err(SimError::invalid(
                "gripper translation",
                "a floating gripper",
                "a gripper on the arm",
            ));
        }
        if !delta.iter().all(|v| v.is_finite()) {
            return Err(SimError::invalid(
                "gripper translation",
                format!("{delta:?}"),
                "finite",
            ));
        }
        let d = vector_to_rapier(delta);
        let mut moved = vec![self.palm];
        moved.extend(self.scissor_bases);
        let chains = self.finger_joints.map(|j| j[0]);
        let ok = world.guarded("moving the gripper", |physics| {
            for h in moved {
                let Some(body) = physics.bodies.get_mut(h) else {
                    return false;
                };
                let mut p = *body.position();
                p.translation += d;
                body.set_position(p, false);
            }
            follow_roots(physics, chains, false)
        })?;
        if ok {
            Ok(())
        } else {
            Err(unknown("gripper multibody"))
        }
    }

    /// Every collider of the gripper (palm first, then the phalanges of A, B, C by link) with
    /// its pose in the palm frame, as it is now: with open fingers, the shape of the hand for
    /// clearance queries that need no physics step.
    pub fn colliders_in_palm(
        &self,
        world: &World,
    ) -> Result<Vec<(Isometry3<f64>, rapier3d::parry::shape::SharedShape)>, SimError> {
        let physics = world.physics();
        let palm_inv = self.palm_pose(world)?.inverse();
        std::iter::once(self.palm_collider)
            .chain(self.colliders.iter().flatten().copied())
            .map(|h| {
                let c = physics
                    .colliders
                    .get(h)
                    .ok_or_else(|| unknown("gripper collider"))?;
                Ok((
                    palm_inv * pose_from_rapier(c.position()),
                    c.shared_shape().clone(),
                ))
            })
            .collect()
    }

    /// Applies the controller's joint commands to the phalanx and scissor motors.
    pub fn apply(&self, world: &mut World, outputs: &GripperOutputs) -> Result<(), SimError> {
        let cfg = &self.config;
        let mut commands = Vec::with_capacity(11);
        for (f, finger) in outputs.fingers.iter().enumerate() {
            for (k, j) in finger.joints.iter().enumerate() {
                commands.push((
                    self.finger_joints[f][k],
                    j.target,
                    j.velocity,
                    j.max_torque * cfg.torque_scale,
                    cfg.finger_stiffness,
                    cfg.finger_damping,
                ));
            }
        }
        let s = &outputs.scissor;
        // Both scissor joints' axes are set up so that +angle turns towards the other finger.
        let scissor = (
            s.angle,
            s.velocity,
            s.max_torque,
            cfg.scissor_stiffness,
            cfg.scissor_damping,
        );
        if let Some(bad) = commands
            .iter()
            .map(|c| (c.1, c.2, c.3))
            .chain(std::iter::once((scissor.0, scissor.1, scissor.2)))
            .find(|c| !(c.0.is_finite() && c.1.is_finite() && c.2.is_finite() && c.2 >= 0.0))
        {
            return Err(SimError::invalid(
                "gripper joint command",
                format!("target {} velocity {} torque {}", bad.0, bad.1, bad.2),
                "finite, torque >= 0",
            ));
        }
        let scissors = self.scissor_joints;
        world.guarded("commanding the gripper", |physics| {
            for (h, target, velocity, torque, k, d) in commands {
                if let Some((mb, link)) = physics.multibody_joints.get_mut(h) {
                    if let Some(link) = mb.link_mut(link) {
                        set_angular_motor(&mut link.joint.data, (target, velocity, torque, k, d));
                    }
                }
            }
            for h in scissors {
                if let Some(joint) = physics.impulse_joints.get_mut(h, true) {
                    set_angular_motor(&mut joint.data, scissor);
                }
            }
        })
    }

    /// Normal contact forces on every phalanx from the last step's contact manifolds, and the
    /// contact flags they give.
    pub fn sense(&self, world: &World) -> PhalanxContacts {
        let physics = world.physics();
        let inv_dt = if self.dt > 0.0 { 1.0 / self.dt } else { 0.0 };
        let mut out = PhalanxContacts::default();
        for f in 0..3 {
            for k in 0..3 {
                let c = self.colliders[f][k];
                // Pairs with the gripper's own colliders are skipped: the collision
                // groups keep them apart, but the narrow phase may still list such pairs.
                let impulse: f64 = physics
                    .narrow_phase
                    .contact_pairs_with(c)
                    .filter(|pair| {
                        let other = if pair.collider1 == c {
                            pair.collider2
                        } else {
                            pair.collider1
                        };
                        !self.is_own_collider(other)
                    })
                    .map(|pair| f64::from(pair.total_impulse_magnitude()))
                    .sum();
                let force = impulse * inv_dt;
                out.forces[f][k] = force;
                out.contacts.fingers[f][k] = force > self.config.contact_threshold_n;
            }
        }
        out
    }

    /// One control step of the gripper: contact forces of the last physics step in (for an
    /// opening finger against [`GripperBodyConfig::opening_contact_threshold_n`]), the
    /// controller stepped by the world's timestep, its joint commands applied. Call before
    /// [`World::step`]. While no collider of the gripper comes within
    /// [`PhysicsConfig::free_air_margin_m`](super::PhysicsConfig::free_air_margin_m) of
    /// anything else, the next step runs with the world's free-air solver settings
    /// ([`World::set_next_phase`]).
    pub fn control(
        &self,
        world: &mut World,
        gripper: &mut Gripper,
    ) -> Result<(GripperOutputs, PhalanxContacts), SimError> {
        let mut sensed = self.sense(world);
        for id in FingerId::ALL {
            if gripper.finger(id).state() == FingerState::Opening {
                let f = id.index();
                for k in 0..3 {
                    sensed.contacts.fingers[f][k] =
                        sensed.forces[f][k] > self.config.opening_contact_threshold_n;
                }
            }
        }
        let outputs = gripper.step(self.dt, &sensed.contacts);
        self.apply(world, &outputs)?;
        if world.config().free_air_substeps > 0
            && !self.near_anything(world, world.config().free_air_margin_m)
        {
            world.set_next_phase(StepPhase::FreeAir);
        }
        Ok((outputs, sensed))
    }
}

/// Coordinate `index` of the multibody joint `h` (0..3 linear, 3..6 angular).
/// Makes the finger chains `chains` follow their roots after the roots were moved: forward
/// kinematics from the roots' poses, written to the link bodies; `at_rest` also zeroes the
/// chains' joint velocities. False when a chain is missing.
fn follow_roots(
    physics: &mut rapier3d::prelude::PhysicsWorld,
    chains: [MultibodyJointHandle; 3],
    at_rest: bool,
) -> bool {
    for chain in chains {
        let Some((mb, _)) = physics.multibody_joints.get_mut(chain) else {
            return false;
        };
        if at_rest {
            mb.generalized_velocity_mut().fill(0.0);
        }
        mb.forward_kinematics(&physics.bodies, true);
        mb.update_rigid_bodies(&mut physics.bodies, true);
    }
    true
}

fn joint_coordinate(world: &World, h: MultibodyJointHandle, index: usize) -> Result<f64, SimError> {
    let (mb, link) = world
        .physics()
        .multibody_joints
        .get(h)
        .ok_or_else(|| unknown("gripper joint"))?;
    let link = mb.link(link).ok_or_else(|| unknown("gripper link"))?;
    Ok(f64::from(link.joint.coords()[index]))
}

/// Angle of the revolute impulse joint `h` (its frame-2 rotation about frame 1's x axis, the
/// same convention as a multibody revolute coordinate), radians in (-pi, pi].
fn revolute_angle(world: &World, h: ImpulseJointHandle) -> Result<f64, SimError> {
    let physics = world.physics();
    let joint = physics
        .impulse_joints
        .get(h)
        .ok_or_else(|| unknown("scissor joint"))?;
    let pose = |b: RigidBodyHandle| {
        physics
            .bodies
            .get(b)
            .map(|b| *b.position())
            .ok_or_else(|| unknown("scissor body"))
    };
    let frame1 = pose(joint.body1())? * joint.data.local_frame1;
    let frame2 = pose(joint.body2())? * joint.data.local_frame2;
    // The twist of the relative rotation about x (the joint's free axis); the solver's small
    // errors about the locked axes do not enter it.
    let q = rotation_from_rapier((frame1.inverse() * frame2).rotation);
    let (x, w) = (q.coords.x, q.coords.w);
    let mut angle = 2.0 * x.atan2(w);
    if angle > std::f64::consts::PI {
        angle -= std::f64::consts::TAU;
    } else if angle <= -std::f64::consts::PI {
        angle += std::f64::consts::TAU;
    }
    Ok(angle)
}

fn check_pose(p: &Isometry3<f64>) -> Result<(), SimError> {
    let ok = p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite());
    if ok {
        Ok(())
    } else {
        Err(SimError::invalid("pose", format!("{p:?}"), "a finite pose"))
    }
}

/// Sets the angular position motor of a finger or scissor joint, `(target rad, velocity
/// rad/s, max torque N m, stiffness, damping)`: multibody and impulse joints share the joint
/// data type, so the one command serves both kinds.
fn set_angular_motor(joint: &mut GenericJoint, (target, velocity, torque, k, d): MotorCommand) {
    joint
        .set_motor(
            JointAxis::AngX,
            target as f32,
            velocity as f32,
            k as f32,
            d as f32,
        )
        .set_motor_max_force(JointAxis::AngX, torque as f32);
}

/// `(target, velocity, max torque, stiffness, damping)` of one joint motor.
type MotorCommand = (f64, f64, f64, f64, f64);
