//! Physics throughput, one thread, at the configured timestep, in both arm modes:
//!
//! - the arm scene: the iiwa multibody following a smooth joint trajectory;
//! - the grasp scene (the full scene of the grasping task): the iiwa with the Robotiq 3F on
//!   its flange above the 60 mm cube on the table, scripted through a top-down grasp - close
//!   (basic mode, full speed, half force) until the fingers stop, squeeze, a 0.10 m lift along
//!   IK solutions at 0.1 m/s, and a hold - every physics step timed, with the contacts counted.
//!
//! - the grasp attempt: the same scene through one attempt of the task's grasp routine
//!   ([`run_grasp`]: close while the hand follows the fingers down, squeeze 0.2 s, lift
//!   0.15 m at 0.2 m/s, hold 2 s, with the task's finger locks and settled hold), timed as a
//!   whole;
//! - the scripted planner's grasp attempts per second over the 24 built-in objects on one
//!   thread (whole episodes: reset, approach, grasp).
//!
//! Shared by the criterion benchmark (`benches/physics.rs`) and `trigrasp bench physics`;
//! `benches/physics_vs_mujoco.py` steps the same scenes and the attempt's script in MuJoCo in
//! the same run.

use std::time::Instant;

use nalgebra::{Isometry3, Point3};
use serde::Serialize;

use grasp_core::arm::{tool_down_pose, ArmModel, ConfigurationSet, Joints};
use grasp_core::gripper::{
    GripMode, Gripper, GripperCommand, GripperModel, GripperOutputs, MotionStatus,
};
use grasp_core::objects::builtin_objects;
use grasp_core::progress::Progress;
use grasp_core::sim::grasp::{
    finger_depth, held_clear, run_grasp, GraspHeights, GraspPlan, GraspWatch, HandCarrier,
    HoldDrift, LiftProfile, LiftStep, ObjectInHand, QuasiStatic,
};
use grasp_core::sim::gripper_body::palm_in_mount;
use grasp_core::sim::scene::resting_pose;
use grasp_core::sim::{
    ArmMode, GripperBody, GripperBodyConfig, PhysicsConfig, SimArm, SimError, SimObject, StepPhase,
    Table, World,
};
use grasp_core::task::{Failure, ScriptedPlanner, TaskConfig};

use crate::Stopped;

/// The benchmark scene: a world with the arm and a trajectory clock.
pub struct ArmScene {
    world: World,
    arm: SimArm,
    home: Joints,
    steps: u64,
}

impl ArmScene {
    /// The iiwa at its home joints in a fresh world.
    pub fn new(config: &PhysicsConfig, mode: ArmMode) -> Result<Self, SimError> {
        let home = ArmModel::iiwa14()
            .home()
            .map_err(|e| SimError::Model(format!("home joints: {e}")))?;
        let mut world = World::new(config)?;
        let arm = SimArm::build(&mut world, mode, &Isometry3::identity(), &home)?;
        Ok(ArmScene {
            world,
            arm,
            home,
            steps: 0,
        })
    }

    /// One control cycle: a new target on a slow sinusoid in every joint, one physics step.
    pub fn step(&mut self) -> Result<(), SimError> {
        self.steps += 1;
        let t = self.steps as f64 * self.world.config().timestep_s;
        // Different frequencies per joint, so no two joints move in lockstep.
        let w = |i: usize| 0.5 + 0.1 * i as f64;
        let q: Joints = std::array::from_fn(|i| self.home[i] + 0.3 * (w(i) * t).sin());
        let qd: Joints = std::array::from_fn(|i| 0.3 * w(i) * (w(i) * t).cos());
        self.arm.command(&mut self.world, &q, &qd)?;
        self.world.step()
    }

    /// The world, for inspection.
    pub fn world(&self) -> &World {
        &self.world
    }
}

/// Where the grasp scene's object stands (world x, y; the table top is z = 0), m.
pub const GRASP_SCENE_OBJECT_XY: [f64; 2] = [0.6, 0.0];
/// The built-in object of the grasp scene.
pub const GRASP_SCENE_OBJECT: &str = "cube_60";
/// Force byte of the grasp scene's close (half force).
pub const GRASP_SCENE_FORCE: u8 = 128;
/// Open fingertips above the table top at the start of the grasp scene, m.
const FINGERTIP_CLEARANCE_M: f64 = 0.02;
/// Tool point below the palm origin along the approach axis, m (150 mm past the flange).
const TOOL_BELOW_PALM_M: f64 = 0.095;

/// Phase of the scripted grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspPhase {
    /// Fingers closing (at most 3 s).
    Close,
    /// Fingers stopped on the object: 0.2 s more before the lift.
    Squeeze,
    /// 0.10 m up at 0.1 m/s.
    Lift,
    /// At the top.
    Hold,
}

/// The full scene of the grasping task, scripted through a grasp and a lift.
pub struct GraspScene {
    world: World,
    arm: SimArm,
    body: GripperBody,
    object: SimObject,
    object_com: Point3<f64>,
    gripper: Gripper,
    model: ArmModel,
    palm_z0: f64,
    joints: Joints,
    phase: GraspPhase,
    phase_steps: u64,
    was_moving: bool,
}

impl GraspScene {
    /// The iiwa (in `mode`) with the gripper on its flange, open fingertips 20 mm above the
    /// 60 mm cube, and the close commanded.
    pub fn new(config: &PhysicsConfig, mode: ArmMode) -> Result<Self, SimError> {
        Self::with_gripper(config, &GripperBodyConfig::default(), mode)
    }

    /// [`GraspScene::new`] with the gripper parameters `gripper`.
    pub fn with_gripper(
        config: &PhysicsConfig,
        gripper: &GripperBodyConfig,
        mode: ArmMode,
    ) -> Result<Self, SimError> {
        let model = ArmModel::iiwa14();
        let mut world = World::new(config)?;
        let at = GRASP_SCENE_OBJECT_XY;
        let table = Table::add(&mut world, at, [0.4, 0.4, 0.05], 0.0)?;
        let object = builtin_objects()
            .into_iter()
            .find(|s| s.name == GRASP_SCENE_OBJECT)
            .ok_or_else(|| SimError::Model(format!("no built-in {GRASP_SCENE_OBJECT}")))?
            .build(None)
            .map_err(|e| SimError::Model(e.to_string()))?;
        let object_com = Point3::from(object.mass_properties.center_of_mass.coords);
        let object = SimObject::add(&mut world, &object, &resting_pose(&object, at, table.top_z))?;
        let palm_z0 = table.top_z + FINGERTIP_CLEARANCE_M + finger_depth([0.0; 3]);
        let joints = Self::joints_at(&model, palm_z0)?;
        let arm = SimArm::build(&mut world, mode, &Isometry3::identity(), &joints)?;
        let body = GripperBody::build_on_arm(&mut world, &arm, &palm_in_mount(), gripper)?;
        let mut gripper = Gripper::activated(GripperModel::default(), GripMode::Basic);
        gripper.command(&GripperCommand::go(
            GripMode::Basic,
            255,
            255,
            GRASP_SCENE_FORCE,
        ));
        Ok(GraspScene {
            world,
            arm,
            body,
            object,
            object_com,
            gripper,
            model,
            palm_z0,
            joints,
            phase: GraspPhase::Close,
            phase_steps: 0,
            was_moving: false,
        })
    }

    fn joints_at(model: &ArmModel, palm_z: f64) -> Result<Joints, SimError> {
        let pose = tool_down_pose(
            nalgebra::Vector3::new(
                GRASP_SCENE_OBJECT_XY[0],
                GRASP_SCENE_OBJECT_XY[1],
                palm_z - TOOL_BELOW_PALM_M,
            ),
            0.0,
        );
        model
            .ik(&pose, ConfigurationSet::default(), 0.0)
            .map_err(|e| SimError::Model(format!("grasp scene IK: {e}")))
    }

    /// Arm joints of the script at the palm height `lift_m` above its start, rad.
    pub fn joints_at_lift(&self, lift_m: f64) -> Result<Joints, SimError> {
        Self::joints_at(&self.model, self.palm_z0 + lift_m)
    }

    /// The phase the next step belongs to.
    pub fn phase(&self) -> GraspPhase {
        self.phase
    }

    /// One control cycle: the script's arm target, the gripper controller, one physics step.
    /// Returns the phalanges in contact before the step (what the controller sensed; the
    /// count after the last step is [`GraspScene::phalanx_contacts`]).
    pub fn step(&mut self) -> Result<usize, SimError> {
        let dt = self.world.config().timestep_s;
        if self.phase == GraspPhase::Lift {
            let t = (self.phase_steps + 1) as f64 * dt;
            self.joints = Self::joints_at(&self.model, self.palm_z0 + 0.1 * t.min(1.0))?;
        }
        self.arm.command(&mut self.world, &self.joints, &[0.0; 7])?;
        let (out, sensed) = self.body.control(&mut self.world, &mut self.gripper)?;
        self.world.step()?;
        self.phase_steps += 1;
        let elapsed = self.phase_steps as f64 * dt;
        let moving = out.status.motion == MotionStatus::Moving;
        let next = match self.phase {
            GraspPhase::Close if (self.was_moving && !moving) || elapsed >= 3.0 => {
                Some(GraspPhase::Squeeze)
            }
            GraspPhase::Squeeze if elapsed >= 0.2 => Some(GraspPhase::Lift),
            GraspPhase::Lift if elapsed >= 1.0 => Some(GraspPhase::Hold),
            _ => None,
        };
        self.was_moving |= moving;
        if let Some(p) = next {
            self.phase = p;
            self.phase_steps = 0;
        }
        Ok(sensed.count())
    }

    /// Phalanges in contact after the last step.
    pub fn phalanx_contacts(&self) -> usize {
        self.body.sense(&self.world).count()
    }

    /// Height of the cube's top above the table top, m (its colliders' bounding box).
    fn object_top(&self) -> Result<f64, SimError> {
        let physics = self.world.physics();
        let mut top = f64::NEG_INFINITY;
        for h in &self.object.colliders {
            let c = physics
                .colliders
                .get(*h)
                .ok_or_else(|| SimError::UnknownHandle {
                    what: "cube collider".into(),
                })?;
            top = top.max(f64::from(c.compute_aabb().maxs.z));
        }
        Ok(top)
    }

    /// Height of the cube's frame above the table top, m.
    pub fn object_height(&self) -> Result<f64, SimError> {
        Ok(self.object.pose(&self.world)?.translation.z)
    }

    /// The cube's centre of mass in the world frame, m.
    pub fn object_com(&self) -> Result<Point3<f64>, SimError> {
        Ok(self.object.pose(&self.world)? * self.object_com)
    }

    /// The palm frame in the world.
    pub fn palm_pose(&self) -> Result<Isometry3<f64>, SimError> {
        self.body.palm_pose(&self.world)
    }

    /// Height of the palm origin at the start of the script (open fingertips 20 mm above the
    /// table top), m.
    pub fn palm_start_z(&self) -> f64 {
        self.palm_z0
    }
}

/// Timing of the grasp scene in one arm mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspSceneTiming {
    /// `dynamic` or `kinematic`.
    pub mode: String,
    /// Physics steps timed (the whole script).
    pub steps: u64,
    /// Steps spent closing, before the fingers stopped on the cube.
    pub close_steps: u64,
    /// Wall-clock time per physics step over the whole script, microseconds.
    pub us_per_step: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
    /// Mean number of the nine phalanges in contact, as the controller sensed them.
    pub mean_phalanx_contacts: f64,
    /// Phalanges in contact at the end (after the hold).
    pub final_phalanx_contacts: usize,
    /// Height the cube's frame rose from the start of the lift to the end, m (0.10 when the
    /// grasp held).
    pub object_lift_m: f64,
    /// Height the closing fingers pushed the cube up before the lift, m.
    pub squeezed_up_m: f64,
    /// Arm joints at the start (open fingertips 20 mm above the cube), rad: lets another
    /// engine replay the same scene.
    pub start_joints: [f64; 7],
    /// Arm joints at the top of the lift, rad.
    pub top_joints: [f64; 7],
    /// Torque limit of finger joints 1..3 at the scene's force setting, N m.
    pub finger_torques_n_m: [f64; 3],
}

/// Runs the grasp scene's script (close, squeeze, lift, then `hold_steps` steps of hold) in
/// `mode`, timing every step.
pub fn time_grasp_scene(
    config: &PhysicsConfig,
    mode: ArmMode,
    hold_steps: u64,
) -> Result<GraspSceneTiming, SimError> {
    match time_grasp_scene_with_progress(config, mode, hold_steps, &Progress::new()) {
        Ok(timing) => Ok(timing),
        Err(Stopped::Failed(e)) => Err(e),
        Err(Stopped::Cancelled(c)) => unreachable!("nothing cancels this progress: {c}"),
    }
}

/// Physics steps between two checks of a benchmark's [`Progress`].
pub const STEPS_PER_CHECK: u64 = 100;

/// [`time_grasp_scene`], counting the hold steps in `progress` and checking it every
/// [`STEPS_PER_CHECK`] steps.
pub fn time_grasp_scene_with_progress(
    config: &PhysicsConfig,
    mode: ArmMode,
    hold_steps: u64,
    progress: &Progress,
) -> Result<GraspSceneTiming, Stopped<SimError>> {
    let mut scene = GraspScene::new(config, mode)?;
    let start_joints = scene.joints_at_lift(0.0)?;
    let top_joints = scene.joints_at_lift(0.1)?;
    let z0 = scene.object_height()?;
    let mut z_lift = None;
    let (mut steps, mut close_steps, mut hold, mut contacts_sum) = (0u64, 0u64, 0u64, 0u64);
    let start = Instant::now();
    while hold < hold_steps {
        let phase = scene.phase();
        if phase == GraspPhase::Lift && z_lift.is_none() {
            z_lift = Some(scene.object_height()?);
        }
        contacts_sum += scene.step()? as u64;
        steps += 1;
        match phase {
            GraspPhase::Close => close_steps += 1,
            GraspPhase::Hold => {
                hold += 1;
                progress.advance(1);
            }
            _ => {}
        }
        if steps.is_multiple_of(STEPS_PER_CHECK) {
            progress.check()?;
        }
        if steps > 10_000_000 {
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64().max(1e-12);
    Ok(GraspSceneTiming {
        mode: mode_name(mode).into(),
        steps,
        close_steps,
        us_per_step: wall / steps as f64 * 1e6,
        real_time_factor: steps as f64 * config.timestep_s / wall,
        mean_phalanx_contacts: contacts_sum as f64 / steps as f64,
        final_phalanx_contacts: scene.phalanx_contacts(),
        object_lift_m: scene.object_height()? - z_lift.unwrap_or(z0),
        squeezed_up_m: z_lift.unwrap_or(z0) - z0,
        start_joints,
        top_joints,
        finger_torques_n_m: GripperModel::default().joint_torques(GRASP_SCENE_FORCE),
    })
}

/// The task's grasp: squeeze time, s.
const ATTEMPT_SQUEEZE_S: f64 = 0.2;
/// The task's grasp: lift travel, m, and speed, m/s.
const ATTEMPT_LIFT_M: f64 = 0.15;
const ATTEMPT_LIFT_SPEED: f64 = 0.2;
/// The task's grasp: hold time, s, and the rise that counts as a lift, m.
const ATTEMPT_HOLD_S: f64 = 2.0;
const ATTEMPT_SUCCESS_M: f64 = 0.10;
/// The task's grasp: longest close, s.
const ATTEMPT_CLOSE_TIMEOUT_S: f64 = 3.0;

/// The grasp scene's arm carrying the hand through [`run_grasp`]: the palm height commanded
/// directly (no descent limit), each physics step's arm joints by IK.
struct AttemptHand {
    scene: GraspScene,
    palm_z: f64,
    lift_base: f64,
    /// Palm heights at the first step, at the start of the lift and at its top, m.
    heights: [f64; 3],
}

impl AttemptHand {
    fn step_at(&mut self, palm_z: f64) -> Result<GripperOutputs, SimError> {
        let s = &mut self.scene;
        let q = GraspScene::joints_at(&s.model, palm_z)?;
        s.arm.command(&mut s.world, &q, &[0.0; 7])?;
        let (out, _) = s.body.control(&mut s.world, &mut s.gripper)?;
        s.world.step()?;
        s.joints = q;
        Ok(out)
    }
}

impl HandCarrier for AttemptHand {
    type Error = SimError;

    fn command(&mut self, command: &GripperCommand) {
        self.scene.gripper.command(command);
    }

    fn aim(&mut self, palm_z: f64) {
        self.palm_z = palm_z;
    }

    fn stop(&mut self) {}

    fn step(&mut self) -> Result<GripperOutputs, SimError> {
        self.step_at(self.palm_z)
    }

    fn begin_lift(&mut self) {
        self.lift_base = self.palm_z;
        self.heights[1] = self.palm_z;
        self.heights[2] = self.palm_z + ATTEMPT_LIFT_M;
    }

    fn lift(&mut self, rise: f64, _speed: f64) -> Result<GripperOutputs, SimError> {
        self.palm_z = self.lift_base + rise;
        self.scene.world.set_next_phase(StepPhase::Held);
        self.step_at(self.palm_z)
    }

    fn skip_lift(&mut self, rise: f64) -> Result<bool, SimError> {
        let s = &mut self.scene;
        // A dynamic arm's joints carry velocities a reset would zero: only the kinematic arm
        // is moved by a translation.
        if s.arm.mode() != ArmMode::Kinematic {
            return Ok(false);
        }
        let z = self.lift_base + rise;
        let q = GraspScene::joints_at(&s.model, z)?;
        let delta = nalgebra::Vector3::new(0.0, 0.0, z - self.palm_z);
        s.arm.reset(&mut s.world, &q)?;
        s.body.translate(&mut s.world, &delta)?;
        s.object.translate(&mut s.world, &delta)?;
        s.joints = q;
        self.palm_z = z;
        Ok(true)
    }
}

/// The task's verdict on the attempt: the cube's rise through the hold, the hold ended early
/// once the cube is at rest in the hand as the task does.
struct AttemptWatch {
    com_start: f64,
    unsimulated: f64,
    risen_min: f64,
    drift: HoldDrift,
    profile_steps: usize,
    dt: f64,
    settled_at: Option<usize>,
}

impl GraspWatch<AttemptHand> for AttemptWatch {
    fn lift_skipped(&mut self, drift: f64) {
        self.unsimulated += drift;
    }

    fn object_in_hand(&mut self, hand: &mut AttemptHand) -> Result<Option<ObjectInHand>, SimError> {
        let s = &hand.scene;
        Ok(Some(ObjectInHand {
            com_in_palm: s.palm_pose()?.inverse() * s.object_com()?,
            hand_only: held_clear(&s.world, &s.body, &s.object),
        }))
    }

    fn squeezed(&mut self, hand: &mut AttemptHand) -> Result<bool, SimError> {
        self.com_start = hand.scene.object_com()?.z;
        Ok(true)
    }

    fn lifted(&mut self, hand: &mut AttemptHand, step: &LiftStep) -> Result<bool, SimError> {
        if !step.holding {
            return Ok(false);
        }
        let com = hand.scene.object_com()?;
        self.risen_min = self
            .risen_min
            .min(com.z - self.com_start - self.unsimulated);
        self.drift.sample(hand.scene.palm_pose()?.inverse() * com);
        let left = self.profile_steps.saturating_sub(step.index + 1);
        if let Some(drift) = self.drift.expected_drift(left as f64 * self.dt) {
            if left > 0 && self.risen_min - drift >= ATTEMPT_SUCCESS_M {
                self.risen_min -= drift;
                self.settled_at = Some(step.index + 1);
                return Ok(true);
            }
        }
        Ok(false)
    }
}

/// One grasp attempt of the grasp scene in one arm mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GraspAttemptTiming {
    /// `dynamic` or `kinematic`.
    pub mode: String,
    /// Attempts timed (the scene rebuilt for each; the times are their median).
    pub attempts: usize,
    /// Wall-clock time of one attempt (the grasp routine in the built scene), s: the median.
    pub seconds: f64,
    /// The fastest and the slowest attempt, s.
    pub seconds_range: [f64; 2],
    /// Physics steps the attempt ran.
    pub physics_steps: u64,
    /// Physics steps of the whole script (close as run, squeeze, lift, the whole hold): what a
    /// step-by-step replay of the attempt runs.
    pub script_steps: u64,
    /// Steps the fingers closed for before they stopped.
    pub close_steps: u64,
    /// Steps of the squeeze, of the lift and of the hold in the script.
    pub squeeze_steps: u64,
    /// Steps of the lift.
    pub lift_steps: u64,
    /// Steps of the hold.
    pub hold_steps: u64,
    /// Steps run with the free-air solver settings.
    pub free_air_steps: u64,
    /// Steps run with the lift and hold's solver settings.
    pub held_steps: u64,
    /// Hold steps left out because the cube was at rest in the hand.
    pub hold_steps_skipped: u64,
    /// Squeeze steps left out because the cube was at rest in the hand.
    pub squeeze_steps_skipped: u64,
    /// Lift steps left out because the cube rode at rest in the hand.
    pub lift_steps_skipped: u64,
    /// Whether the cube stayed above the success height (0.10 m) through the hold.
    pub success: bool,
    /// Rise of the cube's centre of mass when the attempt ended, m.
    pub lifted_m: f64,
    /// Arm joints at the start, at the start of the lift and at its top, rad.
    pub start_joints: [f64; 7],
    /// Arm joints at the start of the lift.
    pub lift_joints: [f64; 7],
    /// Arm joints at the top of the lift.
    pub top_joints: [f64; 7],
    /// Torque limit of finger joints 1..3 at the scene's force setting, N m.
    pub finger_torques_n_m: [f64; 3],
}

/// Runs one grasp attempt of the grasp scene in `mode` (the world built first), untimed.
fn grasp_attempt(
    config: &PhysicsConfig,
    gripper: &GripperBodyConfig,
    settled: &QuasiStatic,
    mode: ArmMode,
) -> Result<(GraspAttemptTiming, f64), SimError> {
    let scene = GraspScene::with_gripper(config, gripper, mode)?;
    // The attempt from the built scene, as MuJoCo's replay times its steps alone.
    let started = Instant::now();
    let dt = config.timestep_s;
    let steps = |t: f64| (t / dt).round().max(0.0) as usize;
    let palm_z0 = scene.palm_z0;
    let object_top = scene.object_top()?;
    let mut hand = AttemptHand {
        scene,
        palm_z: palm_z0,
        lift_base: palm_z0,
        heights: [palm_z0; 3],
    };
    let plan = GraspPlan {
        close: GripperCommand::go(GripMode::Basic, 255, 255, GRASP_SCENE_FORCE),
        settle_steps: 0,
        close_steps: steps(ATTEMPT_CLOSE_TIMEOUT_S),
        squeeze_steps: steps(ATTEMPT_SQUEEZE_S),
        lift: LiftProfile::Stepped {
            travel: ATTEMPT_LIFT_M,
            speed: ATTEMPT_LIFT_SPEED,
            lift_steps: steps(ATTEMPT_LIFT_M / ATTEMPT_LIFT_SPEED),
            hold_steps: steps(ATTEMPT_HOLD_S),
        },
        dt,
        quasi_static: *settled,
    };
    let mut watch = AttemptWatch {
        com_start: 0.0,
        unsimulated: 0.0,
        risen_min: f64::INFINITY,
        drift: HoldDrift::new(*settled, dt),
        profile_steps: plan.lift.steps(),
        dt,
        settled_at: None,
    };
    let heights = GraspHeights::over(0.0, object_top);
    // The scene's close was commanded at build time; the routine commands it again.
    let run = run_grasp(&mut hand, &plan, &heights, &mut watch)?;
    let seconds = started.elapsed().as_secs_f64();
    let close_steps = run.closing_steps.unwrap_or(plan.close_steps) as u64;
    let (squeeze, lift_steps, hold_steps) = (
        plan.squeeze_steps as u64,
        steps(ATTEMPT_LIFT_M / ATTEMPT_LIFT_SPEED) as u64,
        steps(ATTEMPT_HOLD_S) as u64,
    );
    let s = &hand.scene;
    let lifted_m = s.object_com()?.z - watch.com_start;
    let timing = GraspAttemptTiming {
        mode: mode_name(mode).into(),
        attempts: 1,
        seconds,
        seconds_range: [seconds; 2],
        physics_steps: run.physics_steps,
        script_steps: close_steps + squeeze + lift_steps + hold_steps,
        close_steps,
        squeeze_steps: squeeze,
        lift_steps,
        hold_steps,
        free_air_steps: s.world.phase_steps()[StepPhase::FreeAir.index()],
        held_steps: s.world.phase_steps()[StepPhase::Held.index()],
        hold_steps_skipped: watch
            .settled_at
            .map_or(0, |n| plan.lift.steps().saturating_sub(n) as u64),
        squeeze_steps_skipped: run.squeeze_skipped as u64,
        lift_steps_skipped: run.lift_skipped as u64,
        success: run.lifted && watch.risen_min >= ATTEMPT_SUCCESS_M,
        lifted_m,
        start_joints: GraspScene::joints_at(&s.model, hand.heights[0])?,
        lift_joints: GraspScene::joints_at(&s.model, hand.heights[1])?,
        top_joints: GraspScene::joints_at(&s.model, hand.heights[2])?,
        finger_torques_n_m: GripperModel::default().joint_torques(GRASP_SCENE_FORCE),
    };
    Ok((timing, seconds))
}

/// Times `attempts` grasp attempts of the grasp scene in `mode` (each in a fresh world) with
/// the gripper parameters `gripper` and the hold ending as `settled` says; the figures of the
/// median one. Every attempt is the same to the bit (the physics is deterministic), so only
/// the time varies.
pub fn time_grasp_attempt(
    config: &PhysicsConfig,
    gripper: &GripperBodyConfig,
    settled: &QuasiStatic,
    mode: ArmMode,
    attempts: usize,
) -> Result<GraspAttemptTiming, SimError> {
    let mut runs = Vec::with_capacity(attempts.max(1));
    for _ in 0..attempts.max(1) {
        runs.push(grasp_attempt(config, gripper, settled, mode)?);
    }
    let mut times: Vec<f64> = runs.iter().map(|r| r.1).collect();
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let mut timing = runs.swap_remove(0).0;
    timing.attempts = times.len();
    timing.seconds = median;
    timing.seconds_range = [times[0], times[times.len() - 1]];
    Ok(timing)
}

/// The scripted planner's episodes over the 24 built-in objects on one thread.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScriptedAttempts {
    /// Episodes run (one per built-in object).
    pub episodes: usize,
    /// Episodes that ended in a grasp attempt (success, missed or slipped).
    pub grasp_attempts: usize,
    /// Of those, the successes.
    pub successes: usize,
    /// Wall-clock time of all episodes, s.
    pub seconds: f64,
    /// Physics steps run in all.
    pub physics_steps: u64,
    /// Grasp attempts per wall-clock second.
    pub grasp_attempts_per_second: f64,
}

/// Runs the scripted planner for one episode of each built-in object (seed 0) on one thread,
/// with the physics parameters `config`, and counts its grasp attempts per second.
pub fn time_scripted_attempts(
    config: &PhysicsConfig,
    progress: &Progress,
) -> Result<ScriptedAttempts, Stopped<SimError>> {
    let task = TaskConfig {
        physics: config.clone(),
        ..TaskConfig::default()
    };
    let planner = ScriptedPlanner::default();
    let act = |c: &TaskConfig, o: &[f32]| planner.act(c, o);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| Stopped::Failed(SimError::Model(format!("one-thread pool: {e}"))))?;
    let started = Instant::now();
    let records = pool
        .install(|| grasp_core::task::evaluate_with_progress(&task, 1, 0, &act, progress))
        .map_err(|e| match e {
            grasp_core::task::TaskError::Cancelled(c) => Stopped::Cancelled(c),
            e => Stopped::Failed(SimError::Model(format!("scripted episodes: {e}"))),
        })?;
    let seconds = started.elapsed().as_secs_f64().max(1e-12);
    let attempted = |f: Failure| matches!(f, Failure::None | Failure::Missed | Failure::Slipped);
    let grasp_attempts = records
        .iter()
        .filter(|r| r.success || attempted(r.failure))
        .count();
    Ok(ScriptedAttempts {
        episodes: records.len(),
        grasp_attempts,
        successes: records.iter().filter(|r| r.success).count(),
        seconds,
        physics_steps: records.iter().map(|r| r.physics_steps).sum(),
        grasp_attempts_per_second: grasp_attempts as f64 / seconds,
    })
}

fn mode_name(mode: ArmMode) -> &'static str {
    match mode {
        ArmMode::Dynamic => "dynamic",
        ArmMode::Kinematic => "kinematic",
    }
}

/// Timing of one arm mode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModeTiming {
    /// `dynamic` or `kinematic`.
    pub mode: String,
    /// Wall-clock time per physics step, microseconds.
    pub us_per_step: f64,
    /// Physics steps per wall-clock second.
    pub steps_per_second: f64,
    /// Simulated seconds per wall-clock second.
    pub real_time_factor: f64,
}

/// Result of [`run_physics_benchmark`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhysicsBenchReport {
    /// Physics timestep, s.
    pub timestep_s: f64,
    /// Substeps per step.
    pub substeps: usize,
    /// PGS iterations per substep.
    pub pgs_iterations: usize,
    /// Stabilisation iterations per substep.
    pub stabilization_iterations: usize,
    /// Steps timed per mode.
    pub steps: u64,
    /// One entry per arm mode.
    pub modes: Vec<ModeTiming>,
    /// The grasp scene (arm, gripper, cube), one entry per arm mode.
    pub grasp_scene: Vec<GraspSceneTiming>,
    /// One grasp attempt of the grasp scene, one entry per arm mode.
    pub grasp_attempt: Vec<GraspAttemptTiming>,
    /// The scripted planner over the built-in objects, one thread.
    pub scripted: ScriptedAttempts,
    /// The scripted planner's grasp attempts per second (from `scripted`).
    pub grasp_attempts_per_second: f64,
}

/// Grasp attempts timed per arm mode by [`run_physics_benchmark`].
pub const ATTEMPTS_TIMED: usize = 5;

/// Times `steps` steps of the arm scene in each arm mode, and the grasp scene's script with
/// a hold of `steps - 1000` steps (at least 100) in each arm mode.
pub fn run_physics_benchmark(
    config: &PhysicsConfig,
    steps: u64,
) -> Result<PhysicsBenchReport, SimError> {
    match run_physics_benchmark_with_progress(config, steps, &Progress::new()) {
        Ok(report) => Ok(report),
        Err(Stopped::Failed(e)) => Err(e),
        Err(Stopped::Cancelled(c)) => unreachable!("nothing cancels this progress: {c}"),
    }
}

/// [`run_physics_benchmark`], counting the arm scenes' steps and the grasp scenes' hold
/// steps in `progress` and checking it every [`STEPS_PER_CHECK`] steps.
pub fn run_physics_benchmark_with_progress(
    config: &PhysicsConfig,
    steps: u64,
    progress: &Progress,
) -> Result<PhysicsBenchReport, Stopped<SimError>> {
    if !(1..=10_000_000).contains(&steps) {
        return Err(Stopped::Failed(SimError::InvalidParameter {
            field: "steps".into(),
            value: steps.to_string(),
            allowed: "1..=10000000".into(),
        }));
    }
    // The script takes about 1,000 steps before the hold; the hold makes up the rest.
    let hold_steps = steps.saturating_sub(1_000).max(100);
    progress.add_total(2 * steps + 2 * hold_steps);
    let mut modes = Vec::new();
    for mode in [ArmMode::Dynamic, ArmMode::Kinematic] {
        let mut scene = ArmScene::new(config, mode)?;
        let start = Instant::now();
        for i in 1..=steps {
            scene.step()?;
            if i.is_multiple_of(STEPS_PER_CHECK) {
                progress.advance(STEPS_PER_CHECK);
                progress.check()?;
            }
        }
        progress.advance(steps % STEPS_PER_CHECK);
        let wall = start.elapsed().as_secs_f64().max(1e-12);
        let per_step = wall / steps as f64;
        modes.push(ModeTiming {
            mode: mode_name(mode).into(),
            us_per_step: per_step * 1e6,
            steps_per_second: 1.0 / per_step,
            real_time_factor: steps as f64 * config.timestep_s / wall,
        });
    }
    let grasp_scene = [ArmMode::Kinematic, ArmMode::Dynamic]
        .into_iter()
        .map(|mode| time_grasp_scene_with_progress(config, mode, hold_steps, progress))
        .collect::<Result<Vec<_>, _>>()?;
    let mut grasp_attempt = Vec::new();
    for mode in [ArmMode::Kinematic, ArmMode::Dynamic] {
        progress.check()?;
        grasp_attempt.push(time_grasp_attempt(
            config,
            &GripperBodyConfig::default(),
            &TaskConfig::default().grasp.quasi_static,
            mode,
            ATTEMPTS_TIMED,
        )?);
    }
    let scripted = time_scripted_attempts(config, progress)?;
    Ok(PhysicsBenchReport {
        timestep_s: config.timestep_s,
        substeps: config.substeps,
        pgs_iterations: config.pgs_iterations,
        stabilization_iterations: config.stabilization_iterations,
        steps,
        modes,
        grasp_scene,
        grasp_attempt,
        grasp_attempts_per_second: scripted.grasp_attempts_per_second,
        scripted,
    })
}
