//! Grasping in physics: the `hold` report over the 24 built-in objects, the empty close
//! against SPEC section 3's reference curve, the closings on objects and the gripper on the
//! arm. They print their figures (`cargo test --release -p grasp-tools --test sim_hold --
//! --nocapture`).

use grasp_core::objects::builtin_objects;
use grasp_core::sim::grasp::QuasiStatic;
use grasp_core::sim::{ArmMode, GripperBodyConfig, PhysicsConfig};
use grasp_tools::benchmark::physics::{
    time_grasp_attempt, time_grasp_scene, GraspPhase, GraspScene,
};
use grasp_tools::validation::gripper::{closing_cases, run_closing, run_empty_close};
use grasp_tools::validation::hold::{
    run_hold_validation, run_hold_validation_with_progress, HoldOptions,
};

/// The target: at least 22 of 24 held with the default physics and gripper parameters; the
/// objects at the edge of what the grasp holds are explained in
/// `grasp_tools::validation::hold`'s docs. Run with `-- --nocapture` to print the table.
#[test]
fn hold_report_holds_at_least_22_of_24() {
    let report = run_hold_validation(&PhysicsConfig::default(), &HoldOptions::default());
    println!("{}", report.table());
    assert_eq!(report.rows.len(), 24);
    assert!(
        report.held >= 22,
        "held {} of 24\n{}",
        report.held,
        report.table()
    );
}

/// With the quasi-static shortcuts (the squeeze ended once the object is at rest, the hold
/// once its verdict is known; the floating hand runs every lift step) the hold report gives
/// every object the verdict of the full hold, in fewer physics steps.
#[test]
fn hold_report_shortcuts_keep_every_verdict() {
    let full = run_hold_validation(&PhysicsConfig::default(), &HoldOptions::default());
    let options = HoldOptions {
        quasi_static: QuasiStatic::default(),
        ..HoldOptions::default()
    };
    let short = run_hold_validation(&PhysicsConfig::default(), &options);
    let steps = |r: &grasp_tools::validation::hold::HoldReport| {
        r.rows.iter().map(|row| row.physics_steps).sum::<u64>()
    };
    println!(
        "hold report: {} / {} held, {} / {} physics steps (shortcuts / full), {} holds ended early",
        short.held,
        full.held,
        steps(&short),
        steps(&full),
        short.rows.iter().filter(|r| r.settled_at.is_some()).count()
    );
    for (s, f) in short.rows.iter().zip(&full.rows) {
        assert_eq!(s.name, f.name);
        assert_eq!(s.held, f.held, "{}: {s:?} vs {f:?}", s.name);
        assert!(f.settled_at.is_none());
    }
    assert!(steps(&short) < steps(&full));
}

/// Cancelled before it starts, the report runs no object and says how far it got.
#[test]
fn a_cancelled_hold_report_stops_before_the_next_object() {
    let progress = grasp_core::progress::Progress::new();
    progress.cancel();
    let started = std::time::Instant::now();
    let stopped = run_hold_validation_with_progress(
        &PhysicsConfig::default(),
        &HoldOptions::default(),
        &progress,
    )
    .unwrap_err();
    assert_eq!((stopped.done, stopped.total), (0, 24));
    assert!(started.elapsed().as_secs_f64() < 0.5);
}

#[test]
fn empty_close_follows_the_reference_within_3_degrees() {
    let r = run_empty_close(
        &PhysicsConfig::default(),
        &GripperBodyConfig::default(),
        255,
        128,
    )
    .expect("empty close runs");
    println!(
        "empty close: RMSE {:.2} / {:.2} / {:.2} deg, max {:.2} / {:.2} / {:.2} deg, {:.2} s, {} steps",
        r.rmse_deg[0],
        r.rmse_deg[1],
        r.rmse_deg[2],
        r.max_error_deg[0],
        r.max_error_deg[1],
        r.max_error_deg[2],
        r.closing_time,
        r.samples
    );
    for (k, e) in r.rmse_deg.iter().enumerate() {
        assert!(*e <= 3.0, "link {} RMSE {e} deg", k + 1);
    }
    assert!(r.closing_time.is_finite());
}

/// Smoke test of [`GripperBody::build_on_arm`]: the gripper on the arm's flange (in `mode`) closes
/// on the 60 mm cube (fingertips 20 mm above the table, basic mode, half force, full speed) and
/// the arm lifts it 0.1 m at 0.1 m/s along IK solutions; the cube must come up with the palm.
fn grasp_and_lift_on_the_arm(mode: ArmMode) {
    // The physics benchmark's grasp scene runs exactly this script.
    let dt = PhysicsConfig::default().timestep_s;
    let mut scene = GraspScene::new(&PhysicsConfig::default(), mode).unwrap();
    let palm = scene.palm_pose().unwrap();
    assert!(
        (palm.translation.z - scene.palm_start_z()).abs() < 1e-4,
        "{palm}"
    );
    let mut close_steps = 0;
    while scene.phase() == GraspPhase::Close {
        scene.step().unwrap();
        close_steps += 1;
    }
    // The script leaves Close either when the fingers stop or after 3 s.
    assert!(
        close_steps < (3.0 / dt) as usize,
        "the fingers never stopped"
    );
    while scene.phase() == GraspPhase::Squeeze {
        scene.step().unwrap();
    }
    let rel =
        |scene: &GraspScene| scene.palm_pose().unwrap().inverse() * scene.object_com().unwrap();
    let grasped = rel(&scene);
    let z_start = scene.object_com().unwrap().z;
    while scene.phase() == GraspPhase::Lift {
        scene.step().unwrap();
    }
    for _ in 0..(0.2 / dt) as usize {
        scene.step().unwrap();
    }
    let lifted = scene.object_com().unwrap().z - z_start;
    let moved = (rel(&scene) - grasped).norm();
    let contacts = scene.phalanx_contacts();
    println!(
        "{mode:?} arm grasp: lifted {:.1} mm, moved {:.1} mm relative to the palm, {contacts} contacts",
        lifted * 1e3,
        moved * 1e3
    );
    assert!(lifted > 0.095, "lifted {lifted} m");
    assert!(moved < 0.01, "moved {moved} m");
    assert!(contacts >= 3, "{contacts} contacts");
}

/// The gripper on the dynamic arm (joint motors carry the gripper's weight through the flange
/// mount).
#[test]
fn gripper_on_the_dynamic_arm_grasps_and_lifts_a_box() {
    grasp_and_lift_on_the_arm(ArmMode::Dynamic);
}

/// The gripper on the kinematic arm. This used to panic in Rapier 0.36 (LU solve dimension
/// mismatch 11 vs 18) while the gripper was part of the arm's multibody; it is now its own
/// multibody on an impulse joint (see `SimArm::fix_to_flange`).
#[test]
fn gripper_on_the_kinematic_arm_grasps_and_lifts_a_box() {
    grasp_and_lift_on_the_arm(ArmMode::Kinematic);
}

/// The closings of the `gripper` validation: the paperback book lying flat and on its long edge and
/// the bottle upright; each ends with at least 3 phalanges in contact, and the joint curves
/// show distal links closing on after a proximal one stopped on the object.
#[test]
fn closing_on_books_and_bottle_shows_the_link_sequence() {
    let models: Vec<_> = builtin_objects()
        .into_iter()
        .map(|s| (s.name.clone(), s))
        .collect();
    let mut wrapped_somewhere = false;
    for (case, name, rotation) in closing_cases() {
        let spec = &models.iter().find(|(n, _)| n == name).unwrap().1;
        let model = spec.build(None).unwrap();
        let r = run_closing(
            &PhysicsConfig::default(),
            &GripperBodyConfig::default(),
            &case,
            &model,
            &rotation,
            255,
            128,
        )
        .unwrap();
        println!(
            "{case}: closing time {:.2} s, {} contacts, sequences A [{}] B [{}] C [{}], wrap {}",
            r.closing_time,
            r.contacts_at_end,
            r.sequence[0],
            r.sequence[1],
            r.sequence[2],
            r.distal_links_kept_closing
        );
        assert!(r.closing_time.is_finite(), "{case}: still closing");
        assert!(
            r.contacts_at_end >= 3,
            "{case}: {} contacts",
            r.contacts_at_end
        );
        assert!(r.joint_curves.len() > 10);
        wrapped_somewhere |= r.distal_links_kept_closing;
    }
    assert!(
        wrapped_somewhere,
        "no distal link closed on after a proximal contact"
    );
}

/// The physics benchmark's grasp scene must do what it says (close on the cube, lift it
/// 0.10 m, keep it) in both arm modes, or its timings would describe a different scene.
#[test]
fn benchmark_grasp_scene_lifts_the_cube_in_both_arm_modes() {
    for mode in [ArmMode::Kinematic, ArmMode::Dynamic] {
        let t = time_grasp_scene(&PhysicsConfig::default(), mode, 250).unwrap();
        println!("{t:?}");
        assert!(
            t.close_steps > 50 && t.close_steps < 1500,
            "{mode:?}: {}",
            t.close_steps
        );
        assert!(
            t.final_phalanx_contacts >= 3,
            "{mode:?}: {}",
            t.final_phalanx_contacts
        );
        assert!(
            (t.object_lift_m - 0.10).abs() < 0.01,
            "{mode:?}: lifted {:.4} m",
            t.object_lift_m
        );
    }
}

/// The physics benchmark's grasp attempt: the task's script on the 60 mm cube with the
/// kinematic arm lifts it, with fewer physics steps than its script when the quasi-static
/// shortcuts are on (the closing fingers in free air on the cheap solver settings), and every
/// step of the script, to the same verdict, when they are off.
#[test]
fn the_grasp_attempt_lifts_the_cube_with_and_without_shortcuts() {
    let config = PhysicsConfig::default();
    let gripper = GripperBodyConfig::default();
    let short = time_grasp_attempt(
        &config,
        &gripper,
        &QuasiStatic::default(),
        ArmMode::Kinematic,
        1,
    )
    .unwrap();
    let off = QuasiStatic {
        enabled: false,
        ..QuasiStatic::default()
    };
    let full = time_grasp_attempt(&config, &gripper, &off, ArmMode::Kinematic, 1).unwrap();
    println!(
        "grasp attempt: {} / {} physics steps (shortcuts / full, script {}), {} free-air, lift {:.3} / {:.3} m",
        short.physics_steps,
        full.physics_steps,
        full.script_steps,
        short.free_air_steps,
        short.lifted_m,
        full.lifted_m
    );
    assert!(short.success && full.success);
    assert_eq!(full.physics_steps, full.script_steps);
    assert_eq!(short.script_steps, full.script_steps);
    assert!(short.physics_steps < full.physics_steps);
    assert!(short.hold_steps_skipped > 0 && short.free_air_steps > 0);
}
