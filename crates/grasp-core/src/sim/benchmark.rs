//! Physics throughput: the arm scene (the iiwa multibody following a smooth joint trajectory)
//! stepped at the configured timestep on one thread, in both arm modes. Shared by the
//! criterion benchmark (`benches/physics.rs`) and `trigrasp bench physics`.

use std::time::Instant;

use nalgebra::Isometry3;
use serde::Serialize;

use super::{ArmMode, PhysicsConfig, SimArm, SimError, World};
use crate::arm::validation::home_joints;
use crate::arm::{ArmModel, Joints};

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
        let home = home_joints(&ArmModel::iiwa14())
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
    /// Steps timed per mode.
    pub steps: u64,
    /// One entry per arm mode.
    pub modes: Vec<ModeTiming>,
}

/// Times `steps` steps of the arm scene in each arm mode.
pub fn run_physics_benchmark(
    config: &PhysicsConfig,
    steps: u64,
) -> Result<PhysicsBenchReport, SimError> {
    if !(1..=10_000_000).contains(&steps) {
        return Err(SimError::InvalidParameter {
            field: "steps".into(),
            value: steps.to_string(),
            allowed: "1..=10000000".into(),
        });
    }
    let mut modes = Vec::new();
    for (name, mode) in [
        ("dynamic", ArmMode::Dynamic),
        ("kinematic", ArmMode::Kinematic),
    ] {
        let mut scene = ArmScene::new(config, mode)?;
        let start = Instant::now();
        for _ in 0..steps {
            scene.step()?;
        }
        let wall = start.elapsed().as_secs_f64().max(1e-12);
        let per_step = wall / steps as f64;
        modes.push(ModeTiming {
            mode: name.into(),
            us_per_step: per_step * 1e6,
            steps_per_second: 1.0 / per_step,
            real_time_factor: steps as f64 * config.timestep_s / wall,
        });
    }
    Ok(PhysicsBenchReport {
        timestep_s: config.timestep_s,
        substeps: config.substeps,
        steps,
        modes,
    })
}
