//! The bundled Robotiq 3-Finger URDF (`assets/robotiq3f/robotiq3f.urdf`) against SPEC section
//! 3 and the gripper model constants: masses, joint ranges, finger bases, phalanx lengths and
//! the documented palm frame (approach +y, tool point 150 mm past the mount).

use grasp_core::arm::urdf::UrdfChain;
use grasp_core::gripper::model::{
    FINGER_BASES, JOINT_RANGES, PALM_MASS, PALM_TO_JOINT1, PHALANX_LENGTHS, PHALANX_MASSES,
};
use nalgebra::Vector3;

const URDF: &str = include_str!("../../assets/robotiq3f/robotiq3f.urdf");

fn robot() -> urdf_rs::Robot {
    urdf_rs::read_from_string(URDF).expect("the bundled gripper URDF parses")
}

fn joint<'a>(robot: &'a urdf_rs::Robot, name: &str) -> &'a urdf_rs::Joint {
    robot
        .joints
        .iter()
        .find(|j| j.name == name)
        .unwrap_or_else(|| panic!("joint {name} exists"))
}

fn mass(robot: &urdf_rs::Robot, link: &str) -> f64 {
    robot
        .links
        .iter()
        .find(|l| l.name == link)
        .unwrap_or_else(|| panic!("link {link} exists"))
        .inertial
        .mass
        .value
}

#[test]
fn masses_match_spec() {
    let r = robot();
    assert!((mass(&r, "palm") - PALM_MASS).abs() < 1e-12);
    let mut total = mass(&r, "palm");
    for f in ["a", "b", "c"] {
        for (k, m) in PHALANX_MASSES.iter().enumerate() {
            let got = mass(&r, &format!("finger_{f}_link_{}", k + 1));
            assert!((got - m).abs() < 1e-12, "finger {f} link {}", k + 1);
            total += got;
        }
    }
    // SPEC: 2.3 kg in all (1.726 + 3 x 0.210 = 2.356).
    assert!((total - 2.356).abs() < 1e-9, "total {total}");
}

#[test]
fn ranges_match_spec() {
    let r = robot();
    for f in ["a", "b", "c"] {
        for (k, range) in JOINT_RANGES.iter().enumerate() {
            let j = joint(&r, &format!("finger_{f}_joint_{}", k + 1));
            assert!(matches!(j.joint_type, urdf_rs::JointType::Revolute));
            assert!((j.limit.lower - range[0]).abs() < 1e-6, "{} lower", j.name);
            assert!((j.limit.upper - range[1]).abs() < 1e-6, "{} upper", j.name);
        }
    }
    for f in ["b", "c"] {
        let j = joint(&r, &format!("palm_finger_{f}_joint"));
        assert!(matches!(j.joint_type, urdf_rs::JointType::Revolute));
        assert!((j.limit.lower.to_degrees() + 16.5).abs() < 1e-4);
        assert!((j.limit.upper.to_degrees() - 11.0).abs() < 1e-4);
    }
    assert!(matches!(
        joint(&r, "palm_finger_a_joint").joint_type,
        urdf_rs::JointType::Fixed
    ));
}

#[test]
fn finger_bases_and_lengths_match_spec() {
    let r = robot();
    for (f, base) in ["a", "b", "c"].iter().zip(FINGER_BASES) {
        let j = joint(&r, &format!("palm_finger_{f}_joint"));
        for (got, want) in j.origin.xyz.0.iter().zip(base) {
            assert!((got - want).abs() < 1e-9, "finger {f} base");
        }
        // Joint 1 lies 20 mm from the base along the approach axis.
        let j1 = joint(&r, &format!("finger_{f}_joint_1"));
        assert!((j1.origin.xyz.0[1] - PALM_TO_JOINT1).abs() < 1e-9);
        for k in 1..3 {
            let jk = joint(&r, &format!("finger_{f}_joint_{}", k + 1));
            assert!((jk.origin.xyz.0[1] - PHALANX_LENGTHS[k - 1]).abs() < 1e-9);
        }
    }
}

#[test]
fn kinematic_chains_reach_the_documented_points() {
    // Finger A straight (all zero): the tip lies 20 + 57 + 39 + 40 mm from the base, splayed
    // 18 degrees outwards (towards +x for A).
    let chain = UrdfChain::from_str(URDF, "palm", "finger_a_link_3").expect("chain A");
    assert_eq!(chain.dof(), 3);
    let j3 = chain.forward(&[0.0; 3]).expect("fk");
    let j1 = Vector3::new(0.0455, 0.0414, 0.0);
    let d = j3.translation.vector - j1;
    let along = PHALANX_LENGTHS[0] + PHALANX_LENGTHS[1];
    assert!((d.norm() - along).abs() < 1e-9);
    assert!(
        (d.x.atan2(d.y).to_degrees() - 18.0).abs() < 1e-6,
        "splay {d:?}"
    );
    // Closing joint 1 by 18 degrees makes the finger parallel to the approach axis.
    let j3 = chain.forward(&[18f64.to_radians(), 0.0, 0.0]).expect("fk");
    assert!((j3.translation.vector - (j1 + Vector3::new(0.0, along, 0.0))).norm() < 1e-9);
    // B's chain includes the scissor joint; C closes towards +x as well (mirrored base).
    for (tip, z) in [("finger_b_link_3", 0.036), ("finger_c_link_3", -0.036)] {
        let chain = UrdfChain::from_str(URDF, "palm", tip).expect("chain B/C");
        assert_eq!(chain.dof(), 4);
        let p = chain
            .forward(&[0.0, 18f64.to_radians(), 0.0, 0.0])
            .expect("fk")
            .translation
            .vector;
        assert!(
            (p - Vector3::new(-0.0455, 0.0414 + along, z)).norm() < 1e-9,
            "{tip}"
        );
        // Closing moves the finger towards +x (towards A).
        let closed = chain
            .forward(&[0.0, 60f64.to_radians(), 0.0, 0.0])
            .expect("fk")
            .translation
            .vector;
        assert!(closed.x > p.x, "{tip} closes towards A");
    }
    // Tool point 150 mm past the mount along the approach axis; both frames' z is palm +y.
    let mount = UrdfChain::from_str(URDF, "palm", "palm_mount").expect("mount");
    let tcp = UrdfChain::from_str(URDF, "palm", "tcp").expect("tcp");
    let m = mount.forward(&[]).expect("fk");
    let t = tcp.forward(&[]).expect("fk");
    assert!(((t.translation.vector - m.translation.vector).y - 0.150).abs() < 1e-12);
    assert!((m.rotation * Vector3::z() - Vector3::y()).norm() < 1e-9);
    assert!((t.rotation * Vector3::z() - Vector3::y()).norm() < 1e-9);
}
