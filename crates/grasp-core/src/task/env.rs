//! One grasping environment: reset, step, observation, reward, termination.
//!
//! # Episode
//!
//! 1. **Reset**: a random object of the configured set at a random position and yaw on the
//!    table, the arm (kinematic mode) at a jittered home pose above it, the hand open.
//! 2. **Approach**: every agent step moves the tool point by IK ([`ArmModel::solve`]) and a
//!    PTP motion of at least `control_period` (longer when the joint speed limits need it).
//!    Motions that stay clear of the object are checked along the way without stepping the
//!    physics (the object rests and nothing touches it: the physics would change nothing): the
//!    open hand's colliders are swept over the motion every 10 ms against the table (a hit
//!    stops the arm before it and ends the episode as a collision) and the object. A motion
//!    that comes within 5 mm of the object runs in the physics instead, so a struck object
//!    really moves; displaced beyond `scene.displacement_limit`, it ends the episode.
//! 3. **Trigger**: the palm proximity sensor (a ray from the palm centre along the approach
//!    axis) sees the object within `grasp.trigger_distance`; the motion stops there. With
//!    `action.grasp_now`, the agent's fifth action triggers instead.
//! 4. **Grasp** (physics): the routine of the `hold` validation on the arm: the fingers close
//!    (state machine, force-based contacts) while the hand follows them down to keep the
//!    fingertips just above the table and the palm clear of the object's top; squeeze; lift
//!    `grasp.lift_travel` at `grasp.lift_speed`; hold `grasp.hold_time`. Success by lift
//!    (default) or by contacts (the thesis). The episode ends either way. A lift that leaves
//!    the object behind (below the success height, untouched, the whole hand above it) ends
//!    the routine there: nothing can lift the object any more, so the rest of the lift and the
//!    hold would only confirm the failure (a closed hand rising empty skips about 1,700
//!    physics steps).

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rapier3d::parry::bounding_volume::BoundingVolume;
use rapier3d::parry::query::{self as pq, Ray};
use rapier3d::parry::shape::SharedShape;
use rapier3d::prelude::Pose;
use serde::Serialize;

use super::config::{
    ActionKind, DistanceKernel, ObjectSource, QualityMeasure, SuccessCriterion, TaskConfig,
    VisionRefresh,
};
use super::error::TaskError;
use super::observation::{write_observation, ObjectEstimate};
use super::outline::{outline, surface_points};
use super::quality::{centroid_score, ferrari_canny_l1, GraspContact};
use super::record::{write_poses, Owner, Recording, Tracked};
use super::snapshot::{EnvSnapshot, EpisodeSnapshot};
use crate::arm::{
    tool_down_pose, ArmModel, JointTrajectory, Joints, SolveOptions, TrajectoryLimits,
};
use crate::camera::{CameraConfig, DepthCamera, DepthNoise, Threads};
use crate::gripper::{GripMode, Gripper, GripperCommand, GripperModel, MotionStatus};
use crate::log::{EpisodeHeader, EpisodeRecorder, GripperStatusMsg, JointState, RewardMsg};
use crate::objects::heldout::{heldout_mesh, random_heldout_object, PROCEDURAL_HELDOUT_NAME};
use crate::objects::procedural::{random_object, PROCEDURAL_NAME};
use crate::objects::ObjectModel;
use crate::perception::{perceive, Perception, PerceptionConfig};
use crate::sim::convert::{pose_from_rapier, pose_to_rapier, vector_from_rapier};
use crate::sim::gripper_body::palm_in_mount;
use crate::sim::hold::{finger_depth, palm_height_following, PALM_FACE_Y};
use crate::sim::world::groups;
use crate::sim::{ArmMode, GripperBody, SimArm, SimError, SimObject, Table, World};
use rapier3d::prelude::ColliderHandle;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Spacing of the clearance checks along a motion that needs no physics, s.
const SWEEP_INTERVAL_S: f64 = 0.01;
/// A motion whose swept hand comes nearer than this to the object runs in the physics, m.
const NEAR_OBJECT_M: f64 = 0.005;
/// Largest tool speed of the grasp routine's descent while the fingers close, m/s.
const DESCENT_SPEED: f64 = 0.15;
/// Largest joint change of one physics step of the grasp routine, rad (0.02 rad in 2 ms is
/// 10 rad/s, above every iiwa joint's speed limit).
const MAX_TRACK_STEP: f64 = 0.02;
/// The tool point in the palm frame, along the approach axis, m (see `gripper_body`).
const TOOL_IN_PALM_Y: f64 = 0.095;

/// Why an episode ended without success.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// Not ended, or ended in success.
    #[default]
    None,
    /// The grasp closed on nothing or did not lift the object.
    Missed,
    /// The hand hit the table or struck the object away.
    Collision,
    /// The object was lifted but did not stay in the hand.
    Slipped,
    /// The step limit was reached.
    Timeout,
    /// The step limit was reached while the last target was out of the arm's reach.
    IkInfeasible,
    /// The physics faulted (non-finite state, explosion, engine panic).
    SimFault,
}

impl Failure {
    /// All reasons, in their numeric code order.
    pub const ALL: [Failure; 7] = [
        Failure::None,
        Failure::Missed,
        Failure::Collision,
        Failure::Slipped,
        Failure::Timeout,
        Failure::IkInfeasible,
        Failure::SimFault,
    ];

    /// The snake-case name.
    pub fn name(self) -> &'static str {
        match self {
            Failure::None => "none",
            Failure::Missed => "missed",
            Failure::Collision => "collision",
            Failure::Slipped => "slipped",
            Failure::Timeout => "timeout",
            Failure::IkInfeasible => "ik_infeasible",
            Failure::SimFault => "sim_fault",
        }
    }

    /// Numeric code (index in [`Failure::ALL`]).
    pub fn code(self) -> u8 {
        Failure::ALL.iter().position(|f| *f == self).unwrap_or(0) as u8
    }
}

/// The reward of one step, term by term (already weighted) and in total.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct RewardTerms {
    /// w_d r_d.
    pub distance: f64,
    /// w_t r_t.
    pub time: f64,
    /// w_c r_c.
    pub collision: f64,
    /// Success reward r_s.
    pub success: f64,
    /// w_q r_s r_q.
    pub quality: f64,
    /// Their sum.
    pub total: f64,
}

/// What one step reports besides the observation.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct StepInfo {
    /// The grasp succeeded (by the configured criterion).
    pub success: bool,
    /// A grasp was attempted in this step.
    pub grasp_attempted: bool,
    /// Algorithm 6 score of the grasp (0 without a grasp).
    pub quality: f64,
    /// Ferrari-Canny epsilon (L1) of the grasp (0 without a grasp or without force closure).
    pub epsilon: f64,
    /// Phalanges touching the object after the close.
    pub contacts: u32,
    /// Why the episode ended without success.
    pub failure: Failure,
    /// Index of the object in the task's object list.
    pub object: u32,
    /// Seed of the episode ([`GraspEnv::start_episode`] replays it).
    pub episode_seed: u64,
    /// The action's target was refused (out of reach or outside the joint limits); the arm
    /// held its pose.
    pub ik_refused: bool,
    /// Rise of the object's centre of mass at the end of the grasp routine, m: after the
    /// hold, or when a failed lift ended the routine early (the hand clear above the object).
    pub lifted: f64,
    /// Simulated time of the episode so far, s.
    pub sim_time: f64,
    /// Agent steps of the episode so far.
    pub steps: u32,
    /// Physics steps this step ran.
    pub physics_steps: u64,
    /// The reward by term.
    pub reward: RewardTerms,
    /// The physics fault that truncated the episode, if any.
    pub fault: Option<String>,
    /// Perception status of the observation: `ok`, `ground_truth`, or why the last frame
    /// could not be trusted (`nothing_in_view`, `cut_by_border`, `touching_gripper_shadow`,
    /// `multiple_objects`, `objects_touching`; the last clean estimate is then kept).
    pub perception: &'static str,
}

/// Result of one step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepOutcome {
    /// Total reward.
    pub reward: f64,
    /// The episode ended (success, collision, grasp attempted, fault).
    pub terminated: bool,
    /// The step limit was reached.
    pub truncated: bool,
    /// Details.
    pub info: StepInfo,
}

/// Surface points of an object (object frame), shared.
type SurfacePoints = Arc<Vec<Point3<f64>>>;

/// Models shared by every environment of a batch: the arm, the built-in objects and their
/// outlines, and whether procedural objects are drawn too.
#[derive(Debug)]
pub struct TaskModels {
    /// The iiwa 14 with the default tool (the tool point between the open fingers).
    pub arm: ArmModel,
    /// The built-in objects of the set, in the configuration's order.
    pub objects: Vec<Arc<ObjectModel>>,
    surface: Vec<Arc<Vec<Point3<f64>>>>,
    /// The random families of the set (`"procedural"`, `"procedural_heldout"`), in the
    /// configuration's order, each one slot after the fixed objects: every episode of such a
    /// slot draws a fresh object.
    pub families: Vec<RandomFamily>,
}

/// A family whose every episode draws a fresh random object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RandomFamily {
    /// The training family ([`crate::objects::procedural`]).
    Training,
    /// The disjoint held-out family ([`crate::objects::heldout`]).
    HeldOut,
}

impl RandomFamily {
    /// The family's name in object lists.
    pub fn name(self) -> &'static str {
        match self {
            RandomFamily::Training => PROCEDURAL_NAME,
            RandomFamily::HeldOut => PROCEDURAL_HELDOUT_NAME,
        }
    }

    fn from_name(name: &str) -> Option<Self> {
        [RandomFamily::Training, RandomFamily::HeldOut]
            .into_iter()
            .find(|f| f.name() == name)
    }

    fn draw<R: rand::Rng>(self, rng: &mut R) -> Result<ObjectModel, TaskError> {
        Ok(match self {
            RandomFamily::Training => random_object(rng)?,
            RandomFamily::HeldOut => random_heldout_object(rng)?,
        })
    }
}

impl TaskModels {
    /// Builds the configured objects (all 24 built-ins when the list is empty): built-ins,
    /// held-out meshes (decomposed through the on-disk cache) and random families.
    pub fn load(config: &TaskConfig) -> Result<Self, TaskError> {
        let mut objects = Vec::new();
        for spec in crate::objects::builtin_objects() {
            if config.objects.is_empty() || config.objects.contains(&spec.name) {
                objects.push(Arc::new(spec.build(None)?));
            }
        }
        for name in &config.objects {
            if let Some(mesh) = heldout_mesh(name) {
                objects.push(Arc::new(mesh?));
            }
        }
        if !config.objects.is_empty() {
            // Keep the configuration's order: object indices in infos refer to it.
            objects.sort_by_key(|m| config.objects.iter().position(|n| *n == m.name));
        }
        let surface = objects
            .iter()
            .map(|m| Arc::new(surface_points(m)))
            .collect();
        Ok(TaskModels {
            arm: ArmModel::iiwa14(),
            objects,
            surface,
            families: config
                .objects
                .iter()
                .filter_map(|n| RandomFamily::from_name(n))
                .collect(),
        })
    }

    /// Number of object slots (fixed objects, plus one per random family).
    pub fn slots(&self) -> usize {
        self.objects.len() + self.families.len()
    }

    /// Object names by slot index (a random family by its name).
    pub fn object_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.objects.iter().map(|o| o.name.clone()).collect();
        names.extend(self.families.iter().map(|f| f.name().to_string()));
        names
    }

    /// The model of slot `index` (a fresh random one for a family's slot).
    fn model<R: rand::Rng>(
        &self,
        index: usize,
        rng: &mut R,
    ) -> Result<(Arc<ObjectModel>, SurfacePoints), TaskError> {
        if let (Some(m), Some(s)) = (self.objects.get(index), self.surface.get(index)) {
            return Ok((m.clone(), s.clone()));
        }
        let family = self
            .families
            .get(index.saturating_sub(self.objects.len()))
            .copied()
            .ok_or_else(|| {
                TaskError::invalid("object", index, format!("an index below {}", self.slots()))
            })?;
        let m = family.draw(rng)?;
        let s = surface_points(&m);
        Ok((Arc::new(m), Arc::new(s)))
    }
}

/// The simulated scene of one episode.
struct Episode {
    world: World,
    arm: SimArm,
    body: GripperBody,
    gripper: Gripper,
    object: SimObject,
    object_index: usize,
    episode_seed: u64,
    model: Arc<ObjectModel>,
    surface: Arc<Vec<Point3<f64>>>,
    /// Commanded (and, in the kinematic arm mode, actual) joints.
    q: Joints,
    /// Tool target: x, y, height above the table, yaw.
    target: [f64; 4],
    /// Whether the world's arm and hand stand at `q` (false after motions checked without
    /// physics).
    synced: bool,
    /// Object pose at rest after the reset.
    rest: Isometry3<f64>,
    /// Current object pose and its pieces' colliders (world frame).
    object_pose: Isometry3<f64>,
    object_shapes: Vec<(Pose, SharedShape)>,
    /// The open hand's colliders in the palm frame.
    hand: Vec<(Isometry3<f64>, SharedShape)>,
    steps: u32,
    sim_time: f64,
    estimate: ObjectEstimate,
    /// The perceived object as a convex prism (outline x height), for the closest-point
    /// part of the observation under perception.
    perceived: Option<SharedShape>,
    perception: &'static str,
    recording: Option<Recording>,
    done: bool,
    /// The object slot the reset asked for (`None`: drawn by the seed) and every action
    /// applied since, row after row: with `episode_seed` they rebuild the episode exactly
    /// (see [`GraspEnv::snapshot`]).
    object_request: Option<usize>,
    actions: Vec<f32>,
}

/// Where and how often episodes are recorded.
struct RecordSettings {
    dir: PathBuf,
    every: u64,
    env: usize,
    episodes: u64,
}

/// One grasping environment.
pub struct GraspEnv {
    config: Arc<TaskConfig>,
    models: Arc<TaskModels>,
    rng: ChaCha8Rng,
    episode: Option<Episode>,
    vision: Option<VisionRig>,
    vision_error: Option<String>,
    record: Option<RecordSettings>,
    solve: SolveOptions,
    /// Options of the per-physics-step solves of the grasp routine: the nearest feasible arm
    /// angle, so that consecutive 2 ms targets never jump in the null space.
    track: SolveOptions,
    limits: TrajectoryLimits,
}

/// The task's cameras: one that sees only the table and the object (the picture of an
/// episode's start, arm parked out of view) and one that sees everything (per-step vision).
pub(super) struct VisionRig {
    parked: DepthCamera,
    live: DepthCamera,
    perception: PerceptionConfig,
}

impl VisionRig {
    pub(super) fn new(config: &TaskConfig) -> Result<Self, TaskError> {
        let top = config.scene.table_top_z;
        let mut base = CameraConfig::top_down([0.6, 0.0], top);
        if let Some(seed) = config.observation.camera_noise_seed {
            base.noise = DepthNoise::kinect_like(seed);
        }
        let mut parked = base.clone();
        parked.visible = groups::TABLE.memberships | groups::OBJECT.memberships;
        let perception = PerceptionConfig {
            table_top_z: top,
            points: config.observation.perimeter_points,
            ..PerceptionConfig::default()
        };
        perception
            .validate()
            .map_err(|e| TaskError::Config(e.to_string()))?;
        let cam =
            |c: CameraConfig| DepthCamera::new(c).map_err(|e| TaskError::Config(e.to_string()));
        Ok(VisionRig {
            parked: cam(parked)?,
            live: cam(base)?,
            perception,
        })
    }
}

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

impl GraspEnv {
    /// An environment with its own random stream `seed`; call [`GraspEnv::reset`] before
    /// stepping.
    pub fn new(config: Arc<TaskConfig>, models: Arc<TaskModels>, seed: u64) -> Self {
        let limits = TrajectoryLimits {
            speed_scale: config.speed_scale,
            max_acceleration: None,
            min_duration: config.control_period,
        };
        // `TaskConfig::validate` builds the rig once, so a validated configuration always gets
        // one; for an unvalidated one the failure is kept and every reset reports it (never a
        // silent fall-back to the ground truth).
        let (vision, vision_error) = if config.observation.object_source == ObjectSource::Perception
        {
            match VisionRig::new(&config) {
                Ok(rig) => (Some(rig), None),
                Err(e) => (None, Some(e.to_string())),
            }
        } else {
            (None, None)
        };
        GraspEnv {
            config,
            models,
            rng: ChaCha8Rng::seed_from_u64(seed),
            episode: None,
            vision,
            vision_error,
            record: None,
            solve: SolveOptions::default(),
            track: SolveOptions {
                policy: crate::arm::PsiPolicy::NearestFeasible,
                allow_cs_switch: false,
                ..SolveOptions::default()
            },
            limits,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TaskConfig {
        &self.config
    }

    /// Starts a new episode (re-seeding the random stream first when `seed` is given) and
    /// writes the first observation into `obs`.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [f32]) -> Result<StepInfo, TaskError> {
        self.reset_with(seed, None, obs)
    }

    /// [`GraspEnv::reset`] with the object chosen by index (`None`: at random) - for
    /// evaluations that run every object the same number of times.
    pub fn reset_with(
        &mut self,
        seed: Option<u64>,
        object: Option<usize>,
        obs: &mut [f32],
    ) -> Result<StepInfo, TaskError> {
        if let Some(i) = object {
            if i >= self.models.slots() {
                return Err(TaskError::invalid(
                    "object",
                    i,
                    format!("an index below {}", self.models.slots()),
                ));
            }
        }
        if let Some(reason) = &self.vision_error {
            return Err(TaskError::Config(format!(
                "observation.object_source = \"perception\" but the camera could not be built: {reason}"
            )));
        }
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        // Every episode draws from its own stream, so one seed replays it alone.
        let episode_seed: u64 = self.rng.random();
        self.start_episode(episode_seed, object, obs)
    }

    /// Starts the episode of `episode_seed` (what [`StepInfo::episode_seed`] reports and an
    /// episode log records), with the object slot `object` or the one the seed draws.
    pub fn start_episode(
        &mut self,
        episode_seed: u64,
        object: Option<usize>,
        obs: &mut [f32],
    ) -> Result<StepInfo, TaskError> {
        if let Some(i) = object {
            if i >= self.models.slots() {
                return Err(TaskError::invalid(
                    "object",
                    i,
                    format!("an index below {}", self.models.slots()),
                ));
            }
        }
        let mut rng = ChaCha8Rng::seed_from_u64(episode_seed);
        self.episode = None;
        let cfg = self.config.clone();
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
        let drawn = rng.random_range(0..self.models.slots());
        let object_request = object;
        let object_index = object.unwrap_or(drawn);
        let (model, surface) = self.models.model(object_index, &mut rng)?;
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
        let q = self
            .models
            .arm
            .solve(
                &self.tool_pose(&home),
                &ArmModel::WORKING_POSTURE,
                &self.solve,
            )?
            .joints;
        let mut world = World::new(&cfg.physics)?;
        let table = Table::add(&mut world, [0.6, 0.0], [1.2, 1.2, 0.05], s.table_top_z)?;
        let object = SimObject::add(&mut world, &model, &rest)?;
        let arm = SimArm::build(&mut world, ArmMode::Kinematic, &Isometry3::identity(), &q)?;
        let body = GripperBody::build_on_arm(&mut world, &arm, &palm_in_mount(), &cfg.gripper)?;
        let hand = body.colliders_in_palm(&world)?;
        let object_shapes = object_colliders(&world, &object)?;
        let mut gripper = Gripper::activated(GripperModel::default(), cfg.grasp.mode);
        gripper.command(&GripperCommand::go(cfg.grasp.mode, 0, 255, cfg.grasp.force));
        let mut episode = Episode {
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
        };
        if let Some(rig) = self.vision.as_mut() {
            let base = self.config.observation.camera_noise_seed.unwrap_or(0);
            rig.parked.reseed(base.wrapping_add(episode_seed));
            rig.live
                .reseed(base.wrapping_add(episode_seed).wrapping_add(1));
        }
        self.refresh_estimate(&mut episode);
        self.look(&mut episode, true)?;
        let info = StepInfo {
            object: object_index as u32,
            episode_seed,
            perception: episode.perception,
            ..StepInfo::default()
        };
        self.write_obs(&episode, obs)?;
        self.start_recording(&mut episode, table.collider, obs)?;
        self.episode = Some(episode);
        Ok(info)
    }

    /// What rebuilds this environment exactly: its random stream and the episode in flight
    /// (seed, object, actions so far). See [`super::snapshot`].
    pub fn snapshot(&self) -> EnvSnapshot {
        EnvSnapshot {
            rng_seed: self.rng.get_seed(),
            rng_stream: self.rng.get_stream(),
            rng_word_pos: self.rng.get_word_pos().to_string(),
            episode: self.episode.as_ref().map(|e| EpisodeSnapshot {
                episode_seed: e.episode_seed,
                object: e.object_request,
                actions: e.actions.clone(),
                steps: e.steps,
                done: e.done,
            }),
            recorded_episodes: self.record.as_ref().map_or(0, |r| r.episodes),
        }
    }

    /// Rebuilds the state `snapshot` describes by re-running its episode from the seed with
    /// the same actions, and writes the episode's current observation into `obs`. `env`
    /// names this environment in errors. The re-run is not recorded to MCAP (its episode
    /// was being recorded, if at all, by the run that wrote the snapshot).
    pub fn restore(
        &mut self,
        snapshot: &EnvSnapshot,
        env: usize,
        obs: &mut [f32],
    ) -> Result<(), TaskError> {
        let word_pos: u128 = snapshot.rng_word_pos.parse().map_err(|_| {
            TaskError::invalid(
                format!("envs[{env}].rng_word_pos"),
                &snapshot.rng_word_pos,
                "a decimal u128",
            )
        })?;
        let record = self.record.take();
        let replayed = match &snapshot.episode {
            Some(episode) => self.replay_episode(episode, env, obs),
            None => {
                self.episode = None;
                Ok(())
            }
        };
        self.record = record;
        if let Some(r) = self.record.as_mut() {
            r.episodes = snapshot.recorded_episodes;
        }
        if let Err(err) = replayed {
            // Half a re-run is no state to continue from.
            self.episode = None;
            return Err(err);
        }
        let mut rng = ChaCha8Rng::from_seed(snapshot.rng_seed);
        rng.set_stream(snapshot.rng_stream);
        rng.set_word_pos(word_pos);
        self.rng = rng;
        Ok(())
    }

    fn replay_episode(
        &mut self,
        episode: &EpisodeSnapshot,
        env: usize,
        obs: &mut [f32],
    ) -> Result<(), TaskError> {
        let dim = self.config.action_dim();
        let rows = episode.actions.len() / dim.max(1);
        if episode.actions.len() != rows * dim || rows != episode.steps as usize {
            return Err(TaskError::invalid(
                format!("envs[{env}].episode.actions"),
                format!(
                    "{} values for {} steps",
                    episode.actions.len(),
                    episode.steps
                ),
                format!("steps x action_dim = {} x {dim} values", episode.steps),
            ));
        }
        self.start_episode(episode.episode_seed, episode.object, obs)?;
        for (k, action) in episode.actions.chunks(dim).enumerate() {
            let outcome = self.step(action, env, obs)?;
            let ended = outcome.terminated || outcome.truncated;
            if ended && k + 1 < rows {
                return Err(TaskError::Snapshot(format!(
                    "env {env}: the episode of seed {} ended at step {} of the {rows} recorded \
                     (a different build, configuration or object set?)",
                    episode.episode_seed,
                    k + 1
                )));
            }
        }
        let done = self.episode.as_ref().is_some_and(|e| e.done);
        if done != episode.done {
            return Err(TaskError::Snapshot(format!(
                "env {env}: the episode of seed {} {} after {rows} steps, the snapshot says \
                 it {}",
                episode.episode_seed,
                if done { "ended" } else { "goes on" },
                if episode.done { "ended" } else { "went on" }
            )));
        }
        Ok(())
    }

    /// Records every `every`-th episode of this environment (index `env` in the file names)
    /// to `dir` as MCAP; `None` stops recording.
    pub fn record_episodes(&mut self, dir: Option<PathBuf>, every: u64, env: usize) {
        self.record = dir.map(|dir| RecordSettings {
            dir,
            every: every.max(1),
            env,
            episodes: 0,
        });
    }

    fn start_recording(
        &mut self,
        e: &mut Episode,
        table: ColliderHandle,
        obs: &[f32],
    ) -> Result<(), TaskError> {
        let Some(settings) = self.record.as_mut() else {
            return Ok(());
        };
        let n = settings.episodes;
        settings.episodes += 1;
        if n % settings.every != 0 {
            return Ok(());
        }
        let path = settings
            .dir
            .join(format!("env{:03}_episode{n:06}.mcap", settings.env));
        let mut recorder = EpisodeRecorder::create(&path)?;
        let config_json = serde_json::to_string(&*self.config)
            .map_err(|err| TaskError::Config(err.to_string()))?;
        recorder.episode_header(&EpisodeHeader::new(
            e.episode_seed,
            config_json,
            e.object_index.to_string(),
        ))?;
        recorder.metadata(
            "trigrasp.object",
            BTreeMap::from([("name".to_string(), e.model.name.clone())]),
        )?;
        let physics = e.world.physics();
        let mut tracked = Vec::new();
        let rel_of = |h: ColliderHandle| {
            physics
                .colliders
                .get(h)
                .and_then(|c| c.position_wrt_parent().copied())
                .map(|p| pose_from_rapier(&p))
                .unwrap_or_else(Isometry3::identity)
        };
        if let Some(c) = physics.colliders.get(table) {
            tracked.push(Tracked {
                name: "table".into(),
                collider: table,
                owner: Owner::Fixed(pose_from_rapier(c.position())),
                rel: Isometry3::identity(),
            });
        }
        for (k, &h) in e.object.colliders.iter().enumerate() {
            tracked.push(Tracked {
                name: format!("object/{k}"),
                collider: h,
                owner: Owner::Object,
                rel: rel_of(h),
            });
        }
        let hand = std::iter::once(e.body.palm_collider())
            .chain(e.body.phalanx_colliders().iter().flatten().copied());
        for (k, h) in hand.enumerate() {
            tracked.push(Tracked {
                name: format!("hand/{k}"),
                collider: h,
                owner: Owner::Hand(k),
                rel: Isometry3::identity(),
            });
        }
        for (i, &body) in e.arm.link_bodies().iter().enumerate() {
            if let Some(b) = physics.bodies.get(body) {
                for (j, &h) in b.colliders().iter().enumerate() {
                    tracked.push(Tracked {
                        name: format!("arm/link{i}/{j}"),
                        collider: h,
                        owner: Owner::ArmLink(i),
                        rel: rel_of(h),
                    });
                }
            }
        }
        let recording = Recording {
            recorder,
            tracked,
            physics_stride: 5,
            physics_count: 0,
        };
        e.recording = Some(recording);
        self.record_step(e, None, obs, None)?;
        Ok(())
    }

    /// Writes the state after a step (or the reset, without action and reward).
    fn record_step(
        &self,
        e: &mut Episode,
        action: Option<&[f32]>,
        obs: &[f32],
        info: Option<&StepInfo>,
    ) -> Result<(), TaskError> {
        let poses = self.current_poses(e)?;
        let Some(rec) = e.recording.as_mut() else {
            return Ok(());
        };
        let t = e.sim_time;
        let geometry = rec.geometry(&e.world);
        rec.recorder.scene(t, &geometry)?;
        write_poses(&mut rec.recorder, t, &poses)?;
        if let Some(a) = action {
            let values: Vec<f64> = a.iter().map(|v| f64::from(*v)).collect();
            rec.recorder.action(t, &values)?;
        }
        let values: Vec<f64> = obs.iter().map(|v| f64::from(*v)).collect();
        rec.recorder.observation(t, &values)?;
        rec.recorder.message(
            crate::log::TOPIC_JOINTS,
            t,
            &JointState {
                names: (1..=7).map(|i| format!("iiwa_joint_{i}")).collect(),
                position: e.q.to_vec(),
                velocity: vec![0.0; 7],
            },
        )?;
        rec.recorder.message(
            crate::log::TOPIC_GRIPPER,
            t,
            &GripperStatusMsg::new(&e.gripper.status(), Vec::new()),
        )?;
        if let Some(info) = info {
            let r = &info.reward;
            rec.recorder.message(
                crate::log::TOPIC_REWARD,
                t,
                &RewardMsg {
                    total: r.total,
                    terms: BTreeMap::from([
                        ("distance".to_string(), r.distance),
                        ("time".to_string(), r.time),
                        ("collision".to_string(), r.collision),
                        ("success".to_string(), r.success),
                        ("quality".to_string(), r.quality),
                    ]),
                },
            )?;
        }
        Ok(())
    }

    /// Every tracked collider's pose now: from the world when it stands where the episode
    /// is, else from the kinematics.
    fn current_poses(&self, e: &Episode) -> Result<Vec<(String, Isometry3<f64>)>, TaskError> {
        let Some(rec) = e.recording.as_ref() else {
            return Ok(Vec::new());
        };
        if e.synced {
            return Ok(rec.world_poses(&e.world));
        }
        let palm = self.palm_pose(&e.q)?;
        let hand: Vec<Isometry3<f64>> = e.hand.iter().map(|(p, _)| *p).collect();
        Ok(rec.kinematic_poses(&e.object_pose, &palm, &hand, &e.arm.link_poses(&e.q)))
    }

    /// Ends the recording of the finished episode.
    fn finish_recording(e: &mut Episode) -> Result<(), TaskError> {
        if let Some(rec) = e.recording.take() {
            rec.recorder.finish()?;
        }
        Ok(())
    }

    /// Index of the current episode's object.
    pub fn object_index(&self) -> Option<usize> {
        self.episode.as_ref().map(|e| e.object_index)
    }

    /// The tool pose of a target (x, y, height above the table, yaw).
    fn tool_pose(&self, t: &[f64; 4]) -> Isometry3<f64> {
        tool_down_pose(
            Vector3::new(t[0], t[1], t[2] + self.config.scene.table_top_z),
            t[3],
        )
    }

    fn palm_pose(&self, q: &Joints) -> Result<Isometry3<f64>, TaskError> {
        Ok(self.models.arm.flange_pose(q)? * palm_in_mount())
    }

    /// Takes a picture (at the episode start with the parked camera; later, under per-step
    /// refresh, with the live one) and updates the estimate from it.
    fn look(&mut self, e: &mut Episode, episode_start: bool) -> Result<(), TaskError> {
        let Some(rig) = self.vision.as_mut() else {
            return Ok(());
        };
        if !episode_start && self.config.observation.refresh == VisionRefresh::PerEpisode {
            return Ok(());
        }
        let camera = if episode_start {
            &mut rig.parked
        } else {
            // The live camera sees the arm where the episode has it.
            if !e.synced {
                e.arm.reset(&mut e.world, &e.q)?;
                let palm = self.models.arm.flange_pose(&e.q)? * palm_in_mount();
                e.body.teleport(&mut e.world, &palm)?;
                e.synced = true;
            }
            &mut rig.live
        };
        e.world.sync_collider_poses();
        let mut image = camera.render(&e.world, Threads::One);
        camera.add_noise(&mut image, camera.frames());
        let result = perceive(camera, &image, &rig.perception)
            .map_err(|err| TaskError::Config(err.to_string()))?;
        let top = self.config.scene.table_top_z;
        match &result {
            Perception::Object(p) => {
                e.perception = "ok";
                e.estimate = ObjectEstimate {
                    position: Vector3::new(p.position[0], p.position[1], top + p.height_m / 2.0),
                    height: p.height_m,
                    outline: p
                        .outline
                        .iter()
                        .map(|q| nalgebra::Point2::new(q[0], q[1]))
                        .collect(),
                };
                let mut points = Vec::with_capacity(2 * p.outline.len());
                for q in &p.outline {
                    points.push(crate::sim::convert::vector_to_rapier(&Vector3::new(
                        q[0], q[1], top,
                    )));
                    points.push(crate::sim::convert::vector_to_rapier(&Vector3::new(
                        q[0],
                        q[1],
                        top + p.height_m.max(1e-3),
                    )));
                }
                e.perceived = SharedShape::convex_hull(&points);
            }
            Perception::Degenerate { reason, .. } => {
                e.perception = reason.tag();
                if episode_start {
                    // Nothing clean to keep: fall back to an empty estimate at the table
                    // centre rather than the simulator's truth.
                    e.estimate = ObjectEstimate {
                        position: Vector3::new(0.6, 0.0, top),
                        height: 0.0,
                        outline: Vec::new(),
                    };
                    e.perceived = None;
                }
            }
        }
        Ok(())
    }

    /// The ground-truth estimate from the simulator (no-op under perception).
    fn refresh_estimate(&self, e: &mut Episode) {
        if self.vision.is_some() {
            return;
        }
        let com = e.object_pose * Point3::from(e.model.mass_properties.center_of_mass.coords);
        let top = e
            .surface
            .iter()
            .map(|p| (e.object_pose * p).z)
            .fold(f64::NEG_INFINITY, f64::max);
        let n = self.config.observation.perimeter_points;
        e.estimate = ObjectEstimate {
            position: com.coords,
            height: (top - self.config.scene.table_top_z).max(0.0),
            outline: outline(&e.surface, &e.object_pose, n),
        };
    }

    fn write_obs(&self, e: &Episode, obs: &mut [f32]) -> Result<(), TaskError> {
        let palm = self.palm_pose(&e.q)?;
        let tool = self.models.arm.tool_pose(&e.q)?;
        let closest = self.closest_vector(e, &palm);
        let mut grip = tool.translation.vector;
        grip.z -= self.config.scene.table_top_z;
        let mut est = e.estimate.clone();
        est.position.z -= self.config.scene.table_top_z;
        write_observation(obs, &grip, e.target[3], &est, &closest);
        Ok(())
    }

    /// Vector from the hand's nearest point to the object's nearest point (zero when they
    /// touch).
    fn closest_vector(&self, e: &Episode, palm: &Isometry3<f64>) -> Vector3<f64> {
        let mut best = (f64::INFINITY, Vector3::zeros());
        // Under perception the object is what the camera saw: the outline prism.
        let perceived: Vec<(Pose, SharedShape)> = e
            .perceived
            .iter()
            .map(|s| (Pose::IDENTITY, s.clone()))
            .collect();
        let object: &[(Pose, SharedShape)] = if self.vision.is_some() {
            &perceived
        } else {
            &e.object_shapes
        };
        for (rel, hand_shape) in &e.hand {
            let hp = pose_to_rapier(&(palm * rel));
            for (op, obj_shape) in object {
                if let Ok(cp) =
                    pq::closest_points(&hp, hand_shape.as_ref(), op, obj_shape.as_ref(), 10.0)
                {
                    match cp {
                        pq::ClosestPoints::WithinMargin(a, b) => {
                            let v = vector_from_rapier(b - a);
                            if v.norm() < best.0 {
                                best = (v.norm(), v);
                            }
                        }
                        pq::ClosestPoints::Intersecting => return Vector3::zeros(),
                        pq::ClosestPoints::Disjoint => {}
                    }
                }
            }
        }
        best.1
    }

    /// The hand at `palm`: its lowest point above the table, its distance to the object
    /// (capped: only computed when the bounding boxes come near), and what the palm sensor sees.
    fn clearance(&self, e: &Episode, palm: &Isometry3<f64>) -> (f64, f64, Option<f64>) {
        let top = self.config.scene.table_top_z as f32;
        let mut table_gap = f32::INFINITY;
        let mut object_gap = f32::INFINITY;
        let object_aabb = e
            .object_shapes
            .iter()
            .map(|(p, s)| s.compute_aabb(p))
            .reduce(|a, b| a.merged(&b));
        for (rel, shape) in &e.hand {
            let hp = pose_to_rapier(&(palm * rel));
            let aabb = shape.compute_aabb(&hp);
            table_gap = table_gap.min(aabb.mins.z - top);
            let near = object_aabb.is_some_and(|o| o.loosened(0.05).intersects(&aabb));
            if near {
                for (op, obj_shape) in &e.object_shapes {
                    if let Ok(d) = pq::distance(&hp, shape.as_ref(), op, obj_shape.as_ref()) {
                        object_gap = object_gap.min(d.distance);
                    }
                }
            }
        }
        let sensor = self.sensor(e, palm);
        (f64::from(table_gap), f64::from(object_gap), sensor)
    }

    /// Distance the palm proximity sensor reads (ray from the palm face centre along the
    /// approach axis), if the object is within its range.
    fn sensor(&self, e: &Episode, palm: &Isometry3<f64>) -> Option<f64> {
        let origin = palm * Point3::new(0.0, PALM_FACE_Y, 0.0);
        let dir = palm * Vector3::y();
        let ray = Ray::new(
            crate::sim::convert::vector_to_rapier(&origin.coords),
            crate::sim::convert::vector_to_rapier(&dir),
        );
        let range = self.config.grasp.trigger_distance as f32;
        e.object_shapes
            .iter()
            .filter_map(|(p, s)| s.cast_ray(p, &ray, range, true))
            .reduce(f32::min)
            .map(f64::from)
    }

    /// Parses and checks one action; `env` names the environment in errors.
    fn decode_action(&self, action: &[f32], env: usize) -> Result<Decoded, TaskError> {
        let dim = self.config.action_dim();
        if action.len() != dim {
            return Err(TaskError::invalid(
                format!("env[{env}].action"),
                format!("{} values", action.len()),
                format!("exactly {dim} values"),
            ));
        }
        let mut a = [0.0f64; 6];
        for (j, v) in action.iter().enumerate() {
            let v = f64::from(*v);
            // Rounding of a policy's tanh output may overshoot by a hair: clip that only.
            if !(v.is_finite() && v.abs() <= 1.0 + 1e-4) {
                return Err(TaskError::invalid(
                    format!("env[{env}].action[{j}]"),
                    v,
                    "[-1, 1] (finite)",
                ));
            }
            a[j] = v.clamp(-1.0, 1.0);
        }
        let mut k = 4;
        let grasp_now = if self.config.action.grasp_now {
            k += 1;
            a[k - 1] > 0.0
        } else {
            false
        };
        let mode = if self.config.action.grip_mode_choice {
            let x = a[k];
            Some(if x < -0.5 {
                GripMode::Basic
            } else if x < 0.0 {
                GripMode::Pinch
            } else if x < 0.5 {
                GripMode::Wide
            } else {
                GripMode::Scissor
            })
        } else {
            None
        };
        Ok(Decoded {
            motion: [a[0], a[1], a[2], a[3]],
            grasp_now,
            mode,
        })
    }

    /// One agent step. `env` names this environment in error messages. A finished episode
    /// must be reset first.
    pub fn step(
        &mut self,
        action: &[f32],
        env: usize,
        obs: &mut [f32],
    ) -> Result<StepOutcome, TaskError> {
        let decoded = self.decode_action(action, env)?;
        let Some(mut e) = self.episode.take() else {
            return Err(TaskError::invalid(
                format!("env[{env}]"),
                "no episode",
                "reset before step",
            ));
        };
        if e.done {
            self.episode = Some(e);
            return Err(TaskError::invalid(
                format!("env[{env}]"),
                "a finished episode",
                "reset before step",
            ));
        }
        let result = self.advance(&mut e, &decoded);
        let mut outcome = match result {
            Ok(o) => o,
            Err(TaskError::Sim(fault @ SimError::Fault { .. })) => StepOutcome {
                reward: 0.0,
                terminated: false,
                truncated: true,
                info: StepInfo {
                    failure: Failure::SimFault,
                    fault: Some(fault.to_string()),
                    ..StepInfo::default()
                },
            },
            Err(other) => {
                self.episode = Some(e);
                return Err(other);
            }
        };
        e.steps += 1;
        e.actions.extend_from_slice(action);
        let info = &mut outcome.info;
        info.object = e.object_index as u32;
        info.episode_seed = e.episode_seed;
        info.steps = e.steps;
        info.sim_time = e.sim_time;
        if !(outcome.terminated || outcome.truncated) && e.steps >= self.config.max_steps {
            outcome.truncated = true;
            info.failure = if info.ik_refused {
                Failure::IkInfeasible
            } else {
                Failure::Timeout
            };
        }
        if info.failure != Failure::SimFault {
            let terms = self.reward(&e, info);
            info.reward = terms;
            outcome.reward = terms.total;
        }
        e.done = outcome.terminated || outcome.truncated;
        let faulted = outcome.info.failure == Failure::SimFault;
        if !e.done && !faulted {
            if let Err(err) = self.look(&mut e, false) {
                self.episode = Some(e);
                return Err(err);
            }
        }
        outcome.info.perception = e.perception;
        if faulted {
            obs.fill(0.0);
        } else {
            self.write_obs(&e, obs)?;
        }
        let logged = self
            .record_step(&mut e, Some(action), obs, Some(&outcome.info))
            .and_then(|()| {
                if e.done {
                    Self::finish_recording(&mut e)
                } else {
                    Ok(())
                }
            });
        self.episode = Some(e);
        logged?;
        Ok(outcome)
    }

    fn reward(&self, e: &Episode, info: &StepInfo) -> RewardTerms {
        let r = &self.config.reward;
        let tool = self
            .models
            .arm
            .tool_pose(&e.q)
            .map(|p| p.translation.vector)
            .unwrap_or_else(|_| Vector3::from(e.target[..3].try_into().unwrap_or([0.0; 3])));
        let com = e.object_pose * Point3::from(e.model.mass_properties.center_of_mass.coords);
        let d = (com.coords - tool).norm();
        let r_d = match r.distance_kernel {
            DistanceKernel::Tanh => 1.0 - (r.distance_gain * d).tanh(),
            DistanceKernel::Sigmoid => 1.0 - 1.0 / (1.0 + (-r.distance_gain * d).exp()),
        };
        let r_t = if e.steps > r.time_limit_steps {
            -1.0
        } else {
            0.0
        };
        let r_c = if info.failure == Failure::Collision {
            -1.0
        } else {
            0.0
        };
        let r_s = if info.success { 1.0 } else { 0.0 };
        let r_q = match r.quality {
            QualityMeasure::CentroidScore => info.quality,
            QualityMeasure::Epsilon => (info.epsilon / r.epsilon_scale).min(1.0),
        };
        let mut t = RewardTerms {
            distance: r.distance_weight * r_d,
            time: r.time_weight * r_t,
            collision: r.collision_weight * r_c,
            success: r.success_reward * r_s,
            quality: r.quality_weight * r_s * r_q,
            total: 0.0,
        };
        t.total = t.distance + t.time + t.collision + t.success + t.quality;
        t
    }

    fn next_target(&self, e: &Episode, a: &[f64; 4]) -> [f64; 4] {
        let s = &self.config.scene;
        let act = &self.config.action;
        let lerp = |r: [f64; 2], v: f64| r[0] + 0.5 * (v + 1.0) * (r[1] - r[0]);
        let mut t = match act.kind {
            ActionKind::Translational => [
                e.target[0] + a[0] * act.translation_step,
                e.target[1] + a[1] * act.translation_step,
                e.target[2] + a[2] * act.translation_step,
                e.target[3] + a[3] * act.rotation_step_deg.to_radians(),
            ],
            ActionKind::Positional => [
                lerp(s.workspace_x, a[0]),
                lerp(s.workspace_y, a[1]),
                lerp(s.workspace_z, a[2]),
                lerp(s.yaw_range_deg, a[3]).to_radians(),
            ],
        };
        t[0] = t[0].clamp(s.workspace_x[0], s.workspace_x[1]);
        t[1] = t[1].clamp(s.workspace_y[0], s.workspace_y[1]);
        t[2] = t[2].clamp(s.workspace_z[0], s.workspace_z[1]);
        t[3] = t[3].clamp(
            s.yaw_range_deg[0].to_radians(),
            s.yaw_range_deg[1].to_radians(),
        );
        t
    }

    fn advance(&mut self, e: &mut Episode, a: &Decoded) -> Result<StepOutcome, TaskError> {
        let mut info = StepInfo::default();
        let target = self.next_target(e, &a.motion);
        let solved = self
            .models
            .arm
            .solve(&self.tool_pose(&target), &e.q, &self.solve);
        let q_end = match solved {
            Ok(s) => Some(s.joints),
            Err(_) => None,
        };
        let Some(q_end) = q_end else {
            info.ik_refused = true;
            e.sim_time += self.config.control_period;
            if a.grasp_now {
                return self.grasp(e, a.mode, info);
            }
            return Ok(self.outcome(info, false));
        };
        let motion = JointTrajectory::ptp(&self.models.arm, &e.q, &q_end, &self.limits)?;
        match self.sweep(e, &motion)? {
            Sweep::Clear => {
                e.q = q_end;
                e.target = target;
                e.synced = false;
                e.sim_time += motion.duration;
            }
            Sweep::Trigger(t) => {
                e.q = motion.position(t);
                e.target = self.target_of(&e.q, target[3])?;
                e.synced = false;
                e.sim_time += t;
                return self.grasp(e, a.mode, info);
            }
            Sweep::Table(t) => {
                e.q = motion.position(t);
                e.target = self.target_of(&e.q, target[3])?;
                e.synced = false;
                e.sim_time += t;
                info.failure = Failure::Collision;
                return Ok(self.outcome(info, true));
            }
            Sweep::NearObject => {
                let (steps, triggered, hit_table) = self.move_in_physics(e, &motion)?;
                info.physics_steps += steps;
                e.target = if triggered || hit_table {
                    self.target_of(&e.q, target[3])?
                } else {
                    target
                };
                let moved = (e.object_pose.translation.vector - e.rest.translation.vector).norm();
                if hit_table || moved > self.config.scene.displacement_limit {
                    info.failure = Failure::Collision;
                    return Ok(self.outcome(info, true));
                }
                if triggered {
                    return self.grasp(e, a.mode, info);
                }
            }
        }
        if a.grasp_now {
            return self.grasp(e, a.mode, info);
        }
        Ok(self.outcome(info, false))
    }

    fn outcome(&self, info: StepInfo, terminated: bool) -> StepOutcome {
        StepOutcome {
            reward: 0.0,
            terminated,
            truncated: false,
            info,
        }
    }

    /// The target (x, y, height, yaw) of the tool at joints `q`; `yaw` is the commanded yaw
    /// (the tool stays pointing down, so it is the motion's yaw up to the blend).
    fn target_of(&self, q: &Joints, yaw: f64) -> Result<[f64; 4], TaskError> {
        let p = self.models.arm.tool_pose(q)?.translation.vector;
        // tool_down_pose(yaw) = Rz(yaw) Ry(pi): its x axis is (-cos yaw, -sin yaw, 0).
        let x_axis = self.models.arm.tool_pose(q)?.rotation * Vector3::x();
        let measured = (-x_axis.y).atan2(-x_axis.x);
        let yaw = if measured.is_finite() { measured } else { yaw };
        Ok([p.x, p.y, p.z - self.config.scene.table_top_z, yaw])
    }

    /// Checks a motion without physics. See the module docs.
    fn sweep(&self, e: &Episode, motion: &JointTrajectory) -> Result<Sweep, TaskError> {
        let n = ((motion.duration / SWEEP_INTERVAL_S).ceil() as usize).max(1);
        let mut last_clear = 0.0;
        for k in 1..=n {
            let t = motion.duration * k as f64 / n as f64;
            let palm = self.palm_pose(&motion.position(t))?;
            let (table_gap, object_gap, sensor) = self.clearance(e, &palm);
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

    /// Places the world's arm and hand at the episode's joints.
    fn sync(&self, e: &mut Episode) -> Result<(), TaskError> {
        if !e.synced {
            e.arm.reset(&mut e.world, &e.q)?;
            let palm = self.palm_pose(&e.q)?;
            e.body.teleport(&mut e.world, &palm)?;
            e.synced = true;
        }
        Ok(())
    }

    /// One physics step with the arm commanded to `q` and the hand's controller stepped.
    fn physics_step(
        &self,
        e: &mut Episode,
        q: &Joints,
    ) -> Result<crate::gripper::GripperOutputs, TaskError> {
        e.arm.command(&mut e.world, q, &[0.0; 7])?;
        let (out, _) = e.body.control(&mut e.world, &mut e.gripper)?;
        e.world.step()?;
        e.q = *q;
        e.sim_time += self.config.physics.timestep_s;
        if let Some(rec) = e.recording.as_mut() {
            rec.physics_count += 1;
            if rec.physics_count % rec.physics_stride == 0 {
                let poses = rec.world_poses(&e.world);
                write_poses(&mut rec.recorder, e.sim_time, &poses)?;
            }
        }
        Ok(out)
    }

    fn read_object(&self, e: &mut Episode) -> Result<(), TaskError> {
        e.object_pose = e.object.pose(&e.world)?;
        e.object_shapes = object_colliders(&e.world, &e.object)?;
        self.refresh_estimate(e);
        Ok(())
    }

    /// Runs a motion in the physics; returns the physics steps, whether the sensor fired
    /// (the motion stops there) and whether the hand hit the table.
    fn move_in_physics(
        &self,
        e: &mut Episode,
        motion: &JointTrajectory,
    ) -> Result<(u64, bool, bool), TaskError> {
        self.sync(e)?;
        let dt = self.config.physics.timestep_s;
        let n = ((motion.duration / dt).ceil() as usize).max(1);
        let check_every = ((SWEEP_INTERVAL_S / dt).round() as usize).max(1);
        for k in 1..=n {
            let q = motion.position(motion.duration * k as f64 / n as f64);
            self.physics_step(e, &q)?;
            if k % check_every == 0 || k == n {
                self.read_object(e)?;
                let palm = self.palm_pose(&e.q)?;
                let (table_gap, _, sensor) = self.clearance(e, &palm);
                if table_gap < 0.0 {
                    return Ok((k as u64, false, true));
                }
                if sensor.is_some() {
                    return Ok((k as u64, true, false));
                }
            }
        }
        Ok((n as u64, false, false))
    }

    /// The grasp routine (module docs, step 4); ends the episode.
    fn grasp(
        &self,
        e: &mut Episode,
        mode: Option<GripMode>,
        mut info: StepInfo,
    ) -> Result<StepOutcome, TaskError> {
        info.grasp_attempted = true;
        self.sync(e)?;
        let cfg = &self.config.grasp;
        let dt = self.config.physics.timestep_s;
        let steps = |t: f64| (t / dt).round().max(0.0) as usize;
        let mode = mode.unwrap_or(cfg.mode);
        let model = e.model.clone();
        let com_local = Point3::from(model.mass_properties.center_of_mass.coords);
        let top_z = self.config.scene.table_top_z;
        // What the hand knows of the object: its top from the palm sensor (or, without a
        // reading, the estimate's height).
        let palm = self.palm_pose(&e.q)?;
        let face_z = (palm * Point3::new(0.0, PALM_FACE_Y, 0.0)).z;
        let object_top = match self.sensor(e, &palm) {
            Some(d) => face_z - d,
            None => top_z + e.estimate.height,
        };
        let height = (object_top - top_z).max(0.0);
        let clearance = (0.5 * height - 0.01).clamp(0.003, 0.04);
        let palm_floor = object_top + PALM_FACE_Y + 0.005;
        let palm_z_for =
            |angles: [f64; 3]| (top_z + clearance + finger_depth(angles)).max(palm_floor);
        let [x, y, _, yaw] = e.target;
        let tool_z = |palm_z: f64| palm_z - TOOL_IN_PALM_Y - top_z;
        let mut physics_steps = 0u64;
        let mut q = e.q;
        let mut z = tool_z(palm.translation.z);
        let mut step_to = |this: &Self,
                           e: &mut Episode,
                           z_target: f64,
                           z: &mut f64,
                           q: &mut Joints|
         -> Result<crate::gripper::GripperOutputs, TaskError> {
            let dz = (z_target - *z).clamp(-DESCENT_SPEED * dt, DESCENT_SPEED * dt);
            *z += dz;
            this.track_to(&[x, y, *z, yaw], q);
            physics_steps += 1;
            this.physics_step(e, q)
        };
        e.gripper
            .command(&GripperCommand::go(mode, 255, cfg.speed, cfg.force));
        let mut touched = false;
        let mut was_moving = false;
        let mut closed = false;
        let mut z_goal = tool_z(palm_z_for([0.0; 3]));
        for _ in 0..steps(cfg.close_timeout) {
            let out = step_to(self, e, z_goal, &mut z, &mut q)?;
            touched |= out
                .fingers
                .iter()
                .any(|f| f.latched_contacts.iter().any(|&c| c));
            if !touched {
                z_goal = tool_z(palm_height_following(&out, top_z + clearance, palm_floor));
            }
            let moving = out.status.motion == MotionStatus::Moving;
            if was_moving && !moving {
                closed = true;
                break;
            }
            was_moving |= moving;
        }
        for _ in 0..steps(cfg.squeeze_time) {
            let hold_z = z;
            step_to(self, e, hold_z, &mut z, &mut q)?;
        }
        self.read_object(e)?;
        let contacts = object_contacts(&e.world, &e.body, &e.object);
        let com = e.object_pose * com_local;
        info.contacts = touching_phalanges(&e.world, &e.body, &e.object);
        info.quality = centroid_score(&contacts, &com.coords, e.estimate.height.max(1e-6));
        let friction = 0.5 * (self.config.gripper.pad_friction + model.material.friction);
        let radius = model.aabb.extents().norm() / 2.0;
        info.epsilon = ferrari_canny_l1(&contacts, &com.coords, friction, radius.max(1e-3));
        let z_start = com.z;
        if cfg.success == SuccessCriterion::Contacts {
            info.success = closed && info.contacts >= 3;
            if !info.success {
                info.failure = Failure::Missed;
            }
            info.physics_steps += physics_steps;
            return Ok(self.outcome(info, true));
        }
        let lift_steps = steps(cfg.lift_travel / cfg.lift_speed);
        let z0 = z;
        let mut risen_min = f64::INFINITY;
        let mut risen_max = f64::NEG_INFINITY;
        let hold_steps = steps(cfg.hold_time);
        for i in 0..lift_steps + hold_steps {
            let goal =
                z0 + cfg.lift_travel * ((i + 1).min(lift_steps) as f64 / lift_steps.max(1) as f64);
            // The lift keeps its own speed, not the descent limit.
            z = goal;
            self.track_to(&[x, y, z, yaw], &mut q);
            physics_steps += 1;
            self.physics_step(e, &q)?;
            let rise = (e.object.pose(&e.world)? * com_local).z - z_start;
            if i >= lift_steps {
                risen_min = risen_min.min(rise);
                risen_max = risen_max.max(rise);
            }
            // The outcome is decided once the rising hand has left the object behind: the
            // object is below the success height, nothing of the hand touches it, and all of
            // the hand is above all of it. From then on the hand only rises (or holds still),
            // so nothing can lift the object again; the remaining steps (up to the whole 2 s
            // hold) would only confirm the failure.
            if rise < cfg.success_height && hand_has_left_object(&e.world, &e.body, &e.object) {
                risen_min = risen_min.min(rise);
                break;
            }
        }
        self.read_object(e)?;
        let rise = (e.object_pose * com_local).z - z_start;
        info.lifted = rise;
        info.physics_steps += physics_steps;
        let held = risen_min >= cfg.success_height;
        info.success = closed && held;
        if !info.success {
            info.failure = if risen_max >= cfg.success_height {
                Failure::Slipped
            } else {
                Failure::Missed
            };
        }
        Ok(self.outcome(info, true))
    }
}

/// A decoded action.
struct Decoded {
    motion: [f64; 4],
    grasp_now: bool,
    mode: Option<GripMode>,
}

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

/// Phalanges whose normal force on the object exceeds the contact threshold.
/// Clearance between the hand's lowest point and the object's highest, above which the two
/// count as apart, m.
const HAND_CLEAR_OF_OBJECT_M: f64 = 0.005;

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

// Pictures of finished episodes (a read-mostly hook for `task::rerun`).
mod view;
pub use view::EpisodeScene;
