//! Physics throughput, one thread, at the configured timestep, in both arm modes:
//!
//! - the arm scene: the iiwa multibody following a smooth joint trajectory;
//! - the grasp scene (the full scene of the grasping task): the iiwa with the Robotiq 3F on
//!   its flange above the 60 mm cube on the table, scripted through a top-down grasp - close
//!   (basic mode, full speed, half force) until the fingers stop, squeeze, a 0.10 m lift along
//!   IK solutions at 0.1 m/s, and a hold - every physics step timed, with the contacts counted.
//!
//! Shared by the criterion benchmark (`benches/physics.rs`) and `trigrasp bench physics`;
//! `benches/physics_vs_mujoco.py` steps the same scenes in MuJoCo in the same run.

use std::time::Instant;

use nalgebra::{Isometry3, Point3};
use serde::Serialize;

use grasp_core::arm::{tool_down_pose, ArmModel, ConfigurationSet, Joints};
use grasp_core::gripper::{GripMode, Gripper, GripperCommand, GripperModel, MotionStatus};
use grasp_core::objects::builtin_objects;
use grasp_core::progress::Progress;
use grasp_core::sim::grasp::finger_depth;
use grasp_core::sim::gripper_body::palm_in_mount;
use grasp_core::sim::scene::resting_pose;
use grasp_core::sim::{
    ArmMode, GripperBody, GripperBodyConfig, PhysicsConfig, SimArm, SimError, SimObject, Table,
    World,
};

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
        let body = GripperBody::build_on_arm(
            &mut world,
            &arm,
            &palm_in_mount(),
            &GripperBodyConfig::default(),
        )?;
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
}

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
    Ok(PhysicsBenchReport {
        timestep_s: config.timestep_s,
        substeps: config.substeps,
        pgs_iterations: config.pgs_iterations,
        stabilization_iterations: config.stabilization_iterations,
        steps,
        modes,
        grasp_scene,
    })
}
