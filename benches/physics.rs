//! Physics benchmark: time per 2 ms step of the arm scene (the iiwa multibody moving along a
//! smooth joint trajectory) and of the grasp scene (arm, gripper and cube through a scripted
//! grasp and lift), dynamic and kinematic arm mode, one thread.
//!
//! `cargo bench -p grasp-tools --bench physics` runs the criterion benchmarks `physics/arm_dynamic`
//! and `physics/arm_kinematic` (one iteration = command + one step), then prints a summary with
//! the real-time factor (simulated time per wall-clock time) of each mode from a plain timed
//! run of 5,000 steps (`trigrasp bench physics` prints the same summary). Under
//! `cargo test --benches` each benchmark runs once and the summary uses 500 steps.

use std::hint::black_box;
use std::time::Duration;

use criterion::Criterion;
use grasp_core::sim::{ArmMode, PhysicsConfig};
use grasp_tools::benchmark::physics::{run_physics_benchmark, ArmScene, GraspPhase, GraspScene};

fn main() {
    let quick = std::env::args().any(|a| a == "--test");
    let config = PhysicsConfig::default();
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
            let mut scene = ArmScene::new(&config, mode).expect("arm scene");
            group.bench_function(name, |b| {
                b.iter(|| black_box(&mut scene).step().expect("step"))
            });
        }
        // The held cube: the state the grasping task spends most of its physics steps in.
        for (name, mode) in [
            ("grasp_hold_dynamic", ArmMode::Dynamic),
            ("grasp_hold_kinematic", ArmMode::Kinematic),
        ] {
            let mut scene = GraspScene::new(&config, mode).expect("grasp scene");
            while scene.phase() != GraspPhase::Hold {
                scene.step().expect("grasp script");
            }
            group.bench_function(name, |b| {
                b.iter(|| black_box(&mut scene).step().expect("step"))
            });
        }
        group.finish();
    }
    c.final_summary();
    let steps = if quick { 500 } else { 5_000 };
    match run_physics_benchmark(&config, steps) {
        Ok(report) => {
            println!("\nphysics summary ({steps} steps, 2 ms timestep, one thread):");
            for m in report.modes {
                println!(
                    "  arm {}: {:.1} us per step, {:.0} steps/s, real-time factor {:.0}",
                    m.mode, m.us_per_step, m.steps_per_second, m.real_time_factor
                );
            }
            for g in report.grasp_scene {
                println!(
                    "  grasp scene {}: {:.1} us per step over {} steps (close {}), real-time \
                     factor {:.0}, {} phalanges in contact at the end, cube lifted {:.3} m",
                    g.mode,
                    g.us_per_step,
                    g.steps,
                    g.close_steps,
                    g.real_time_factor,
                    g.final_phalanx_contacts,
                    g.object_lift_m
                );
            }
        }
        Err(e) => eprintln!("physics summary failed: {e}"),
    }
}
