//! Kinematics of the iiwa 14: IK round trips, feasible arm angles against a brute-force scan,
//! redundancy resolution and error handling.

use std::f64::consts::PI;

use grasp_core::arm::{
    pose_from_matrix, tool_down_pose, ArmModel, ConfigurationSet, Joints, KinematicsError, Margins,
    PsiParametrisation, PsiPolicy, SolveOptions,
};
use nalgebra::{Isometry3, Matrix4, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// A random joint vector inside the limits whose configuration set is `cs`.
fn random_joints_in(arm: &ArmModel, rng: &mut ChaCha8Rng, cs: ConfigurationSet) -> Joints {
    let limits = arm.joint_limits();
    let mut q: Joints = std::array::from_fn(|i| rng.random_range(limits[i].lower..limits[i].upper));
    for (joint, sign) in [(1, cs.shoulder()), (3, cs.elbow()), (5, cs.wrist())] {
        q[joint] = sign * rng.random_range(0.0..limits[joint].upper);
    }
    q
}

fn rotation_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation)
}

fn position_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    (a.translation.vector - b.translation.vector).norm()
}

#[test]
fn ik_round_trip_100k_all_configuration_sets() {
    let arm = ArmModel::iiwa14();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let sets = ConfigurationSet::all();
    let (mut worst_joint, mut worst_position, mut worst_rotation) = (0.0f64, 0.0f64, 0.0f64);
    let mut per_set = [0usize; 8];
    for i in 0..100_000 {
        let cs = sets[i % 8];
        let q = random_joints_in(&arm, &mut rng, cs);
        let pose = arm.tool_pose(&q).unwrap();
        let (found_cs, psi) = arm.arm_angle(&q).unwrap();
        assert_eq!(found_cs, cs, "configuration set of {q:?}");
        let back = arm
            .ik(&pose, cs, psi)
            .unwrap_or_else(|e| panic!("IK failed for {q:?} (psi {psi}): {e}"));
        let joint_error = q
            .iter()
            .zip(&back)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let replay = arm.tool_pose(&back).unwrap();
        worst_joint = worst_joint.max(joint_error);
        worst_position = worst_position.max(position_error(&pose, &replay));
        worst_rotation = worst_rotation.max(rotation_error(&pose, &replay));
        assert!(joint_error < 1e-9, "joints {q:?} came back as {back:?}");
        per_set[cs.index() as usize] += 1;
    }
    println!(
        "round trip: max joint error {worst_joint:.3e} rad, position {worst_position:.3e} m, rotation {worst_rotation:.3e} rad"
    );
    assert!(worst_position < 1e-10, "position error {worst_position}");
    assert!(worst_rotation < 1e-10, "rotation error {worst_rotation}");
    assert!(per_set.iter().all(|&n| n == 12_500));
}

/// Brute-force feasibility of one arm angle, straight from the joints.
fn scan_feasible(arm: &ArmModel, param: &PsiParametrisation, psi: f64, margins: &Margins) -> bool {
    match param.joints_at(psi) {
        Ok(q) => PsiParametrisation::joints_feasible(arm, &q, margins),
        Err(_) => false,
    }
}

#[test]
fn feasible_psi_matches_brute_force_scan_on_10k_poses() {
    const STEP: f64 = 1e-4;
    // Scan points this close to an interval end may go either way.
    const END_TOLERANCE: f64 = 1e-7;
    let arm = ArmModel::iiwa14();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let margin_sets = [
        Margins::default(),
        Margins {
            joint_limit: 0.05,
            singularity: 0.1,
        },
        Margins {
            joint_limit: 0.0,
            singularity: 0.0,
        },
    ];
    let cases: Vec<(Joints, Margins)> = (0..10_000)
        .map(|i| {
            let cs = ConfigurationSet::all()[i % 8];
            (random_joints_in(&arm, &mut rng, cs), margin_sets[i % 3])
        })
        .collect();
    let steps = (2.0 * PI / STEP).ceil() as usize;
    let outcome: Vec<(usize, usize, f64, bool)> = cases
        .par_iter()
        .map(|(q, margins)| {
            let cs = ConfigurationSet::of_joints(q);
            let flange = arm.flange_pose(q).unwrap();
            let param = PsiParametrisation::new(&arm, &flange, cs).unwrap();
            let feasible = param.feasible_psi(&arm, margins);
            let near_end = |psi: f64| {
                feasible.intervals.iter().any(|i| {
                    let d_lo = grasp_core::arm::PsiInterval {
                        lower: i.lower - END_TOLERANCE,
                        upper: i.lower + END_TOLERANCE,
                    };
                    let d_hi = grasp_core::arm::PsiInterval {
                        lower: i.upper - END_TOLERANCE,
                        upper: i.upper + END_TOLERANCE,
                    };
                    d_lo.contains(psi) || d_hi.contains(psi)
                })
            };
            let mut missed = 0; // scan feasible, outside every interval
            let mut false_feasible = 0; // inside an interval, scan infeasible
            for k in 0..steps {
                let psi = -PI + k as f64 * STEP;
                let scan = scan_feasible(&arm, &param, psi, margins);
                let analytic = feasible.contains(psi);
                if scan != analytic && !near_end(psi) {
                    if scan {
                        missed += 1;
                    } else {
                        false_feasible += 1;
                    }
                }
            }
            // The arm angle of the original joints must be feasible when the joints are.
            let (_, psi0) = arm.arm_angle(q).unwrap();
            let own_psi_ok =
                !PsiParametrisation::joints_feasible(&arm, q, margins) || feasible.contains(psi0);
            (missed, false_feasible, feasible.total_width(), own_psi_ok)
        })
        .collect();
    let missed: usize = outcome.iter().map(|o| o.0).sum();
    let false_feasible: usize = outcome.iter().map(|o| o.1).sum();
    let own_psi_failures = outcome.iter().filter(|o| !o.3).count();
    let empty = outcome.iter().filter(|o| o.2 == 0.0).count();
    println!(
        "feasible psi: {} poses x {steps} scan points; missed {missed}, false feasible {false_feasible}, \
         own psi outside intervals {own_psi_failures}, poses with no feasible psi {empty}",
        cases.len()
    );
    assert_eq!(missed, 0);
    assert_eq!(false_feasible, 0);
    assert_eq!(own_psi_failures, 0);
}

#[test]
fn solve_nearest_feasible_keeps_the_current_configuration() {
    let arm = ArmModel::iiwa14();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let options = SolveOptions {
        policy: PsiPolicy::NearestFeasible,
        ..SolveOptions::default()
    };
    let mut checked = 0;
    for i in 0..2000 {
        let q = random_joints_in(&arm, &mut rng, ConfigurationSet::all()[i % 8]);
        if !PsiParametrisation::joints_feasible(&arm, &q, &options.margins) {
            continue;
        }
        let pose = arm.tool_pose(&q).unwrap();
        let solution = arm.solve(&pose, &q, &options).unwrap();
        assert!(!solution.cs_switched);
        assert!(!solution.psi_changed, "{q:?}: psi moved");
        for (a, b) in q.iter().zip(&solution.joints) {
            assert!((a - b).abs() < 1e-9);
        }
        checked += 1;
    }
    assert!(checked > 1500);
}

#[test]
fn solve_midpoint_is_inside_limits_and_reaches_the_pose() {
    let arm = ArmModel::iiwa14();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let options = SolveOptions::default();
    let mut switched = 0;
    for i in 0..5000 {
        let target = random_joints_in(&arm, &mut rng, ConfigurationSet::all()[i % 8]);
        let previous = random_joints_in(&arm, &mut rng, ConfigurationSet::all()[(i / 8) % 8]);
        let pose = arm.tool_pose(&target).unwrap();
        let Ok(solution) = arm.solve(&pose, &previous, &options) else {
            // Only poses whose every configuration set is infeasible may fail.
            for cs in ConfigurationSet::all() {
                let f = arm.feasible_psi(&pose, cs, &options.margins).unwrap();
                assert!(f.is_empty(), "solve failed although {cs} has psi {f:?}");
            }
            continue;
        };
        arm.check_joints(&solution.joints, 0.0).unwrap();
        let reached = arm.tool_pose(&solution.joints).unwrap();
        assert!(position_error(&pose, &reached) < 1e-10);
        assert!(rotation_error(&pose, &reached) < 1e-10);
        let feasible = arm
            .feasible_psi(&pose, solution.cs, &options.margins)
            .unwrap();
        let interval = feasible.interval_for(solution.previous_psi).unwrap();
        if !feasible.is_full_circle() && !solution.cs_switched {
            // Compared on the circle: a midpoint at the +-pi seam may come out as either end.
            let apart = (interval.midpoint() - solution.psi).rem_euclid(std::f64::consts::TAU);
            assert!(
                apart.min(std::f64::consts::TAU - apart) < 1e-12,
                "pose {i}: psi {} but the midpoint is {}",
                solution.psi,
                interval.midpoint()
            );
        }
        switched += usize::from(solution.cs_switched);
    }
    assert!(
        switched > 0,
        "random previous joints should sometimes force a switch"
    );
}

#[test]
fn cs_fallback_only_when_allowed() {
    let arm = ArmModel::iiwa14();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let margins = Margins::default();
    // Find a pose that the previous joints' configuration set cannot reach.
    for i in 0..10_000 {
        let target = random_joints_in(&arm, &mut rng, ConfigurationSet::all()[i % 8]);
        let previous = random_joints_in(&arm, &mut rng, ConfigurationSet::all()[(i + 3) % 8]);
        let pose = arm.tool_pose(&target).unwrap();
        let previous_cs = ConfigurationSet::of_joints(&previous);
        if !arm
            .feasible_psi(&pose, previous_cs, &margins)
            .unwrap()
            .is_empty()
            || !PsiParametrisation::joints_feasible(&arm, &target, &margins)
        {
            continue;
        }
        let strict = SolveOptions {
            allow_cs_switch: false,
            ..SolveOptions::default()
        };
        let err = arm.solve(&pose, &previous, &strict).unwrap_err();
        assert!(
            matches!(err, KinematicsError::NoFeasiblePsi { .. }),
            "{err}"
        );
        let solution = arm
            .solve(&pose, &previous, &SolveOptions::default())
            .unwrap();
        assert!(solution.cs_switched);
        assert_ne!(solution.cs, previous_cs);
        return;
    }
    panic!("no pose needing a configuration-set switch found");
}

#[test]
fn singular_configurations_are_reported_not_returned_as_nan() {
    let arm = ArmModel::iiwa14();
    // q2 = 0: joints 1 and 3 align.
    let q = [0.4, 0.0, 0.3, -1.0, 0.2, 0.8, 0.1];
    let pose = arm.tool_pose(&q).unwrap();
    let (cs, psi) = arm.arm_angle(&q).unwrap();
    match arm.ik(&pose, cs, psi) {
        Err(KinematicsError::ShoulderSingularity { .. }) => {}
        other => panic!("expected a shoulder singularity, got {other:?}"),
    }
    // q6 = 0: joints 5 and 7 align.
    let q = [0.4, 0.6, 0.3, -1.0, 0.2, 0.0, 0.1];
    let pose = arm.tool_pose(&q).unwrap();
    let (cs, psi) = arm.arm_angle(&q).unwrap();
    match arm.ik(&pose, cs, psi) {
        Err(KinematicsError::WristSingularity { .. }) => {}
        other => panic!("expected a wrist singularity, got {other:?}"),
    }
    // The analysis steers clear of both with the default margin.
    let feasible = arm.feasible_psi(&pose, cs, &Margins::default()).unwrap();
    assert!(!feasible.contains(psi));
}

#[test]
fn bad_inputs_give_named_errors() {
    let arm = ArmModel::iiwa14();
    let cs = ConfigurationSet::default();
    let far = tool_down_pose(Vector3::new(1.5, 0.0, 0.3), 0.0);
    let err = arm.ik(&far, cs, 0.0).unwrap_err();
    assert!(matches!(err, KinematicsError::OutOfReach { .. }), "{err}");
    assert!(err.to_string().contains("out of reach"));
    let err = arm.solve(
        &far,
        &[0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 0.0],
        &SolveOptions::default(),
    );
    assert!(matches!(err, Err(KinematicsError::OutOfReach { .. })));

    let near = tool_down_pose(Vector3::new(0.6, 0.0, 0.3), 0.0);
    let err = arm.ik(&near, cs, f64::NAN).unwrap_err().to_string();
    assert!(err.contains("psi"), "{err}");
    let err = arm
        .tool_pose(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err()
        .to_string();
    assert!(err.contains("joints[1]"), "{err}");
    let nan_pose = tool_down_pose(Vector3::new(f64::NAN, 0.0, 0.3), 0.0);
    let err = arm.ik(&nan_pose, cs, 0.0).unwrap_err().to_string();
    assert!(err.contains("pose.translation"), "{err}");

    let mut m: Matrix4<f64> = near.to_homogeneous();
    m[(0, 0)] *= 1.01;
    let err = pose_from_matrix(&m).unwrap_err().to_string();
    assert!(err.contains("orthonormal"), "{err}");

    // A solution outside the limits names the joint.
    let q = [0.0, 0.5, 0.0, -1.0, 0.0, 1.0, 3.1];
    let pose = arm.tool_pose(&q).unwrap();
    let (cs, psi) = arm.arm_angle(&q).unwrap();
    let err = arm.ik(&pose, cs, psi).unwrap_err();
    match err {
        KinematicsError::JointLimit { joint, .. } => assert_eq!(joint, 7),
        other => panic!("expected a joint-limit error, got {other}"),
    }
}

#[test]
fn reference_plane_is_well_defined_with_the_wrist_above_the_shoulder() {
    let arm = ArmModel::iiwa14();
    let params = arm.parameters();
    // With q3 = 0 the wrist sits in frame 2's x-z plane; this q2 puts it straight above the
    // shoulder, where the reference plane (q3 = 0) is not unique.
    let q4: f64 = 1.2;
    let a = -params.elbow_to_wrist * q4.sin();
    let b = params.shoulder_to_elbow + params.elbow_to_wrist * q4.cos();
    let q2 = (-a).atan2(b);
    for q1 in [-1.0, 0.0, 0.5, 2.0] {
        let q = [q1, q2, 0.0, q4, 0.3, 0.7, -0.2];
        let wrist = arm.joint_frames(&q).unwrap().origins[4];
        assert!(
            wrist.x.hypot(wrist.y) < 1e-12,
            "wrist not above the shoulder: {wrist}"
        );
        let (cs, psi) = arm.arm_angle(&q).unwrap();
        assert!(psi.is_finite());
        let pose = arm.tool_pose(&q).unwrap();
        let back = arm.ik(&pose, cs, psi).unwrap();
        for (x, y) in q.iter().zip(&back) {
            assert!((x - y).abs() < 1e-9, "{q:?} came back as {back:?}");
        }
    }
}

#[test]
fn configuration_set_signs_are_named_with_the_value_given() {
    let err = ConfigurationSet::from_sign_values([5.0, 5.0, 5.0]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid input: cs.shoulder = 5; expected +1 or -1"
    );
    let err = ConfigurationSet::from_sign_values([1.0, -0.5, 1.0]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid input: cs.elbow = -0.5; expected +1 or -1"
    );
    let err = ConfigurationSet::from_sign_values([1.0, 1.0, 1e300]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid input: cs.wrist = 1e300; expected +1 or -1"
    );
    let err = ConfigurationSet::from_sign_values([f64::NAN, 1.0, 1.0]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "invalid input: cs.shoulder = NaN; expected +1 or -1"
    );
    assert_eq!(
        ConfigurationSet::from_sign_values([1.0, -1.0, 1.0]).unwrap(),
        ConfigurationSet::default()
    );
}
