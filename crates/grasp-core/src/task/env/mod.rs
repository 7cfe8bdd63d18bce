//! One grasping environment: reset, step, observation, reward, termination.
//!
//! # Episode
//!
//! 1. **Reset**: a random object of the configured set at a random position and yaw on the
//!    table, the arm (kinematic mode) at a jittered home pose above it, the hand open.
//! 2. **Approach**: every agent step moves the tool point by IK ([`ArmModel::solve`](crate::arm::ArmModel::solve)) and a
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
//! 4. **Grasp** (physics): the routine of the `hold` validation ([`crate::sim::grasp`]) on
//!    the arm: the fingers close (state machine, force-based contacts) while the hand follows
//!    them down to keep the fingertips just above the table and the palm clear of the
//!    object's top; squeeze; lift `grasp.lift_travel` at `grasp.lift_speed`; hold
//!    `grasp.hold_time`. Success by lift (default) or by contacts (the thesis). The episode
//!    ends either way. A lift that leaves the object behind ends the routine early.
//!
//! # Files
//!
//! [`models`] the object models shared by a batch; [`episode`] the episode's scene and state;
//! [`action`] the decoding of actions into targets; [`motion`] the motions, swept or run in
//! the physics; [`grasp`] the grasp routine; [`observe`] the object estimate and the
//! observation; [`reward`] the reward; [`record`] the MCAP recording; [`restore`] snapshots;
//! [`view`] the finished episode's scene for pictures; [`info`] what a step reports.

mod action;
mod episode;
mod grasp;
mod info;
mod models;
mod motion;
mod observe;
mod record;
mod restore;
mod reward;
mod view;

use std::sync::Arc;

use nalgebra::Isometry3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::arm::{Joints, PsiPolicy, SolveOptions, TrajectoryLimits};
use crate::progress::Progress;
use crate::sim::gripper_body::palm_in_mount;
use crate::task::config::{ActionKind, ObjectSource, TaskConfig};
use crate::task::error::TaskError;
use episode::Episode;
pub use info::{DrawnWorld, Failure, RewardTerms, StepInfo, StepOutcome};
pub use models::{RandomFamily, TaskModels};
pub(super) use observe::VisionRig;
use record::RecordSettings;
pub use view::EpisodeScene;

/// What every episode of an environment runs with: the configuration, the shared models and
/// the solver settings. Read-only while an episode steps.
struct Setup {
    config: Arc<TaskConfig>,
    models: Arc<TaskModels>,
    /// Options of the IK solves of the agent's targets.
    solve: SolveOptions,
    /// Options of the per-physics-step solves of the grasp routine: the nearest feasible arm
    /// angle, so that consecutive 2 ms targets never jump in the null space.
    track: SolveOptions,
    limits: TrajectoryLimits,
    /// Whether the object is known from the camera (else from the simulator's truth).
    perception: bool,
    /// Checked before every physics step when set (see [`GraspEnv::set_cancel`]).
    cancel: Option<Progress>,
}

impl Setup {
    /// The palm pose at joints `q`.
    fn palm_pose(&self, q: &Joints) -> Result<Isometry3<f64>, TaskError> {
        Ok(self.models.arm.flange_pose(q)? * palm_in_mount())
    }
}

/// One grasping environment.
pub struct GraspEnv {
    setup: Setup,
    rng: ChaCha8Rng,
    episode: Option<Episode>,
    vision: Option<VisionRig>,
    vision_error: Option<String>,
    record: Option<RecordSettings>,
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
            setup: Setup {
                config,
                models,
                solve: SolveOptions::default(),
                track: SolveOptions {
                    policy: PsiPolicy::NearestFeasible,
                    allow_cs_switch: false,
                    ..SolveOptions::default()
                },
                limits,
                perception: vision.is_some(),
                cancel: None,
            },
            rng: ChaCha8Rng::seed_from_u64(seed),
            episode: None,
            vision,
            vision_error,
            record: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &TaskConfig {
        &self.setup.config
    }

    /// Makes every physics step check `progress` (`None`: none do): once it is cancelled the
    /// step in flight returns [`TaskError::Cancelled`] within a physics step, however long
    /// the grasp it runs. The episode it stopped is left unfinished: reset before stepping.
    pub fn set_cancel(&mut self, progress: Option<Progress>) {
        self.setup.cancel = progress;
    }

    /// Index of the current episode's object.
    pub fn object_index(&self) -> Option<usize> {
        self.episode.as_ref().map(|e| e.object_index)
    }

    /// The current episode's object (a random family's draw included).
    pub fn object_model(&self) -> Option<&crate::objects::ObjectModel> {
        self.episode.as_ref().map(|e| &*e.model)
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
        self.check_reset(object, obs)?;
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
        self.check_reset(object, obs)?;
        self.episode = None;
        let setup = &self.setup;
        let (mut episode, table) = Episode::new(setup, episode_seed, object)?;
        if let Some(rig) = self.vision.as_mut() {
            rig.reseed(&setup.config, episode_seed);
        }
        episode.refresh_estimate(setup);
        episode.look(setup, self.vision.as_mut(), true)?;
        let info = StepInfo {
            object: episode.object_index as u32,
            episode_seed,
            perception: episode.perception,
            drawn: episode.randomized.drawn(),
            ..StepInfo::default()
        };
        episode.write_observation(setup, obs)?;
        if let Some(settings) = self.record.as_mut() {
            settings.start(setup, &mut episode, table, obs)?;
        }
        self.episode = Some(episode);
        Ok(info)
    }

    /// Refuses a reset's object slot out of range or an observation buffer of the wrong
    /// length, before anything changes.
    fn check_reset(&self, object: Option<usize>, obs: &[f32]) -> Result<(), TaskError> {
        let slots = self.setup.models.slots();
        if let Some(i) = object.filter(|&i| i >= slots) {
            return Err(TaskError::invalid(
                "object",
                i,
                format!("an index below {slots}"),
            ));
        }
        self.setup
            .check_observation_buffer(obs, || "obs".to_string())
    }

    /// One agent step. `env` names this environment in error messages. A finished episode
    /// must be reset first. With `action.residual_scale` above 0, `action` is the residual
    /// added to the scripted planner's (episode logs and snapshots keep the agent's). A refused call (a malformed action, an observation buffer of the
    /// wrong length) changes nothing; after any other error the episode stays where the
    /// error left it.
    pub fn step(
        &mut self,
        action: &[f32],
        env: usize,
        obs: &mut [f32],
    ) -> Result<StepOutcome, TaskError> {
        let setup = &self.setup;
        let mut decoded = setup.decode_action(action, env)?;
        setup.check_observation_buffer(obs, || format!("env[{env}].obs"))?;
        let episode = in_flight(&mut self.episode, env)?;
        if setup.config.action.kind == ActionKind::Grasp {
            return grasp_choice_step(setup, episode, self.vision.as_mut(), &decoded, action, obs);
        }
        if setup.config.action.residual_scale > 0.0 {
            // The planner acts on what the agent saw: the observation of the state as it is.
            let mut seen = vec![0.0f32; obs.len()];
            episode.write_observation(setup, &mut seen)?;
            decoded = setup.decode_action(&setup.residual_action(&seen, action), env)?;
        }
        let mut outcome = episode.advance(setup, &decoded)?;
        episode.book_step(setup, Some(action), &mut outcome);
        episode.score(setup, &mut outcome);
        episode.observe(setup, self.vision.as_mut(), &mut outcome.info, obs)?;
        episode.record_step(setup, Some(action), obs, Some(&outcome.info))?;
        if episode.done {
            episode.finish_recording()?;
        }
        Ok(outcome)
    }
}

/// One agent step under the grasp choice (`action.kind = "grasp"`): the scripted planner,
/// offset by the agent's choice `decoded`, steps until the episode ends, on the observation
/// of each step. The outcome's reward and reward terms are those of all its steps together;
/// the episode's log holds the agent's `action` once, with every motion's poses.
fn grasp_choice_step(
    setup: &Setup,
    episode: &mut Episode,
    mut vision: Option<&mut VisionRig>,
    decoded: &action::Decoded,
    action: &[f32],
    obs: &mut [f32],
) -> Result<StepOutcome, TaskError> {
    let planner =
        crate::task::ScriptedPlanner::default().with_choice(&setup.config, decoded.motion);
    let mut terms = RewardTerms::default();
    episode.write_observation(setup, obs)?;
    let mut first = true;
    loop {
        let (motion, grasp_now) = planner.grasp_step(&setup.config, obs);
        let step = action::Decoded {
            // Rounded as an agent's action is, so that the zero choice runs exactly the
            // steps the planner runs through the translational action with its own trigger.
            motion: motion.map(|v| f64::from(v as f32)),
            grasp_now,
            mode: decoded.mode,
        };
        let mut outcome = episode.advance(setup, &step)?;
        // The agent acted once: its action is the episode's only one (snapshots re-run it).
        episode.book_step(setup, first.then_some(action), &mut outcome);
        first = false;
        episode.score(setup, &mut outcome);
        terms.accumulate(&outcome.info.reward);
        episode.observe(setup, vision.as_deref_mut(), &mut outcome.info, obs)?;
        if !episode.done {
            episode.record_frame(setup)?;
            continue;
        }
        outcome.info.reward = terms;
        outcome.reward = terms.total;
        episode.record_step(setup, Some(action), obs, Some(&outcome.info))?;
        episode.finish_recording()?;
        return Ok(outcome);
    }
}

/// The episode a step may advance: there is one, and it has not ended.
fn in_flight(episode: &mut Option<Episode>, env: usize) -> Result<&mut Episode, TaskError> {
    match episode {
        None => Err(TaskError::invalid(
            format!("env[{env}]"),
            "no episode",
            "reset before step",
        )),
        Some(e) if e.done => Err(TaskError::invalid(
            format!("env[{env}]"),
            "a finished episode",
            "reset before step",
        )),
        Some(e) => Ok(e),
    }
}
