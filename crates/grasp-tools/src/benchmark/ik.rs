//! IK benchmark: the analytic full solve ([`ArmModel::solve`]: feasible-psi analysis, psi
//! choice and IK) against the generic numerical solver ([`ArmModel::ik_numeric`]) on the same
//! reproducible set of reachable tool poses, in the same run.
//!
//! The criterion benchmark (`cargo bench -p grasp-tools --bench ik`) and the command line
//! (`trigrasp bench ik`) both use [`reachable_poses`] and [`run_ik_benchmark`], so their figures
//! describe the same workload.

use std::fmt;
use std::hint::black_box;
use std::time::{Duration, Instant};

use nalgebra::Isometry3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use grasp_core::arm::{
    ArmModel, ConfigurationSet, Joints, KinematicsError, LmOptions, Margins, SolveOptions,
    JOINT_COUNT,
};
use grasp_core::progress::{Cancelled, Progress};

use crate::Stopped;

/// Extra distance kept from the singularity margin and from the joint limits by
/// [`reachable_poses`], radians, so every sampled pose is strictly inside the feasible region.
pub const SAMPLING_CLEARANCE: f64 = 0.01;

/// Largest pose error (metres and radians) an analytic solution may have to count as a success.
pub const ANALYTIC_POSE_TOLERANCE: f64 = 1e-9;

/// Default seed of the benchmark pose set.
pub const DEFAULT_SEED: u64 = 0x7472_6967_7261_7370; // "trigrasp"

/// The targets the analytic solve is held to.
pub mod targets {
    /// Largest mean time of the analytic full solve, microseconds per pose.
    pub const ANALYTIC_MAX_US: f64 = 5.0;
    /// Smallest ratio numerical / analytic mean time.
    pub const MIN_RATIO: f64 = 50.0;
    /// Required analytic success rate on reachable poses inside the limits.
    pub const ANALYTIC_SUCCESS_RATE: f64 = 1.0;
}

/// Allowed interval(s) of one joint for sampling: the limits shrunk by
/// [`SAMPLING_CLEARANCE`], and for the hinges q2, q4, q6 without `(-m, m)` with
/// `m = Margins::default().singularity + SAMPLING_CLEARANCE`.
fn sampling_intervals(arm: &ArmModel) -> Result<[Vec<(f64, f64)>; JOINT_COUNT], KinematicsError> {
    let hinge_margin = Margins::default().singularity + SAMPLING_CLEARANCE;
    let mut out: [Vec<(f64, f64)>; JOINT_COUNT] = Default::default();
    for (j, range) in arm.joint_limits().iter().enumerate() {
        let lower = range.lower + SAMPLING_CLEARANCE;
        let upper = range.upper - SAMPLING_CLEARANCE;
        let pieces: Vec<(f64, f64)> = if j % 2 == 1 {
            [
                (lower, upper.min(-hinge_margin)),
                (lower.max(hinge_margin), upper),
            ]
            .into_iter()
            .filter(|(a, b)| b > a)
            .collect()
        } else if upper > lower {
            vec![(lower, upper)]
        } else {
            Vec::new()
        };
        if pieces.is_empty() {
            return Err(KinematicsError::InvalidInput {
                field: format!("joint_limits[{j}]"),
                value: format!("[{}, {}]", range.lower, range.upper),
                expected: format!(
                    "a range wider than 2 x {SAMPLING_CLEARANCE} rad{}",
                    if j % 2 == 1 {
                        format!(" that reaches beyond +-{hinge_margin:.4} rad")
                    } else {
                        String::new()
                    }
                ),
            });
        }
        out[j] = pieces;
    }
    Ok(out)
}

/// `count` reproducible reachable tool poses and the joints that produce them.
///
/// Each joint vector is drawn uniformly (ChaCha8 seeded with `seed`) inside the joint limits
/// shrunk by [`SAMPLING_CLEARANCE`], rejecting draws with |q2|, |q4| or |q6| below
/// `Margins::default().singularity + SAMPLING_CLEARANCE`. So every pose is reachable inside the
/// limits, with its own configuration set and arm angle feasible under the default
/// [`SolveOptions`]. The pose is the TOOL pose ([`ArmModel::tool_pose`]).
///
/// Errors: [`KinematicsError::InvalidInput`] when the arm's limits leave nothing to sample.
pub fn reachable_poses(
    arm: &ArmModel,
    count: usize,
    seed: u64,
) -> Result<Vec<(Joints, Isometry3<f64>)>, KinematicsError> {
    let intervals = sampling_intervals(arm)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    for _ in 0..count {
        let mut q = [0.0; JOINT_COUNT];
        for (value, pieces) in q.iter_mut().zip(&intervals) {
            // Rejection sampling over the hull of the allowed pieces; the hull is at most a few
            // times the allowed measure, so this ends after a handful of draws.
            let lo = pieces[0].0;
            let hi = pieces[pieces.len() - 1].1;
            *value = loop {
                let v: f64 = rng.random_range(lo..=hi);
                if pieces.iter().any(|(a, b)| (*a..=*b).contains(&v)) {
                    break v;
                }
            };
        }
        let pose = arm.tool_pose(&q)?;
        out.push((q, pose));
    }
    Ok(out)
}

/// Settings of [`run_ik_benchmark`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IkBenchmarkConfig {
    /// Number of poses (default 10 000; allowed 1..=10 000 000).
    pub poses: usize,
    /// Seed of [`reachable_poses`] and of the warm-start perturbations.
    pub seed: u64,
    /// Timed passes per method; the best (fastest) pass is reported (default 5; allowed
    /// 1..=1000).
    pub repeats: usize,
    /// Previous joints of the analytic solve and initial guess of the cold numerical solve.
    pub home: Joints,
    /// Options of the analytic solve.
    pub solve: SolveOptions,
    /// Options of the numerical solve.
    pub lm: LmOptions,
    /// Warm start: the numerical solve also runs from the true joints with every joint moved by
    /// this many radians (random sign), clamped into the limits (default 0.1; allowed [0, 1]).
    pub warm_start_perturbation: f64,
    /// Times the analytic solve sweeps the pose set in one timed pass (default 32; allowed
    /// 1..=1000). Why: the analytic solve is far faster, so one sweep is a far shorter pass
    /// than a numerical one, and on a noisy machine the best of a few short passes finds a
    /// quiet moment more easily than the best of long ones, which inflated the ratio. 32
    /// sweeps make both passes about as long.
    #[serde(default = "default_analytic_sweeps")]
    pub analytic_sweeps: usize,
}

fn default_analytic_sweeps() -> usize {
    32
}

impl Default for IkBenchmarkConfig {
    fn default() -> Self {
        IkBenchmarkConfig {
            poses: 10_000,
            seed: DEFAULT_SEED,
            repeats: 5,
            home: ArmModel::WORKING_POSTURE,
            solve: SolveOptions::default(),
            lm: LmOptions::default(),
            warm_start_perturbation: 0.1,
            analytic_sweeps: default_analytic_sweeps(),
        }
    }
}

impl IkBenchmarkConfig {
    /// Checks every field against `arm`, naming the first one out of range.
    pub fn validate(&self, arm: &ArmModel) -> Result<(), KinematicsError> {
        if !(1..=10_000_000).contains(&self.poses) {
            return Err(KinematicsError::InvalidInput {
                field: "benchmark.poses".into(),
                value: self.poses.to_string(),
                expected: "a pose count in 1..=10000000".into(),
            });
        }
        if !(1..=1000).contains(&self.repeats) {
            return Err(KinematicsError::InvalidInput {
                field: "benchmark.repeats".into(),
                value: self.repeats.to_string(),
                expected: "a repeat count in 1..=1000".into(),
            });
        }
        if !(1..=1000).contains(&self.analytic_sweeps) {
            return Err(KinematicsError::InvalidInput {
                field: "benchmark.analytic_sweeps".into(),
                value: self.analytic_sweeps.to_string(),
                expected: "a sweep count in 1..=1000".into(),
            });
        }
        let p = self.warm_start_perturbation;
        if !(p.is_finite() && (0.0..=1.0).contains(&p)) {
            return Err(KinematicsError::InvalidInput {
                field: "benchmark.warm_start_perturbation".into(),
                value: format!("{p}"),
                expected: "an angle in [0, 1] rad".into(),
            });
        }
        if let Some(j) = self.home.iter().position(|v| !v.is_finite()) {
            return Err(KinematicsError::InvalidInput {
                field: format!("benchmark.home[{j}]"),
                value: format!("{}", self.home[j]),
                expected: "a finite number".into(),
            });
        }
        arm.check_joints(&self.home, 0.0)?;
        // The analytic solver needs the arm angle of home.
        arm.arm_angle(&self.home)?;
        self.lm.validate()
    }
}

/// Timing and success of one method in [`IkBenchmarkReport`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MethodReport {
    /// Short name, e.g. `analytic_full_solve`.
    pub name: String,
    /// What was run and what counts as a success.
    pub description: String,
    /// Mean wall time per pose of the fastest pass, nanoseconds.
    pub mean_ns_per_pose: f64,
    /// The same in microseconds.
    pub mean_us_per_pose: f64,
    /// Mean wall time per pose of the slowest pass, nanoseconds (spread of the passes).
    pub worst_pass_ns_per_pose: f64,
    /// Mean wall time per pose of the median pass, nanoseconds: on a noisy machine the best
    /// pass is the solver's own cost, the median shows how much the noise moved it.
    pub median_pass_ns_per_pose: f64,
    /// Poses solved successfully.
    pub successes: usize,
    /// Poses not solved.
    pub failures: usize,
    /// `successes / poses`.
    pub success_rate: f64,
    /// Mean LM iterations per pose (numerical methods only).
    pub mean_iterations: Option<f64>,
}

/// Result of [`run_ik_benchmark`] (serialisable for `trigrasp bench ik --json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IkBenchmarkReport {
    /// The settings used.
    pub config: IkBenchmarkConfig,
    /// Number of poses every method solved.
    pub pose_count: usize,
    /// Analytic full solve from `home`.
    pub analytic: MethodReport,
    /// Numerical LM from `home` (cold start).
    pub numerical: MethodReport,
    /// Numerical LM from the true joints perturbed by `warm_start_perturbation` (warm start).
    pub numerical_warm_start: MethodReport,
    /// Mean time ratio numerical (cold start) / analytic.
    pub ratio_numerical_over_analytic: f64,
    /// Mean time ratio numerical warm start / analytic.
    pub ratio_warm_start_over_analytic: f64,
    /// The ratio numerical (cold start) / analytic of the median passes.
    pub ratio_of_median_passes: f64,
    /// Largest position error of the analytic solutions that returned joints, metres.
    pub analytic_max_position_error_m: f64,
    /// Largest rotation error of the analytic solutions that returned joints, radians.
    pub analytic_max_rotation_error_rad: f64,
    /// Analytic solutions that left the configuration set of `home`.
    pub analytic_cs_switches: usize,
    /// Whether the analytic solve meets its targets ([`targets`]): time per pose,
    /// ratio against the cold numerical solve and success rate.
    pub meets_targets: bool,
}

struct Pass {
    elapsed: Vec<Duration>,
}

impl Pass {
    fn new() -> Self {
        Pass {
            elapsed: Vec::new(),
        }
    }

    fn record(&mut self, elapsed: Duration) {
        self.elapsed.push(elapsed);
    }

    fn best(&self) -> Duration {
        self.elapsed.iter().copied().min().unwrap_or_default()
    }

    fn worst(&self) -> Duration {
        self.elapsed.iter().copied().max().unwrap_or_default()
    }

    /// The middle pass (the slower of the two middle ones for an even count).
    fn median(&self) -> Duration {
        let mut sorted = self.elapsed.clone();
        sorted.sort_unstable();
        sorted.get(sorted.len() / 2).copied().unwrap_or_default()
    }
}

fn per_pose_ns(d: Duration, poses: usize) -> f64 {
    d.as_secs_f64() * 1e9 / poses as f64
}

/// Runs the benchmark: builds [`reachable_poses`]`(arm, config.poses, config.seed)`, then times
/// three methods on them in the same run, their passes interleaved (analytic, numerical cold,
/// numerical warm, repeated `config.repeats` times), and keeps the best pass of each (and the
/// median and slowest). An analytic pass sweeps the poses `config.analytic_sweeps` times, so
/// that its passes last about as long as the numerical ones.
///
/// * analytic: `arm.solve(pose, home, solve_options)`; success = `Ok`, the tool pose of the
///   joints within [`ANALYTIC_POSE_TOLERANCE`] of the target and the joints inside the limits;
/// * numerical: `arm.ik_numeric(pose, home, lm_options)`; success = converged to the LM
///   tolerance (1e-10 m and rad by default) inside the limits;
/// * numerical warm start: the same from the true joints with each joint moved by
///   `warm_start_perturbation` (random sign).
///
/// Success is checked in an untimed pass. Errors: [`KinematicsError::InvalidInput`] for an
/// invalid configuration.
pub fn run_ik_benchmark(
    arm: &ArmModel,
    config: &IkBenchmarkConfig,
) -> Result<IkBenchmarkReport, KinematicsError> {
    match run_ik_benchmark_with_progress(arm, config, &Progress::new()) {
        Ok(report) => Ok(report),
        Err(Stopped::Failed(e)) => Err(e),
        Err(Stopped::Cancelled(c)) => unreachable!("nothing cancels this progress: {c}"),
    }
}

/// [`run_ik_benchmark`], counting its passes (three per repeat, and the three of the
/// verification) in `progress` and checking it before each: once it is cancelled the run
/// returns [`Stopped::Cancelled`] at the end of the pass in flight.
pub fn run_ik_benchmark_with_progress(
    arm: &ArmModel,
    config: &IkBenchmarkConfig,
    progress: &Progress,
) -> Result<IkBenchmarkReport, Stopped<KinematicsError>> {
    config.validate(arm)?;
    progress.add_total(3 * config.repeats as u64 + 3);
    let poses = reachable_poses(arm, config.poses, config.seed)?;
    let n = poses.len();
    let home = config.home;
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x5741_524d); // "WARM"
    let limits = arm.joint_limits();
    let warm_starts: Vec<Joints> = poses
        .iter()
        .map(|(q, _)| {
            let mut start = *q;
            for (v, r) in start.iter_mut().zip(limits) {
                let sign = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
                *v = (*v + sign * config.warm_start_perturbation).clamp(r.lower, r.upper);
            }
            start
        })
        .collect();

    let mut analytic_pass = Pass::new();
    let mut numerical_pass = Pass::new();
    let mut warm_pass = Pass::new();
    let pass_done = || -> Result<(), Cancelled> {
        progress.advance(1);
        progress.check()
    };
    for _ in 0..config.repeats {
        progress.check()?;
        let start = Instant::now();
        for _ in 0..config.analytic_sweeps {
            for (_, pose) in &poses {
                let _ = black_box(arm.solve(black_box(pose), black_box(&home), &config.solve));
            }
        }
        analytic_pass.record(start.elapsed() / config.analytic_sweeps as u32);
        pass_done()?;

        let start = Instant::now();
        for (_, pose) in &poses {
            let _ = black_box(arm.ik_numeric(black_box(pose), black_box(&home), &config.lm));
        }
        numerical_pass.record(start.elapsed());
        pass_done()?;

        let start = Instant::now();
        for ((_, pose), initial) in poses.iter().zip(&warm_starts) {
            let _ = black_box(arm.ik_numeric(black_box(pose), black_box(initial), &config.lm));
        }
        warm_pass.record(start.elapsed());
        progress.advance(1);
    }
    progress.check()?;

    // Untimed verification pass.
    let home_cs = ConfigurationSet::of_joints(&home);
    let mut analytic_ok = 0;
    let mut cs_switches = 0;
    let mut max_position: f64 = 0.0;
    let mut max_rotation: f64 = 0.0;
    for (_, pose) in &poses {
        let Ok(solution) = arm.solve(pose, &home, &config.solve) else {
            continue;
        };
        if solution.cs != home_cs {
            cs_switches += 1;
        }
        let Ok((p, r)) = arm.tool_pose_error(&solution.joints, pose) else {
            continue;
        };
        max_position = max_position.max(p);
        max_rotation = max_rotation.max(r);
        if p <= ANALYTIC_POSE_TOLERANCE
            && r <= ANALYTIC_POSE_TOLERANCE
            && arm.check_joints(&solution.joints, 0.0).is_ok()
        {
            analytic_ok += 1;
        }
    }
    pass_done()?;
    let numeric_outcome = |starts: &[Joints]| {
        let mut ok = 0;
        let mut iterations = 0usize;
        for ((_, pose), initial) in poses.iter().zip(starts) {
            if let Ok(result) = arm.ik_numeric(pose, initial, &config.lm) {
                iterations += result.iterations;
                if result.converged && arm.check_joints(&result.joints, 0.0).is_ok() {
                    ok += 1;
                }
            }
        }
        (ok, iterations as f64 / n as f64)
    };
    let (numerical_ok, numerical_iterations) = numeric_outcome(&vec![home; n]);
    pass_done()?;
    let (warm_ok, warm_iterations) = numeric_outcome(&warm_starts);
    progress.advance(1);

    let method = |name: &str,
                  description: String,
                  pass: &Pass,
                  successes: usize,
                  iterations: Option<f64>| {
        let ns = per_pose_ns(pass.best(), n);
        MethodReport {
            name: name.into(),
            description,
            mean_ns_per_pose: ns,
            mean_us_per_pose: ns * 1e-3,
            worst_pass_ns_per_pose: per_pose_ns(pass.worst(), n),
            median_pass_ns_per_pose: per_pose_ns(pass.median(), n),
            successes,
            failures: n - successes,
            success_rate: successes as f64 / n as f64,
            mean_iterations: iterations,
        }
    };
    let tol = config.lm.tolerance;
    let analytic = method(
        "analytic_full_solve",
        format!(
            "ArmModel::solve from home (feasible-psi analysis, psi choice, IK, \
             configuration-set fallback); success: Ok, tool pose within \
             {ANALYTIC_POSE_TOLERANCE:e} m / rad, joints inside the limits"
        ),
        &analytic_pass,
        analytic_ok,
        None,
    );
    let numerical = method(
        "numerical_lm",
        format!(
            "Levenberg-Marquardt (geometric Jacobian, Nielsen damping, steps clamped into the \
             limits) from home, at most {} iterations; success: converged to {tol:e} m and rad",
            config.lm.max_iterations
        ),
        &numerical_pass,
        numerical_ok,
        Some(numerical_iterations),
    );
    let numerical_warm_start = method(
        "numerical_lm_warm_start",
        format!(
            "the same Levenberg-Marquardt started from the TRUE joints with every joint moved \
             by {} rad (random sign); success: converged to {tol:e} m and rad",
            config.warm_start_perturbation
        ),
        &warm_pass,
        warm_ok,
        Some(warm_iterations),
    );
    let ratio = numerical.mean_ns_per_pose / analytic.mean_ns_per_pose;
    let warm_ratio = numerical_warm_start.mean_ns_per_pose / analytic.mean_ns_per_pose;
    let median_ratio = numerical.median_pass_ns_per_pose / analytic.median_pass_ns_per_pose;
    let meets_targets = analytic.mean_us_per_pose < targets::ANALYTIC_MAX_US
        && ratio >= targets::MIN_RATIO
        && analytic.success_rate >= targets::ANALYTIC_SUCCESS_RATE;
    Ok(IkBenchmarkReport {
        config: *config,
        pose_count: n,
        analytic,
        numerical,
        numerical_warm_start,
        ratio_numerical_over_analytic: ratio,
        ratio_warm_start_over_analytic: warm_ratio,
        ratio_of_median_passes: median_ratio,
        analytic_max_position_error_m: max_position,
        analytic_max_rotation_error_rad: max_rotation,
        analytic_cs_switches: cs_switches,
        meets_targets,
    })
}

impl fmt::Display for IkBenchmarkReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "IK benchmark: {} reachable tool poses (seed {:#x}), best of {} passes (an analytic \
             pass sweeps the poses {} times), home {:?}",
            self.pose_count,
            self.config.seed,
            self.config.repeats,
            self.config.analytic_sweeps,
            self.config.home
        )?;
        for m in [&self.analytic, &self.numerical, &self.numerical_warm_start] {
            write!(
                f,
                "  {:<24} {:>10.3} us/pose (median pass {:>9.3}, slowest {:>9.3})  success {:>6}/{} = {:>7.3} %",
                m.name,
                m.mean_us_per_pose,
                m.median_pass_ns_per_pose * 1e-3,
                m.worst_pass_ns_per_pose * 1e-3,
                m.successes,
                self.pose_count,
                100.0 * m.success_rate
            )?;
            if let Some(it) = m.mean_iterations {
                write!(f, "  mean iterations {it:.1}")?;
            }
            writeln!(f)?;
        }
        writeln!(
            f,
            "  ratio numerical_lm / analytic_full_solve            = {:.1}x",
            self.ratio_numerical_over_analytic
        )?;
        writeln!(
            f,
            "  ratio numerical_lm_warm_start / analytic_full_solve = {:.1}x",
            self.ratio_warm_start_over_analytic
        )?;
        writeln!(
            f,
            "  ratio of the median passes, numerical_lm / analytic = {:.1}x",
            self.ratio_of_median_passes
        )?;
        writeln!(
            f,
            "  analytic max pose error {:.3e} m, {:.3e} rad; configuration-set switches {}",
            self.analytic_max_position_error_m,
            self.analytic_max_rotation_error_rad,
            self.analytic_cs_switches
        )?;
        write!(
            f,
            "  targets (analytic < {} us/pose, ratio >= {}x, analytic success 100 %): {}",
            targets::ANALYTIC_MAX_US,
            targets::MIN_RATIO,
            if self.meets_targets { "met" } else { "NOT met" }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasp_core::arm::numeric_ik::pose_error;
    use grasp_core::arm::{ArmParameters, JointRange, PsiParametrisation};

    #[test]
    fn counts_its_passes_and_stops_when_cancelled() {
        let arm = ArmModel::iiwa14();
        let config = IkBenchmarkConfig {
            poses: 50,
            repeats: 2,
            ..IkBenchmarkConfig::default()
        };
        let progress = Progress::new();
        run_ik_benchmark_with_progress(&arm, &config, &progress).unwrap();
        assert_eq!((progress.done(), progress.total()), (9, 9));
        let cancelled = Progress::new();
        cancelled.cancel();
        match run_ik_benchmark_with_progress(&arm, &config, &cancelled) {
            Err(Stopped::Cancelled(c)) => assert_eq!((c.done, c.total), (0, 9)),
            other => panic!("expected a cancel, got {other:?}"),
        }
    }

    #[test]
    fn poses_are_reproducible_and_inside_the_sampling_region() {
        let arm = ArmModel::iiwa14();
        let a = reachable_poses(&arm, 200, 7).unwrap();
        let b = reachable_poses(&arm, 200, 7).unwrap();
        let c = reachable_poses(&arm, 200, 8).unwrap();
        assert_eq!(a.len(), 200);
        assert_eq!(a, b);
        assert_ne!(a, c);
        let m = Margins::default().singularity + SAMPLING_CLEARANCE;
        for (q, pose) in &a {
            arm.check_joints(q, SAMPLING_CLEARANCE).unwrap();
            assert!([q[1], q[3], q[5]].iter().all(|v| v.abs() >= m), "{q:?}");
            let (p, r) = pose_error(&arm.tool_pose(q).unwrap(), pose);
            assert!(p == 0.0 && r <= 1e-15, "{p:e} {r:e}");
            assert!(PsiParametrisation::joints_feasible(
                &arm,
                q,
                &Margins::default()
            ));
        }
        assert!(reachable_poses(&arm, 0, 1).unwrap().is_empty());
    }

    #[test]
    fn analytic_solve_succeeds_on_every_reachable_pose() {
        let arm = ArmModel::iiwa14();
        let options = SolveOptions::default();
        for (i, (q, pose)) in reachable_poses(&arm, 500, DEFAULT_SEED)
            .unwrap()
            .iter()
            .enumerate()
        {
            let solution = arm
                .solve(pose, &ArmModel::WORKING_POSTURE, &options)
                .unwrap_or_else(|e| panic!("pose {i} from {q:?}: {e}"));
            arm.check_joints(&solution.joints, 0.0).unwrap();
            let (p, r) = arm.tool_pose_error(&solution.joints, pose).unwrap();
            assert!(
                p <= ANALYTIC_POSE_TOLERANCE && r <= ANALYTIC_POSE_TOLERANCE,
                "pose {i}: {p:e} m, {r:e} rad"
            );
        }
    }

    #[test]
    fn report_counts_are_consistent() {
        let arm = ArmModel::iiwa14();
        let config = IkBenchmarkConfig {
            poses: 50,
            repeats: 3,
            ..IkBenchmarkConfig::default()
        };
        let report = run_ik_benchmark(&arm, &config).unwrap();
        assert_eq!(report.pose_count, 50);
        assert_eq!(report.analytic.successes, 50);
        assert!(report.analytic_max_position_error_m <= ANALYTIC_POSE_TOLERANCE);
        for m in [
            &report.analytic,
            &report.numerical,
            &report.numerical_warm_start,
        ] {
            assert_eq!(m.successes + m.failures, 50);
            assert!(m.mean_ns_per_pose > 0.0);
            assert!(m.mean_ns_per_pose <= m.median_pass_ns_per_pose);
            assert!(m.median_pass_ns_per_pose <= m.worst_pass_ns_per_pose);
        }
        // From 0.1 rad away LM must find the pose nearly always.
        assert!(report.numerical_warm_start.success_rate >= 0.9, "{report}");
        let json = serde_json::to_string(&report).unwrap();
        assert!(json.contains("ratio_numerical_over_analytic"));
        assert!(json.contains("ratio_of_median_passes"));
        assert!(report.to_string().contains("numerical_lm_warm_start"));
    }

    #[test]
    fn invalid_configuration_is_refused_by_name() {
        let arm = ArmModel::iiwa14();
        let base = IkBenchmarkConfig::default();
        let cases = [
            (IkBenchmarkConfig { poses: 0, ..base }, "benchmark.poses"),
            (
                IkBenchmarkConfig { repeats: 0, ..base },
                "benchmark.repeats",
            ),
            (
                IkBenchmarkConfig {
                    analytic_sweeps: 1001,
                    ..base
                },
                "benchmark.analytic_sweeps",
            ),
            (
                IkBenchmarkConfig {
                    warm_start_perturbation: f64::NAN,
                    ..base
                },
                "benchmark.warm_start_perturbation",
            ),
            (
                IkBenchmarkConfig {
                    home: [0.0, 0.5, 0.0, f64::INFINITY, 0.0, 0.0, 0.0],
                    ..base
                },
                "benchmark.home[3]",
            ),
            (
                IkBenchmarkConfig {
                    lm: LmOptions {
                        max_iterations: 0,
                        ..LmOptions::default()
                    },
                    ..base
                },
                "lm_options.max_iterations",
            ),
        ];
        for (config, field) in cases {
            let err = run_ik_benchmark(&arm, &config).unwrap_err();
            assert!(
                matches!(&err, KinematicsError::InvalidInput { field: f, .. } if f == field),
                "{field}: {err}"
            );
        }
        let outside = IkBenchmarkConfig {
            home: [0.0, 3.0, 0.0, -1.0, 0.0, 0.0, 0.0],
            ..base
        };
        assert!(matches!(
            run_ik_benchmark(&arm, &outside),
            Err(KinematicsError::JointLimit { joint: 2, .. })
        ));
    }

    #[test]
    fn arm_without_room_to_sample_is_refused() {
        let mut params = ArmParameters::iiwa14();
        params.joint_limits[3] = JointRange::symmetric(0.02);
        let arm = ArmModel::new(params).unwrap();
        let err = reachable_poses(&arm, 10, 1).unwrap_err();
        assert!(
            matches!(&err, KinematicsError::InvalidInput { field, .. } if field == "joint_limits[3]"),
            "{err}"
        );
    }
}
