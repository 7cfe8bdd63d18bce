//! The episode: its simulated scene (world, arm, hand, object), where the arm is commanded,
//! what is known of the object, and the record of what happened so far.

use std::sync::Arc;

use nalgebra::{Isometry3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::parry::shape::SharedShape;
use rapier3d::prelude::{ColliderHandle, Pose};

use super::info::{DrawnWorld, Failure, StepOutcome};
use super::models::SurfacePoints;
use super::record::{write_poses, Recording};
use super::Setup;
use crate::arm::{ArmModel, Joints};
use crate::gripper::{Gripper, GripperCommand, GripperModel, GripperOutputs};
use crate::objects::ObjectModel;
use crate::sim::gripper_body::palm_in_mount;
use crate::sim::{
    ArmMode, GripperBody, GripperBodyConfig, SimArm, SimError, SimObject, Table, World,
};
use crate::task::config::RandomizationConfig;
use crate::task::error::TaskError;
use crate::task::observation::ObjectEstimate;
use crate::task::snapshot::EpisodeSnapshot;

/// The simulated scene of one episode.
pub(super) struct Episode {
    pub(super) world: World,
    pub(super) arm: SimArm,
    pub(super) body: GripperBody,
    pub(super) gripper: Gripper,
    pub(super) object: SimObject,
    pub(super) object_index: usize,
    pub(super) episode_seed: u64,
    pub(super) model: Arc<ObjectModel>,
    pub(super) surface: SurfacePoints,
    /// Commanded (and, in the kinematic arm mode, actual) joints.
    pub(super) q: Joints,
    /// Tool target: x, y, height above the table, yaw.
    pub(super) target: [f64; 4],
    /// Whether the world's arm and hand stand at `q` (false after motions checked without
    /// physics).
    pub(super) synced: bool,
    /// Object pose at rest after the reset.
    pub(super) rest: Isometry3<f64>,
    /// Current object pose and its pieces' colliders (world frame).
    pub(super) object_pose: Isometry3<f64>,
    pub(super) object_shapes: Vec<(Pose, SharedShape)>,
    /// The open hand's colliders in the palm frame.
    pub(super) hand: Vec<(Isometry3<f64>, SharedShape)>,
    pub(super) steps: u32,
    pub(super) sim_time: f64,
    pub(super) estimate: ObjectEstimate,
    /// The perceived object as a convex prism (outline x height), for the closest-point
    /// part of the observation under perception.
    pub(super) perceived: Option<SharedShape>,
    pub(super) perception: &'static str,
    pub(super) recording: Option<Recording>,
    pub(super) done: bool,
    /// The object slot the reset asked for (`None`: drawn by the seed) and every action
    /// applied since, row after row: with `episode_seed` they rebuild the episode exactly
    /// (see [`GraspEnv::snapshot`](super::GraspEnv::snapshot)).
    pub(super) object_request: Option<usize>,
    pub(super) actions: Vec<f32>,
    /// This episode's draws of the domain randomisation.
    pub(super) randomized: Randomized,
}

/// Key of the randomisation stream: the episode seed's bits flipped by it, so the stream is
/// apart from the scene's (which the seed itself starts).
const RANDOMIZATION_STREAM: u64 = 0x5eed_d0a1_2a11_0b15;

/// What the domain randomisation ([`RandomizationConfig`]) drew for one episode, and the
/// stream its per-move errors come from.
pub(super) struct Randomized {
    /// Factors on the object's mass and friction.
    object_mass_scale: f64,
    object_friction_scale: f64,
    /// The pads' friction coefficient in this episode.
    pub(super) pad_friction: f64,
    pad_friction_scale: f64,
    move_error_m: f64,
    move_error_yaw: f64,
    perception_dropout: f64,
    rng: ChaCha8Rng,
}

impl Randomized {
    /// The draws of `config` for the episode of `episode_seed`, the pads' nominal friction
    /// `pad_friction`.
    fn draw(config: &RandomizationConfig, episode_seed: u64, pad_friction: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed ^ RANDOMIZATION_STREAM);
        let mut factor = |r: [f64; 2]| {
            if r[1] > r[0] {
                rng.random_range(r[0]..=r[1])
            } else {
                r[0]
            }
        };
        let object_mass_scale = factor(config.object_mass_scale);
        let object_friction_scale = factor(config.object_friction_scale);
        let pad_friction_scale = factor(config.pad_friction_scale);
        Randomized {
            object_mass_scale,
            object_friction_scale,
            pad_friction: pad_friction * pad_friction_scale,
            pad_friction_scale,
            move_error_m: config.move_error_m,
            move_error_yaw: config.move_error_yaw_deg.to_radians(),
            perception_dropout: config.perception_dropout,
            rng,
        }
    }

    /// The factors drawn, as a step reports them.
    pub(super) fn drawn(&self) -> DrawnWorld {
        DrawnWorld {
            object_mass_scale: self.object_mass_scale,
            object_friction_scale: self.object_friction_scale,
            pad_friction_scale: self.pad_friction_scale,
        }
    }

    /// `model` with this episode's mass and friction (the shared model itself when both
    /// factors are 1).
    fn object(&self, model: Arc<ObjectModel>) -> Arc<ObjectModel> {
        if self.object_mass_scale == 1.0 && self.object_friction_scale == 1.0 {
            return model;
        }
        let mut m = (*model).clone();
        m.mass_properties = m.mass_properties.scaled(self.object_mass_scale);
        m.material.friction *= self.object_friction_scale;
        m.material.density *= self.object_mass_scale;
        Arc::new(m)
    }

    /// Whether the picture about to be taken is lost (one draw per picture; never without a
    /// dropout probability configured).
    pub(super) fn picture_lost(&mut self) -> bool {
        self.perception_dropout > 0.0 && self.rng.random_bool(self.perception_dropout)
    }

    /// Where a move to `target` (x, y, height, yaw) ends: the target with this move's error
    /// (Gaussian, one draw per move; the target itself without errors configured).
    pub(super) fn reached(&mut self, target: [f64; 4]) -> [f64; 4] {
        if self.move_error_m == 0.0 && self.move_error_yaw == 0.0 {
            return target;
        }
        let mut gauss = |sigma: f64| -> f64 {
            // Box-Muller: two uniforms, one normal draw (the pair's second is not kept, so
            // each move draws the same number of values).
            let u1: f64 = self.rng.random_range(f64::EPSILON..1.0);
            let u2: f64 = self.rng.random_range(0.0..1.0);
            sigma * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let (m, y) = (self.move_error_m, self.move_error_yaw);
        [
            target[0] + gauss(m),
            target[1] + gauss(m),
            target[2] + gauss(m),
            target[3] + gauss(y),
        ]
    }
}

impl Episode {
    /// Builds the scene of `episode_seed`: the object of slot `object` (or the one the seed
    /// draws) at a random pose on the table, the arm at a jittered home pose above it, the
    /// hand open. Returns the episode and the table's collider.
    pub(super) fn new(
        setup: &Setup,
        episode_seed: u64,
        object: Option<usize>,
    ) -> Result<(Self, ColliderHandle), TaskError> {
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed);
        let cfg = &setup.config;
        let s = &cfg.scene;
        let uniform = |rng: &mut ChaCha8Rng, r: [f64; 2]| {
            if r[1] > r[0] {
                rng.random_range(r[0]..=r[1])
            } else {
                r[0]
            }
        };
        // Drawn even when forced, so the rest of the episode's randomness does not depend on
        // how the object was chosen.
        let drawn = rng.random_range(0..setup.models.slots());
        let object_request = object;
        let object_index = object.unwrap_or(drawn);
        let (model, surface) = setup.models.model(object_index, &mut rng)?;
        let randomized =
            Randomized::draw(&cfg.randomization, episode_seed, cfg.gripper.pad_friction);
        let model = randomized.object(model);
        let (ox, oy) = (uniform(&mut rng, s.object_x), uniform(&mut rng, s.object_y));
        let oyaw = uniform(&mut rng, s.object_yaw_deg).to_radians();
        let jitter = [-s.home_jitter, s.home_jitter];
        let home = [
            (s.home[0] + uniform(&mut rng, jitter)).clamp(s.workspace_x[0], s.workspace_x[1]),
            (s.home[1] + uniform(&mut rng, jitter)).clamp(s.workspace_y[0], s.workspace_y[1]),
            s.home[2],
            0.0,
        ];
        let rest = Isometry3::from_parts(
            nalgebra::Translation3::new(ox, oy, s.table_top_z),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), oyaw),
        );
        let q = setup
            .models
            .arm
            .solve(
                &setup.tool_pose(&home),
                &ArmModel::WORKING_POSTURE,
                &setup.solve,
            )?
            .joints;
        let mut world = World::new(&cfg.physics)?;
        let table = Table::add(&mut world, [0.6, 0.0], [1.2, 1.2, 0.05], s.table_top_z)?;
        let object = SimObject::add(&mut world, &model, &rest)?;
        let arm = SimArm::build(&mut world, ArmMode::Kinematic, &Isometry3::identity(), &q)?;
        let pads = GripperBodyConfig {
            pad_friction: randomized.pad_friction,
            ..cfg.gripper.clone()
        };
        let body = GripperBody::build_on_arm(&mut world, &arm, &palm_in_mount(), &pads)?;
        let hand = body.colliders_in_palm(&world)?;
        let object_shapes = object_colliders(&world, &object)?;
        let mut gripper = Gripper::activated(GripperModel::default(), cfg.grasp.mode);
        gripper.command(&GripperCommand::go(cfg.grasp.mode, 0, 255, cfg.grasp.force));
        let episode = Episode {
            world,
            arm,
            body,
            gripper,
            object,
            object_index,
            episode_seed,
            model,
            surface,
            q,
            target: home,
            synced: true,
            rest,
            object_pose: rest,
            object_shapes,
            hand,
            steps: 0,
            sim_time: 0.0,
            estimate: ObjectEstimate::default(),
            perceived: None,
            perception: "ground_truth",
            recording: None,
            done: false,
            object_request,
            actions: Vec::new(),
            randomized,
        };
        Ok((episode, table.collider))
    }

    /// What rebuilds the episode: its seed, the object asked for and the actions so far.
    pub(super) fn snapshot(&self) -> EpisodeSnapshot {
        EpisodeSnapshot {
            episode_seed: self.episode_seed,
            object: self.object_request,
            actions: self.actions.clone(),
            steps: self.steps,
            done: self.done,
        }
    }

    /// Books a step that has run: its action, the step count, the episode's identity and
    /// time in the info, the step limit; the episode is done when the step ended it.
    pub(super) fn book_step(
        &mut self,
        setup: &Setup,
        action: Option<&[f32]>,
        outcome: &mut StepOutcome,
    ) {
        self.steps += 1;
        if let Some(action) = action {
            self.actions.extend_from_slice(action);
        }
        let info = &mut outcome.info;
        info.object = self.object_index as u32;
        info.episode_seed = self.episode_seed;
        info.drawn = self.randomized.drawn();
        info.steps = self.steps;
        info.sim_time = self.sim_time;
        if !outcome.ended() && self.steps >= setup.config.max_steps {
            outcome.truncated = true;
            outcome.info.failure = if outcome.info.ik_refused {
                Failure::IkInfeasible
            } else {
                Failure::Timeout
            };
        }
        self.done = outcome.ended();
    }

    /// Places the world's arm and hand at the episode's joints.
    pub(super) fn sync(&mut self, setup: &Setup) -> Result<(), TaskError> {
        if !self.synced {
            self.arm.reset(&mut self.world, &self.q)?;
            let palm = setup.palm_pose(&self.q)?;
            self.body.teleport(&mut self.world, &palm)?;
            self.synced = true;
        }
        Ok(())
    }

    /// One physics step with the arm commanded to `q` and the hand's controller stepped.
    pub(super) fn physics_step(
        &mut self,
        setup: &Setup,
        q: &Joints,
    ) -> Result<GripperOutputs, TaskError> {
        if let Some(progress) = &setup.cancel {
            progress.check()?;
        }
        self.arm.command(&mut self.world, q, &[0.0; 7])?;
        let (out, _) = self.body.control(&mut self.world, &mut self.gripper)?;
        self.world.step()?;
        self.q = *q;
        self.sim_time += setup.config.physics.timestep_s;
        if let Some(rec) = self.recording.as_mut() {
            rec.physics_count += 1;
            if rec.physics_count.is_multiple_of(rec.physics_stride) {
                let poses = rec.world_poses(&self.world);
                write_poses(&mut rec.recorder, self.sim_time, &poses)?;
            }
        }
        Ok(out)
    }

    /// Reads the object's pose and colliders back from the world and refreshes the estimate.
    pub(super) fn read_object(&mut self, setup: &Setup) -> Result<(), TaskError> {
        self.object_pose = self.object.pose(&self.world)?;
        self.object_shapes = object_colliders(&self.world, &self.object)?;
        self.refresh_estimate(setup);
        Ok(())
    }
}

/// The object's colliders, world frame.
fn object_colliders(
    world: &World,
    object: &SimObject,
) -> Result<Vec<(Pose, SharedShape)>, TaskError> {
    object
        .colliders
        .iter()
        .map(|h| {
            let c = world
                .physics()
                .colliders
                .get(*h)
                .ok_or_else(|| SimError::UnknownHandle {
                    what: "object collider".into(),
                })?;
            Ok((*c.position(), c.shared_shape().clone()))
        })
        .collect()
}
