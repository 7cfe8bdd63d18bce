//! The task's grasp: the scripted routine of [`crate::sim::grasp`] with the hand on the arm,
//! and what the task reads from it (contacts, grasp quality, the lift's verdict).
//!
//! The arm tracks each 2 ms target by inverse kinematics (the nearest feasible arm angle, so
//! consecutive targets never jump in the null space), descending at most [`DESCENT_SPEED`]
//! while the fingers close. A lift that leaves the object behind (below the success height,
//! untouched, the whole hand above it) ends the routine there: nothing can lift the object any
//! more, so the rest of the lift and the hold would only confirm the failure.

use nalgebra::{Point3, Vector3};

use super::episode::Episode;
use super::info::{Failure, StepInfo, StepOutcome};
use super::Setup;
use crate::arm::Joints;
use crate::gripper::{GripMode, GripperCommand, GripperOutputs};
use crate::sim::convert::{pose_from_rapier, vector_from_rapier};
use crate::sim::grasp::{
    held_clear, run_grasp, GraspHeights, GraspPlan, GraspWatch, HandCarrier, HoldDrift,
    LiftProfile, LiftStep, ObjectInHand, PALM_FACE_Y,
};
use crate::sim::gripper_body::TOOL_POINT_IN_PALM;
use crate::sim::{GripperBody, SimObject, StepPhase, World};
use crate::task::config::SuccessCriterion;
use crate::task::error::TaskError;
use crate::task::quality::{centroid_score, ferrari_canny_l1, GraspContact};

/// Largest tool speed of the grasp routine's descent while the fingers close, m/s.
const DESCENT_SPEED: f64 = 0.15;
/// Largest joint change of one physics step of the grasp routine, rad (0.02 rad in 2 ms is
/// 10 rad/s, above every iiwa joint's speed limit).
const MAX_TRACK_STEP: f64 = 0.02;
/// The tool point in the palm frame, along the approach axis, m.
const TOOL_IN_PALM_Y: f64 = TOOL_POINT_IN_PALM[1];
/// Clearance between the hand's lowest point and the object's highest, above which the two
/// count as apart, m.
const HAND_CLEAR_OF_OBJECT_M: f64 = 0.005;

impl Setup {
    /// Moves `q` to the IK solution of `target` nearest to it; holds `q` when there is none or
    /// when it lies more than [`MAX_TRACK_STEP`] away in any joint (a branch jump).
    fn track_to(&self, target: &[f64; 4], q: &mut Joints) {
        if let Ok(s) = self
            .models
            .arm
            .solve(&self.tool_pose(target), q, &self.track)
        {
            if s.joints
                .iter()
                .zip(q.iter())
                .all(|(a, b)| (a - b).abs() <= MAX_TRACK_STEP)
            {
                *q = s.joints;
            }
        }
    }
}

/// The hand carried by the arm: the tool point at (x, y, yaw) of the trigger, its height
/// commanded in tool coordinates (height above the table).
struct ArmHand<'a> {
    setup: &'a Setup,
    episode: &'a mut Episode,
    x: f64,
    y: f64,
    yaw: f64,
    /// Commanded tool height, m.
    z: f64,
    /// The tool height the descent goes to, m.
    goal: f64,
    /// Tool height where the lift began, m.
    lift_base: f64,
    q: Joints,
}

impl ArmHand<'_> {
    /// One physics step with the tool at the commanded height.
    fn step_at_z(&mut self) -> Result<GripperOutputs, TaskError> {
        self.setup
            .track_to(&[self.x, self.y, self.z, self.yaw], &mut self.q);
        self.episode.physics_step(self.setup, &self.q)
    }
}

impl HandCarrier for ArmHand<'_> {
    type Error = TaskError;

    fn command(&mut self, command: &GripperCommand) {
        self.episode.gripper.command(command);
    }

    fn aim(&mut self, palm_z: f64) {
        self.goal = palm_z - TOOL_IN_PALM_Y - self.setup.config.scene.table_top_z;
    }

    fn stop(&mut self) {
        self.goal = self.z;
    }

    fn step(&mut self) -> Result<GripperOutputs, TaskError> {
        let limit = DESCENT_SPEED * self.setup.config.physics.timestep_s;
        self.z += (self.goal - self.z).clamp(-limit, limit);
        self.step_at_z()
    }

    fn begin_lift(&mut self) {
        self.lift_base = self.z;
    }

    fn lift(&mut self, rise: f64, _speed: f64) -> Result<GripperOutputs, TaskError> {
        // The lift keeps its own speed, not the descent limit.
        self.z = self.lift_base + rise;
        self.episode.world.set_next_phase(StepPhase::Held);
        self.step_at_z()
    }

    fn skip_lift(&mut self, rise: f64) -> Result<bool, TaskError> {
        let z = self.lift_base + rise;
        let target = [self.x, self.y, z, self.yaw];
        // The arm's joints at the new height: the nearest feasible solution, however far
        // (the per-step tracking refuses jumps).
        let Ok(solved) =
            self.setup
                .models
                .arm
                .solve(&self.setup.tool_pose(&target), &self.q, &self.setup.track)
        else {
            return Ok(false);
        };
        let delta = Vector3::new(0.0, 0.0, z - self.z);
        let e = &mut *self.episode;
        e.arm.reset(&mut e.world, &solved.joints)?;
        e.body.translate(&mut e.world, &delta)?;
        e.object.translate(&mut e.world, &delta)?;
        e.q = solved.joints;
        self.q = solved.joints;
        self.z = z;
        Ok(true)
    }
}

/// What the task reads from its grasp: the contacts and quality after the squeeze, the
/// object's rise through the lift and the hold.
struct TaskWatch<'i> {
    info: &'i mut StepInfo,
    criterion: SuccessCriterion,
    success_height: f64,
    com_local: Point3<f64>,
    /// Height of the centre of mass at the end of the squeeze, m.
    com_start: f64,
    /// Lowest and highest rise during the hold, m.
    risen_min: f64,
    risen_max: f64,
    /// The object's drift in the hand through the hold, and the steps of lift and hold.
    drift: HoldDrift,
    profile_steps: usize,
    dt: f64,
    /// Hold steps left out because the object was at rest.
    skipped: usize,
    /// How far the object could have drifted over lift steps left out, m: counted as a loss
    /// of rise.
    unsimulated: f64,
}

impl GraspWatch<ArmHand<'_>> for TaskWatch<'_> {
    fn lift_skipped(&mut self, drift: f64) {
        self.unsimulated += drift;
    }

    fn object_in_hand(
        &mut self,
        hand: &mut ArmHand<'_>,
    ) -> Result<Option<ObjectInHand>, TaskError> {
        let e = &*hand.episode;
        let com = e.object.pose(&e.world)? * self.com_local;
        Ok(Some(ObjectInHand {
            com_in_palm: e.body.palm_pose(&e.world)?.inverse() * com,
            hand_only: held_clear(&e.world, &e.body, &e.object),
        }))
    }

    fn squeezed(&mut self, hand: &mut ArmHand<'_>) -> Result<bool, TaskError> {
        let (setup, e) = (hand.setup, &mut *hand.episode);
        e.read_object(setup)?;
        let contacts = object_contacts(&e.world, &e.body, &e.object);
        let com = e.object_pose * self.com_local;
        self.info.contacts = touching_phalanges(&e.world, &e.body, &e.object);
        self.info.quality = centroid_score(&contacts, &com.coords, e.estimate.height.max(1e-6));
        let friction = 0.5 * (e.randomized.pad_friction + e.model.material.friction);
        let radius = e.model.aabb.extents().norm() / 2.0;
        self.info.epsilon = ferrari_canny_l1(&contacts, &com.coords, friction, radius.max(1e-3));
        self.com_start = com.z;
        Ok(self.criterion != SuccessCriterion::Contacts)
    }

    fn lifted(&mut self, hand: &mut ArmHand<'_>, step: &LiftStep) -> Result<bool, TaskError> {
        let e = &*hand.episode;
        let com = e.object.pose(&e.world)? * self.com_local;
        let rise = com.z - self.com_start - self.unsimulated;
        if step.holding {
            self.risen_min = self.risen_min.min(rise);
            self.risen_max = self.risen_max.max(rise);
            self.drift
                .sample(e.body.palm_pose(&e.world)?.inverse() * com);
            // At rest in the hand: if even the drift carried on over the rest of the hold
            // leaves the object above the success height, the full hold's verdict is known.
            let left = self.profile_steps.saturating_sub(step.index + 1);
            if let Some(drift) = self.drift.expected_drift(left as f64 * self.dt) {
                if left > 0 && self.risen_min - drift >= self.success_height {
                    self.risen_min -= drift;
                    self.skipped = left;
                    return Ok(true);
                }
            }
        }
        // The outcome is decided once the rising hand has left the object behind: from then
        // on the hand only rises (or holds still), so nothing can lift the object again.
        if rise < self.success_height && hand_has_left_object(&e.world, &e.body, &e.object) {
            self.risen_min = self.risen_min.min(rise);
            return Ok(true);
        }
        Ok(false)
    }
}

impl Episode {
    /// The grasp at the current pose (close, squeeze, lift, hold); ends the episode.
    pub(super) fn grasp(
        &mut self,
        setup: &Setup,
        mode: Option<GripMode>,
        mut info: StepInfo,
    ) -> Result<StepOutcome, TaskError> {
        info.grasp_attempted = true;
        self.sync(setup)?;
        let cfg = &setup.config.grasp;
        let dt = setup.config.physics.timestep_s;
        let steps = |t: f64| (t / dt).round().max(0.0) as usize;
        let top_z = setup.config.scene.table_top_z;
        // What the hand knows of the object: its top from the palm sensor (or, without a
        // reading, the estimate's height).
        let palm = setup.palm_pose(&self.q)?;
        let face_z = (palm * Point3::new(0.0, PALM_FACE_Y, 0.0)).z;
        let object_top = match self.sensor(setup, &palm) {
            Some(d) => face_z - d,
            None => top_z + self.estimate.height,
        };
        let heights = GraspHeights::over(top_z, object_top);
        let plan = GraspPlan {
            close: GripperCommand::go(mode.unwrap_or(cfg.mode), 255, cfg.speed, cfg.force),
            settle_steps: 0,
            close_steps: steps(cfg.close_timeout),
            squeeze_steps: steps(cfg.squeeze_time),
            lift: LiftProfile::Stepped {
                travel: cfg.lift_travel,
                speed: cfg.lift_speed,
                lift_steps: steps(cfg.lift_travel / cfg.lift_speed),
                hold_steps: steps(cfg.hold_time),
            },
            dt,
            quasi_static: cfg.quasi_static,
        };
        let lift_steps = plan.lift.steps();
        let com_local = Point3::from(self.model.mass_properties.center_of_mass.coords);
        let [x, y, _, yaw] = self.target;
        let z = palm.translation.z - TOOL_IN_PALM_Y - top_z;
        let q = self.q;
        let mut hand = ArmHand {
            setup,
            episode: self,
            x,
            y,
            yaw,
            z,
            goal: z,
            lift_base: z,
            q,
        };
        let mut watch = TaskWatch {
            info: &mut info,
            criterion: cfg.success,
            success_height: cfg.success_height,
            com_local,
            com_start: 0.0,
            risen_min: f64::INFINITY,
            risen_max: f64::NEG_INFINITY,
            drift: HoldDrift::new(cfg.quasi_static, dt),
            profile_steps: lift_steps,
            dt,
            skipped: 0,
            unsimulated: 0.0,
        };
        let run = run_grasp(&mut hand, &plan, &heights, &mut watch)?;
        let (risen_min, risen_max) = (watch.risen_min, watch.risen_max);
        let com_start = watch.com_start;
        // The episode's clock counts the whole script, whether or not all its steps ran.
        let skipped = watch.skipped + run.squeeze_skipped + run.lift_skipped;
        self.sim_time += skipped as f64 * dt;
        let closed = run.closing_steps.is_some();
        info.physics_steps += run.physics_steps;
        if !run.lifted {
            info.success = closed && info.contacts >= 3;
            if !info.success {
                info.failure = Failure::Missed;
            }
            return Ok(StepOutcome::new(info, true));
        }
        self.read_object(setup)?;
        info.lifted = (self.object_pose * com_local).z - com_start;
        let held = risen_min >= cfg.success_height;
        info.success = closed && held;
        if !info.success {
            info.failure = if risen_max >= cfg.success_height {
                Failure::Slipped
            } else {
                Failure::Missed
            };
        }
        Ok(StepOutcome::new(info, true))
    }
}

/// Contacts of the hand on the object from the last step's contact manifolds: world point,
/// normal into the object and normal force.
fn object_contacts(world: &World, body: &GripperBody, object: &SimObject) -> Vec<GraspContact> {
    let physics = world.physics();
    let dt = world.config().timestep_s;
    let mut out = Vec::new();
    for &oc in &object.colliders {
        for pair in physics.narrow_phase.contact_pairs_with(oc) {
            let hand_is_1 = body.is_own_collider(pair.collider1);
            let hand_is_2 = body.is_own_collider(pair.collider2);
            if !(hand_is_1 || hand_is_2) {
                continue;
            }
            let Some(c1) = physics.colliders.get(pair.collider1) else {
                continue;
            };
            for m in pair.manifolds() {
                let n = vector_from_rapier(m.data.normal);
                // The manifold normal points from collider 1 to collider 2.
                let into_object = if hand_is_1 { n } else { -n };
                for p in &m.points {
                    let impulse = f64::from(p.data.impulse);
                    if impulse <= 0.0 {
                        continue;
                    }
                    let world_p = pose_from_rapier(c1.position())
                        * Point3::from(vector_from_rapier(p.local_p1));
                    out.push(GraspContact {
                        point: world_p.coords,
                        normal: into_object,
                        force: impulse / dt,
                    });
                }
            }
        }
    }
    out
}

/// Whether no collider of the hand touches the object and the hand's lowest point is at least
/// [`HAND_CLEAR_OF_OBJECT_M`] above the object's highest (bounding boxes of the colliders).
fn hand_has_left_object(world: &World, body: &GripperBody, object: &SimObject) -> bool {
    let physics = world.physics();
    let mut object_top = f64::NEG_INFINITY;
    for &oc in &object.colliders {
        let Some(c) = physics.colliders.get(oc) else {
            return false;
        };
        object_top = object_top.max(f64::from(c.compute_aabb().maxs.z));
        let touched = physics.narrow_phase.contact_pairs_with(oc).any(|pair| {
            (body.is_own_collider(pair.collider1) || body.is_own_collider(pair.collider2))
                && pair.has_any_active_contact()
        });
        if touched {
            return false;
        }
    }
    let hand = std::iter::once(body.palm_collider())
        .chain(body.phalanx_colliders().iter().flatten().copied());
    let mut hand_bottom = f64::INFINITY;
    for h in hand {
        let Some(c) = physics.colliders.get(h) else {
            return false;
        };
        hand_bottom = hand_bottom.min(f64::from(c.compute_aabb().mins.z));
    }
    hand_bottom > object_top + HAND_CLEAR_OF_OBJECT_M
}

/// Phalanges whose normal force on the object exceeds the contact threshold.
fn touching_phalanges(world: &World, body: &GripperBody, object: &SimObject) -> u32 {
    let physics = world.physics();
    let dt = world.config().timestep_s;
    let threshold = body.config().contact_threshold_n;
    let mut count = 0;
    for &c in body.phalanx_colliders().iter().flatten() {
        let force: f64 = physics
            .narrow_phase
            .contact_pairs_with(c)
            .filter(|pair| {
                object.colliders.contains(&pair.collider1)
                    || object.colliders.contains(&pair.collider2)
            })
            .map(|pair| f64::from(pair.total_impulse_magnitude()) / dt)
            .sum();
        if force > threshold {
            count += 1;
        }
    }
    count
}
