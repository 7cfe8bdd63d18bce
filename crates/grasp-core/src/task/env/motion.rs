//! Motion: an action's target reached by inverse kinematics and a PTP motion, checked along
//! the way without physics while the hand stays clear of the object (swept colliders against
//! the table and the object, the palm sensor), and run in the physics when it comes near.

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::parry::query::{self as pq, Ray};

use super::action::Decoded;
use super::episode::Episode;
use super::info::{Failure, StepInfo, StepOutcome};
use super::Setup;
use crate::arm::JointTrajectory;
use crate::sim::convert::pose_to_rapier;
use crate::sim::grasp::PALM_FACE_Y;
use crate::sim::SimError;
use crate::task::error::TaskError;

/// Spacing of the clearance checks along a motion that needs no physics, s.
const SWEEP_INTERVAL_S: f64 = 0.01;
/// A motion whose swept hand comes nearer than this to the object runs in the physics, m.
const NEAR_OBJECT_M: f64 = 0.005;

/// Outcome of sweeping the open hand along a motion.
enum Sweep {
    /// The whole motion is clear; the hand ends at the motion's end.
    Clear,
    /// The sensor fires at this sample time.
    Trigger(f64),
    /// The hand would hit the table after this (last clear) sample time.
    Table(f64),
    /// The motion passes near the object: run it in the physics.
    NearObject,
}

/// How a motion run in the physics ended.
struct PhysicsMotion {
    /// Physics steps it ran.
    steps: u64,
    /// The palm sensor fired (the motion stops there).
    triggered: bool,
    /// The hand hit the table (the motion stops there).
    hit_table: bool,
}

impl Episode {
    /// Applies a decoded action: the motion, then the grasp when the palm sensor or the agent
    /// triggers it. A physics fault does not fail the step: it truncates the episode.
    pub(super) fn advance(&mut self, setup: &Setup, a: &Decoded) -> Result<StepOutcome, TaskError> {
        match self.act(setup, a) {
            Err(TaskError::Sim(fault @ SimError::Fault { .. })) => Ok(StepOutcome::faulted(&fault)),
            acted => acted,
        }
    }

    fn act(&mut self, setup: &Setup, a: &Decoded) -> Result<StepOutcome, TaskError> {
        let mut info = StepInfo::default();
        // The move reaches its target with this episode's actuation error, inside the
        // workspace as the target is.
        let target = setup.clamp_target(
            self.randomized
                .reached(setup.next_target(&self.target, &a.motion)),
        );
        let solved = setup
            .models
            .arm
            .solve(&setup.tool_pose(&target), &self.q, &setup.solve);
        let Ok(q_end) = solved.map(|s| s.joints) else {
            info.ik_refused = true;
            self.sim_time += setup.config.control_period;
            if a.grasp_now {
                return self.grasp(setup, a.mode, info);
            }
            return Ok(StepOutcome::new(info, false));
        };
        let motion = JointTrajectory::ptp(&setup.models.arm, &self.q, &q_end, &setup.limits)?;
        match self.sweep(setup, &motion)? {
            Sweep::Clear => {
                self.q = q_end;
                self.target = target;
                self.synced = false;
                self.sim_time += motion.duration;
            }
            Sweep::Trigger(t) => {
                self.q = motion.position(t);
                self.target = setup.target_of(&self.q, target[3])?;
                self.synced = false;
                self.sim_time += t;
                return self.grasp(setup, a.mode, info);
            }
            Sweep::Table(t) => {
                self.q = motion.position(t);
                self.target = setup.target_of(&self.q, target[3])?;
                self.synced = false;
                self.sim_time += t;
                info.failure = Failure::Collision;
                return Ok(StepOutcome::new(info, true));
            }
            Sweep::NearObject => {
                let run = self.move_in_physics(setup, &motion)?;
                info.physics_steps += run.steps;
                self.target = if run.triggered || run.hit_table {
                    setup.target_of(&self.q, target[3])?
                } else {
                    target
                };
                let moved =
                    (self.object_pose.translation.vector - self.rest.translation.vector).norm();
                if run.hit_table || moved > setup.config.scene.displacement_limit {
                    info.failure = Failure::Collision;
                    return Ok(StepOutcome::new(info, true));
                }
                if run.triggered {
                    return self.grasp(setup, a.mode, info);
                }
            }
        }
        if a.grasp_now {
            return self.grasp(setup, a.mode, info);
        }
        Ok(StepOutcome::new(info, false))
    }

    /// Checks a motion without physics. See the module docs.
    fn sweep(&self, setup: &Setup, motion: &JointTrajectory) -> Result<Sweep, TaskError> {
        let n = ((motion.duration / SWEEP_INTERVAL_S).ceil() as usize).max(1);
        let mut last_clear = 0.0;
        for k in 1..=n {
            let t = motion.duration * k as f64 / n as f64;
            let palm = setup.palm_pose(&motion.position(t))?;
            let (table_gap, object_gap, sensor) = self.clearance(setup, &palm);
            if table_gap < 0.0 {
                return Ok(Sweep::Table(last_clear));
            }
            if sensor.is_some() {
                return Ok(Sweep::Trigger(t));
            }
            if object_gap < NEAR_OBJECT_M {
                return Ok(Sweep::NearObject);
            }
            last_clear = t;
        }
        Ok(Sweep::Clear)
    }

    /// Runs a motion in the physics, checking the hand every [`SWEEP_INTERVAL_S`].
    fn move_in_physics(
        &mut self,
        setup: &Setup,
        motion: &JointTrajectory,
    ) -> Result<PhysicsMotion, TaskError> {
        self.sync(setup)?;
        let dt = setup.config.physics.timestep_s;
        let n = ((motion.duration / dt).ceil() as usize).max(1);
        let check_every = ((SWEEP_INTERVAL_S / dt).round() as usize).max(1);
        for k in 1..=n {
            let q = motion.position(motion.duration * k as f64 / n as f64);
            self.physics_step(setup, &q)?;
            if k % check_every == 0 || k == n {
                self.read_object(setup)?;
                let palm = setup.palm_pose(&self.q)?;
                let (table_gap, _, sensor) = self.clearance(setup, &palm);
                if table_gap < 0.0 {
                    return Ok(PhysicsMotion {
                        steps: k as u64,
                        triggered: false,
                        hit_table: true,
                    });
                }
                if sensor.is_some() {
                    return Ok(PhysicsMotion {
                        steps: k as u64,
                        triggered: true,
                        hit_table: false,
                    });
                }
            }
        }
        Ok(PhysicsMotion {
            steps: n as u64,
            triggered: false,
            hit_table: false,
        })
    }

    /// The hand at `palm`: its lowest point above the table, its distance to the object
    /// (capped: only computed when the bounding boxes come near), and what the palm sensor
    /// sees.
    fn clearance(&self, setup: &Setup, palm: &Isometry3<f64>) -> (f64, f64, Option<f64>) {
        let top = setup.config.scene.table_top_z as f32;
        let mut table_gap = f32::INFINITY;
        let mut object_gap = f32::INFINITY;
        let object_aabb = self
            .object_shapes
            .iter()
            .map(|(p, s)| s.compute_aabb(p))
            .reduce(|a, b| a.merged(&b));
        for (rel, shape) in &self.hand {
            let hp = pose_to_rapier(&(palm * rel));
            let aabb = shape.compute_aabb(&hp);
            table_gap = table_gap.min(aabb.mins.z - top);
            let near = object_aabb.is_some_and(|o| o.loosened(0.05).intersects(&aabb));
            if near {
                for (op, obj_shape) in &self.object_shapes {
                    if let Ok(d) = pq::distance(&hp, shape.as_ref(), op, obj_shape.as_ref()) {
                        object_gap = object_gap.min(d.distance);
                    }
                }
            }
        }
        let sensor = self.sensor(setup, palm);
        (f64::from(table_gap), f64::from(object_gap), sensor)
    }

    /// Distance the palm proximity sensor reads (ray from the palm face centre along the
    /// approach axis), if the object is within its range.
    pub(super) fn sensor(&self, setup: &Setup, palm: &Isometry3<f64>) -> Option<f64> {
        let origin = palm * Point3::new(0.0, PALM_FACE_Y, 0.0);
        let dir = palm * Vector3::y();
        let ray = Ray::new(
            crate::sim::convert::vector_to_rapier(&origin.coords),
            crate::sim::convert::vector_to_rapier(&dir),
        );
        let range = setup.config.grasp.trigger_distance as f32;
        self.object_shapes
            .iter()
            .filter_map(|(p, s)| s.cast_ray(p, &ray, range, true))
            .reduce(f32::min)
            .map(f64::from)
    }
}
