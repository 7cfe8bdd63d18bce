//! IK benchmark: analytic full solve (feasible-psi analysis + psi choice + IK) against a generic
//! Levenberg-Marquardt IK on the same 10 000 reachable tool poses.
//!
//! `cargo bench -p grasp-tools --bench ik` runs two criterion benchmarks, `ik/analytic_full_solve`
//! and `ik/numerical_lm` (one criterion iteration = one pose, cycling through the set), then
//! prints the summary of `run_ik_benchmark` (times, ratio and success rates, measured in the
//! same run). Under `cargo test --benches` (or `-- --test`) each benchmark runs once and the
//! summary uses a small pose set.

use std::hint::black_box;
use std::time::Duration;

use criterion::Criterion;
use grasp_core::arm::ArmModel;
use grasp_tools::benchmark::ik::{reachable_poses, run_ik_benchmark, IkBenchmarkConfig};

fn benchmarks(c: &mut Criterion, arm: &ArmModel, config: &IkBenchmarkConfig) {
    let poses = match reachable_poses(arm, config.poses, config.seed) {
        Ok(poses) => poses,
        Err(e) => {
            eprintln!("cannot build the benchmark poses: {e}");
            std::process::exit(1);
        }
    };
    let n = poses.len();
    let home = config.home;
    let mut group = c.benchmark_group("ik");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    group.bench_function("analytic_full_solve", |b| {
        let mut i = 0;
        b.iter(|| {
            let pose = &poses[i].1;
            i = (i + 1) % n;
            arm.solve(black_box(pose), black_box(&home), &config.solve)
        })
    });
    group.bench_function("numerical_lm", |b| {
        let mut i = 0;
        b.iter(|| {
            let pose = &poses[i].1;
            i = (i + 1) % n;
            arm.ik_numeric(black_box(pose), black_box(&home), &config.lm)
        })
    });
    group.finish();
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let has = |flag: &str| args.iter().any(|a| a == flag);
    // Criterion's own rule: without `--bench`, or with `--test`, it only checks that each
    // benchmark runs; keep the summary small then too.
    let full = has("--bench") && !has("--test");
    let arm = ArmModel::iiwa14();
    let config = if full {
        IkBenchmarkConfig::default()
    } else {
        IkBenchmarkConfig {
            poses: 200,
            repeats: 1,
            ..IkBenchmarkConfig::default()
        }
    };

    let mut criterion = Criterion::default().configure_from_args();
    benchmarks(&mut criterion, &arm, &config);
    criterion.final_summary();
    if has("--list") {
        return;
    }

    match run_ik_benchmark(&arm, &config) {
        Ok(report) => println!("\n{report}"),
        Err(e) => {
            eprintln!("IK benchmark failed: {e}");
            std::process::exit(1);
        }
    }
}
