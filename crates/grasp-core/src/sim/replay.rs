//! [`SimulatedArmReplay`]: a planned joint trajectory executed by the simulated arm, the
//! [`ArmReplay`] the arm validation report runs in physics.

use nalgebra::Isometry3;

use super::arm::{ArmMode, SimArm};
use super::config::PhysicsConfig;
use super::error::SimError;
use super::world::World;
use crate::arm::{ArmModel, ArmReplay, Joints, KinematicsError, ReplaySample, JOINT_COUNT};

/// Replays a planned joint trajectory on the simulated iiwa (base at the world origin, no
/// gripper) and reports the simulated joints and tool pose.
///
/// Each [`ArmReplay::reset`] builds a fresh world, so paths do not influence each other and a
/// replay is deterministic. Between two samples the commanded joints are interpolated linearly
/// at every physics step, with the matching constant velocity as the motors' velocity target
/// (for a cubic PTP sampled at 100 Hz the interpolation deviates from the cubic by less than
/// 1e-4 rad, and not at all at the samples).
pub struct SimulatedArmReplay {
    config: PhysicsConfig,
    mode: ArmMode,
    tool: Isometry3<f64>,
    sim: Option<(World, SimArm)>,
    last_t: f64,
    last_q: Joints,
    steps: u64,
}

fn to_kinematics(e: SimError) -> KinematicsError {
    KinematicsError::Model(format!("simulated arm: {e}"))
}

impl SimulatedArmReplay {
    /// A replay in `mode` with the physics of `config` and the tool transform of `arm`.
    pub fn new(arm: &ArmModel, config: &PhysicsConfig, mode: ArmMode) -> Result<Self, SimError> {
        config.validate()?;
        Ok(SimulatedArmReplay {
            config: config.clone(),
            mode,
            tool: *arm.tool(),
            sim: None,
            last_t: 0.0,
            last_q: [0.0; JOINT_COUNT],
            steps: 0,
        })
    }

    /// The world of the current path, once [`ArmReplay::reset`] has run.
    pub fn world(&self) -> Option<&World> {
        self.sim.as_ref().map(|(w, _)| w)
    }

    /// Physics steps taken over all paths so far.
    pub fn total_steps(&self) -> u64 {
        self.steps
    }

    fn advance(&mut self, t: f64, planned: &Joints) -> Result<ReplaySample, SimError> {
        if !t.is_finite() || t < self.last_t {
            return Err(SimError::invalid(
                "t",
                t,
                format!("a finite time >= the previous sample ({} s)", self.last_t),
            ));
        }
        let (world, arm) = self.sim.as_mut().ok_or_else(|| SimError::Fault {
            time_s: 0.0,
            reason: "sample called before reset".into(),
        })?;
        let dt = self.config.timestep_s;
        let span = t - self.last_t;
        let qd: Joints = if span > 0.0 {
            std::array::from_fn(|i| (planned[i] - self.last_q[i]) / span)
        } else {
            [0.0; JOINT_COUNT]
        };
        // Step counts from the path start, rounded, so sample times that are multiples of the
        // timestep up to rounding land on a step.
        let target_steps = (t / dt).round() as u64;
        let start = world.steps();
        while world.steps() < target_steps {
            let s = (world.steps() + 1) as f64 * dt;
            let alpha = if span > 0.0 {
                ((s - self.last_t) / span).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let q: Joints =
                std::array::from_fn(|i| self.last_q[i] + alpha * (planned[i] - self.last_q[i]));
            arm.command(world, &q, &qd)?;
            world.step()?;
        }
        self.steps += world.steps() - start;
        self.last_t = t;
        self.last_q = *planned;
        Ok(ReplaySample {
            joints: arm.joints(world)?,
            tool_pose: arm.flange_pose_in_base(world)? * self.tool,
        })
    }
}

impl ArmReplay for SimulatedArmReplay {
    fn name(&self) -> String {
        let mode = match self.mode {
            ArmMode::Dynamic => "dynamic arm, joint position motors",
            ArmMode::Kinematic => "kinematic arm",
        };
        format!(
            "simulated arm (Rapier, {mode}, {} ms step, {} substeps)",
            self.config.timestep_s * 1e3,
            self.config.substeps
        )
    }

    fn reset(&mut self, joints: &Joints) -> Result<(), KinematicsError> {
        let mut world = World::new(&self.config).map_err(to_kinematics)?;
        let arm = SimArm::build(&mut world, self.mode, &Isometry3::identity(), joints)
            .map_err(to_kinematics)?;
        self.sim = Some((world, arm));
        self.last_t = 0.0;
        self.last_q = *joints;
        Ok(())
    }

    fn sample(&mut self, t: f64, planned: &Joints) -> Result<ReplaySample, KinematicsError> {
        self.advance(t, planned).map_err(to_kinematics)
    }
}
