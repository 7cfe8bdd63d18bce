//! Physics benchmark: time per 2 ms step of the arm scene (the iiwa multibody moving along a
//! smooth joint trajectory), dynamic and kinematic arm mode, one thread.
//!
//! `cargo bench -p grasp-core --bench physics` runs the criterion benchmarks `physics/arm_dynamic`
//! and `physics/arm_kinematic` (one iteration = command + one step), then prints a summary with
//! the real-time factor (simulated time per wall-clock time) of each mode from a plain timed
//! run of 5,000 steps. Under `cargo test --benches` each benchmark runs once and the summary
//! uses 500 steps.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use grasp_core::arm::validation::home_joints;
use grasp_core::arm::{ArmModel, Joints};
use grasp_core::sim::{ArmMode, PhysicsConfig, SimArm, World};
use nalgebra::Isometry3;

struct Scene {
    world: World,
    arm: SimArm,
    home: Joints,
    k: u64,
}

impl Scene {
    fn new(mode: ArmMode) -> Scene {
        let home = home_joints(&ArmModel::iiwa14()).expect("home joints");
        let mut world = World::new(&PhysicsConfig::default()).expect("world");
        let arm = SimArm::build(&mut world, mode, &Isometry3::identity(), &home).expect("arm");
        Scene {
            world,
            arm,
            home,
            k: 0,
        }
    }

    /// One control cycle: a new target on a slow sinusoid in every joint, one physics step.
    fn step(&mut self) {
        self.k += 1;
        let t = self.k as f64 * self.world.config().timestep_s;
        let w = |i: usize| 0.5 + 0.1 * i as f64;
        let q: Joints = std::array::from_fn(|i| self.home[i] + 0.3 * (w(i) * t).sin());
        let qd: Joints = std::array::from_fn(|i| 0.3 * w(i) * (w(i) * t).cos());
        self.arm.command(&mut self.world, &q, &qd).expect("command");
        self.world.step().expect("step");
    }
}

fn summary(steps: u64) {
    println!("\nphysics summary ({steps} steps, 2 ms timestep, one thread):");
    for mode in [ArmMode::Dynamic, ArmMode::Kinematic] {
        let mut scene = Scene::new(mode);
        let start = Instant::now();
        for _ in 0..steps {
            scene.step();
        }
        let wall = start.elapsed().as_secs_f64();
        let per_step = wall / steps as f64;
        let simulated = steps as f64 * scene.world.config().timestep_s;
        println!(
            "  arm {mode:?}: {:.1} us per step, {:.0} steps/s, real-time factor {:.0}",
            per_step * 1e6,
            1.0 / per_step,
            simulated / wall
        );
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--test");
    let mut c = Criterion::default().configure_from_args();
    {
        let mut group = c.benchmark_group("physics");
        group
            .sample_size(20)
            .warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(3));
        for (name, mode) in [
            ("arm_dynamic", ArmMode::Dynamic),
            ("arm_kinematic", ArmMode::Kinematic),
        ] {
            let mut scene = Scene::new(mode);
            group.bench_function(name, |b| b.iter(|| black_box(&mut scene).step()));
        }
        group.finish();
    }
    c.final_summary();
    summary(if quick { 500 } else { 5_000 });
}
