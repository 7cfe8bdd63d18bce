//! The simulated iiwa: the thesis's arm validation executed by the physics (both arm modes,
//! targets 0.003 rad joint RMSE and 0.002 m position RMSE), determinism over 10,000 steps,
//! the flange mount and fault handling.

use grasp_core::arm::{ArmModel, Joints};
use grasp_core::sim::{ArmMode, PhysicsConfig, SimArm, SimError, SimulatedArmReplay, World};
use grasp_tools::validation::arm::{validate_arm, ArmValidationReport, ValidationConfig};
use nalgebra::Isometry3;

fn report(mode: ArmMode) -> ArmValidationReport {
    let arm = ArmModel::iiwa14();
    let config = ValidationConfig::for_arm(&arm).unwrap();
    let mut replay = SimulatedArmReplay::new(&arm, &PhysicsConfig::default(), mode).unwrap();
    let report = validate_arm(&arm, &config, &mut replay).unwrap();
    for path in &report.paths {
        let joint_rmse: Vec<String> = path.quantities[..7]
            .iter()
            .map(|q| format!("{:.2e}", q.rmse))
            .collect();
        println!(
            "{mode:?} {}: {} samples, {:.1} s; max angle RMSE {:.3e} rad, max position RMSE \
             {:.3e} m; joints [{}]",
            path.path,
            path.samples,
            path.duration_s,
            path.max_angle_rmse(),
            path.max_position_rmse(),
            joint_rmse.join(", ")
        );
    }
    report
}

fn check(report: &ArmValidationReport, angle: f64, position: f64) {
    assert_eq!(report.paths.len(), 2);
    for path in &report.paths {
        assert!(path.unsolved.is_empty(), "{:?}", path.unsolved);
        assert!(path.samples > 100);
        assert!(path.max_angle_rmse() <= angle, "{path:#?}");
        assert!(path.max_position_rmse() <= position, "{path:#?}");
    }
}

#[test]
fn dynamic_arm_tracks_the_validation_paths() {
    check(&report(ArmMode::Dynamic), 0.003, 0.002);
}

#[test]
fn kinematic_arm_tracks_the_validation_paths_to_f32_rounding() {
    check(&report(ArmMode::Kinematic), 1e-5, 1e-5);
}

/// Runs 10,000 steps of a moving arm and returns every body's pose bits at the end.
fn run(mode: ArmMode) -> Vec<u32> {
    let arm_model = ArmModel::iiwa14();
    let home = arm_model.home().unwrap();
    let mut world = World::new(&PhysicsConfig::default()).unwrap();
    let arm = SimArm::build(&mut world, mode, &Isometry3::identity(), &home).unwrap();
    for k in 0..10_000 {
        let t = (k + 1) as f64 * 0.002;
        let q: Joints = std::array::from_fn(|i| home[i] + 0.3 * (t * (0.5 + 0.1 * i as f64)).sin());
        let qd: Joints = std::array::from_fn(|i| {
            let w = 0.5 + 0.1 * i as f64;
            0.3 * w * (t * w).cos()
        });
        arm.command(&mut world, &q, &qd).unwrap();
        world.step().unwrap();
    }
    world.state_bits()
}

#[test]
fn same_inputs_give_bit_identical_states_over_10000_steps() {
    for mode in [ArmMode::Dynamic, ArmMode::Kinematic] {
        let a = run(mode);
        let b = run(mode);
        assert_eq!(a.len(), 8 * 7);
        assert!(a == b, "{mode:?}: states differ");
    }
}

#[test]
fn flange_pose_matches_the_dh_model_and_takes_a_mount() {
    let model = ArmModel::iiwa14();
    let home = model.home().unwrap();
    let base = Isometry3::translation(0.1, -0.2, 0.05);
    for mode in [ArmMode::Dynamic, ArmMode::Kinematic] {
        let mut world = World::new(&PhysicsConfig::default()).unwrap();
        let arm = SimArm::build(&mut world, mode, &base, &home).unwrap();
        let q = arm.joints(&world).unwrap();
        assert!(q.iter().zip(&home).all(|(a, b)| (a - b).abs() < 1e-6));
        let flange = arm.flange_pose_in_base(&world).unwrap();
        let dh = model.flange_pose(&home).unwrap();
        let dp = (flange.translation.vector - dh.translation.vector).norm();
        println!(
            "{mode:?}: flange vs DH {dp:.2e} m, {:.2e} rad",
            flange.rotation.angle_to(&dh.rotation)
        );
        assert!(dp < 1e-5, "{dp}");
        assert!(flange.rotation.angle_to(&dh.rotation) < 1e-5);

        // A 1 kg body mounted rigidly 0.1 m out along the flange z axis follows the arm.
        use grasp_core::sim::rapier3d::prelude::{FixedJointBuilder, RigidBodyBuilder};
        let body = world.physics_mut().bodies.insert(
            RigidBodyBuilder::dynamic()
                .additional_mass(1.0)
                .can_sleep(false),
        );
        let mount = Isometry3::translation(0.0, 0.0, 0.1);
        match mode {
            // A multibody joint on the dynamic arm; a kinematic arm has no multibody to join
            // (attach_to_flange says so) and takes an impulse joint.
            ArmMode::Dynamic => {
                arm.attach_to_flange(
                    &mut world,
                    body,
                    &mount,
                    FixedJointBuilder::new().build().into(),
                )
                .unwrap();
            }
            ArmMode::Kinematic => {
                let err = arm
                    .attach_to_flange(
                        &mut world,
                        body,
                        &mount,
                        FixedJointBuilder::new().build().into(),
                    )
                    .unwrap_err()
                    .to_string();
                assert!(err.contains("fix_to_flange"), "{err}");
                arm.fix_to_flange(&mut world, body, &mount).unwrap();
            }
        }
        for _ in 0..200 {
            arm.command(&mut world, &home, &[0.0; 7]).unwrap();
            world.step().unwrap();
        }
        let expected = arm.flange_pose(&world).unwrap() * mount;
        let got = world.physics().bodies[body].translation();
        let got = nalgebra::Vector3::new(got.x as f64, got.y as f64, got.z as f64);
        assert!(
            (got - expected.translation.vector).norm() < 1e-4,
            "{mode:?}"
        );
        let q = arm.joints(&world).unwrap();
        // The payload sags the dynamic arm a little (uncompensated 1 kg at the flange).
        assert!(
            q.iter().zip(&home).all(|(a, b)| (a - b).abs() < 2e-3),
            "{mode:?} {q:?}"
        );
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let model = ArmModel::iiwa14();
    let home = model.home().unwrap();
    let mut world = World::new(&PhysicsConfig::default()).unwrap();
    let arm = SimArm::build(&mut world, ArmMode::Dynamic, &Isometry3::identity(), &home).unwrap();
    let mut bad = home;
    bad[2] = f64::NAN;
    let e = arm.command(&mut world, &bad, &[0.0; 7]).unwrap_err();
    assert!(matches!(e, SimError::InvalidParameter { .. }), "{e}");
    assert!(SimArm::build(&mut world, ArmMode::Kinematic, &Isometry3::identity(), &bad).is_err());
    let config = PhysicsConfig {
        substeps: 0,
        ..PhysicsConfig::default()
    };
    assert!(World::new(&config)
        .unwrap_err()
        .to_string()
        .contains("substeps"));
}
