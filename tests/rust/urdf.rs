//! The bundled iiwa 14 URDF against the DH model, the DH model against the external flange
//! reference, and the URDF loader on malformed input.
//!
//! The tolerances are those of float64 rounding (1e-12), far below any modelling error, so a
//! wrong sign, offset or twist anywhere in the URDF or the DH table fails these tests.

use grasp_core::arm::urdf::{
    iiwa14_urdf_path, iiwa14_urdf_str, UrdfChain, UrdfError, IIWA14_BASE_LINK, IIWA14_FLANGE_LINK,
};
use grasp_core::arm::{ArmModel, ArmParameters, Joints, JOINT_COUNT};
use nalgebra::{Isometry3, Matrix3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[path = "support/fifo.rs"]
mod fifo;
use fifo::{mkfifo, within_deadline};

const TOLERANCE: f64 = 1e-12;

/// Repository copy of `shared/testdata/iiwa14_flange_fk.csv`, so the test never depends on a
/// path outside the repository.
const REFERENCE_CSV: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../tests/data/iiwa14_flange_fk.csv"
);

/// Where CI finds the shared original (a copy of `shared/` beside the clone).
const SHARED_REFERENCE_CSV: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../../shared/testdata/iiwa14_flange_fk.csv"
);

fn iiwa_chain() -> UrdfChain {
    UrdfChain::iiwa14().expect("the bundled iiwa 14 URDF loads")
}

/// Largest position and rotation-element deviation between two poses.
fn deviation(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).amax();
    let ra = a.rotation.to_rotation_matrix().into_inner();
    let rb = b.rotation.to_rotation_matrix().into_inner();
    (dp, (ra - rb).amax())
}

#[test]
fn urdf_flange_equals_dh_flange_on_random_joints() {
    let chain = iiwa_chain();
    let arm = ArmModel::iiwa14();
    assert_eq!(chain.dof(), JOINT_COUNT);
    let limits = arm.joint_limits();
    let mut rng = ChaCha8Rng::seed_from_u64(14_820);

    // Random vectors inside the limits, plus the zero pose and both limit corners, where a sign
    // error in a single joint shows most clearly.
    let mut samples: Vec<Joints> = vec![
        [0.0; JOINT_COUNT],
        limits.map(|r| r.lower),
        limits.map(|r| r.upper),
    ];
    samples.extend((0..20_000).map(|_| limits.map(|r| rng.random_range(r.lower..=r.upper))));

    let (mut worst_p, mut worst_r) = (0.0_f64, 0.0_f64);
    for q in &samples {
        let urdf = chain.forward(q).expect("finite q of the right length");
        let dh = arm.flange_pose(q).expect("finite q");
        let (dp, dr) = deviation(&urdf, &dh);
        assert!(
            dp <= TOLERANCE && dr <= TOLERANCE,
            "q = {q:?}: position deviation {dp:e} m, rotation deviation {dr:e}"
        );
        worst_p = worst_p.max(dp);
        worst_r = worst_r.max(dr);
    }
    eprintln!(
        "URDF vs DH over {} joint vectors: max position deviation {worst_p:e} m, max rotation element deviation {worst_r:e}",
        samples.len()
    );
}

#[test]
fn urdf_joint_frames_sit_at_the_physical_joint_heights() {
    // At q = 0 the arm points straight up; the chain to each link gives the joint origins,
    // which must be where public iiwa 14 descriptions put them (not only the flange).
    let xml = iiwa14_urdf_str();
    let heights = [0.1575, 0.36, 0.5645, 0.78, 0.9645, 1.18, 1.261, 1.306];
    let tips = [
        "iiwa_link_1",
        "iiwa_link_2",
        "iiwa_link_3",
        "iiwa_link_4",
        "iiwa_link_5",
        "iiwa_link_6",
        "iiwa_link_7",
        "iiwa_link_flange",
    ];
    for (tip, height) in tips.iter().zip(heights) {
        let chain = UrdfChain::from_str(xml, IIWA14_BASE_LINK, tip).unwrap();
        let pose = chain.forward(&vec![0.0; chain.dof()]).unwrap();
        let error = (pose.translation.vector - Vector3::new(0.0, 0.0, height)).amax();
        assert!(error < TOLERANCE, "{tip}: {:?}", pose.translation.vector);
    }
}

#[test]
fn urdf_limits_equal_arm_parameters() {
    let chain = iiwa_chain();
    let params = ArmParameters::iiwa14();
    let names: Vec<String> = (1..=JOINT_COUNT)
        .map(|i| format!("iiwa_joint_{i}"))
        .collect();
    assert_eq!(chain.joint_names(), names);
    assert_eq!(chain.base_link(), IIWA14_BASE_LINK);
    assert_eq!(chain.tip_link(), IIWA14_FLANGE_LINK);

    let limits = chain.joint_limits();
    let velocity = chain.velocity_limits();
    let effort = chain.effort_limits();
    let mut worst = 0.0_f64;
    for i in 0..JOINT_COUNT {
        let expected = params.joint_limits[i];
        let diffs = [
            limits[i].lower - expected.lower,
            limits[i].upper - expected.upper,
            velocity[i] - params.max_joint_speed[i],
            effort[i] - params.max_joint_torque[i],
        ];
        for d in diffs {
            // The URDF writes the limits with 17 significant digits: they must parse to the
            // same float64, not merely a close one.
            assert!(d.abs() <= 1e-15, "joint {}: {diffs:?}", i + 1);
            worst = worst.max(d.abs());
        }
    }
    eprintln!("URDF vs ArmParameters limits: max deviation {worst:e}");
}

#[test]
fn bundled_asset_file_equals_embedded_copy() {
    let path = iiwa14_urdf_path();
    let on_disk = std::fs::read_to_string(&path).expect("the asset is in the source tree");
    assert_eq!(on_disk, iiwa14_urdf_str());
    let from_file = UrdfChain::from_file(&path, IIWA14_BASE_LINK, IIWA14_FLANGE_LINK).unwrap();
    assert_eq!(from_file, iiwa_chain());
}

/// One row of the reference: the joint vector and the flange pose.
struct ReferenceRow {
    q: Joints,
    position: Vector3<f64>,
    rotation: Matrix3<f64>,
}

fn read_reference(text: &str) -> Vec<ReferenceRow> {
    let mut lines = text.lines();
    let header = lines.next().expect("a header line");
    assert_eq!(
        header.trim(),
        "q1,q2,q3,q4,q5,q6,q7,x,y,z,r11,r12,r13,r21,r22,r23,r31,r32,r33"
    );
    lines
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(n, line)| {
            let v: Vec<f64> = line
                .split(',')
                .map(|f| {
                    f.trim()
                        .parse()
                        .unwrap_or_else(|e| panic!("row {}: {f:?}: {e}", n + 1))
                })
                .collect();
            assert_eq!(v.len(), 19, "row {} has {} fields", n + 1, v.len());
            let mut q = [0.0; JOINT_COUNT];
            q.copy_from_slice(&v[..JOINT_COUNT]);
            ReferenceRow {
                q,
                position: Vector3::new(v[7], v[8], v[9]),
                // The file is row-major; Matrix3::new takes its arguments row by row.
                rotation: Matrix3::new(
                    v[10], v[11], v[12], v[13], v[14], v[15], v[16], v[17], v[18],
                ),
            }
        })
        .collect()
}

#[test]
fn dh_and_urdf_flange_match_the_external_reference() {
    let text = std::fs::read_to_string(REFERENCE_CSV).expect("tests/data holds the reference");
    let rows = read_reference(&text);
    assert_eq!(rows.len(), 1000);
    let arm = ArmModel::iiwa14();
    let chain = iiwa_chain();
    let (mut dh_p, mut dh_r, mut urdf_p, mut urdf_r) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for (n, row) in rows.iter().enumerate() {
        for (label, pose) in [
            ("DH", arm.flange_pose(&row.q).unwrap()),
            ("URDF", chain.forward(&row.q).unwrap()),
        ] {
            let dp = (pose.translation.vector - row.position).amax();
            let dr = (pose.rotation.to_rotation_matrix().into_inner() - row.rotation).amax();
            assert!(
                dp <= TOLERANCE && dr <= TOLERANCE,
                "{label}, row {}: q = {:?}, position deviation {dp:e} m, rotation deviation {dr:e}",
                n + 1,
                row.q
            );
            let (p, r) = if label == "DH" {
                (&mut dh_p, &mut dh_r)
            } else {
                (&mut urdf_p, &mut urdf_r)
            };
            *p = p.max(dp);
            *r = r.max(dr);
        }
    }
    eprintln!(
        "reference CSV ({} rows): DH max deviation {dh_p:e} m / {dh_r:e}; URDF {urdf_p:e} m / {urdf_r:e}",
        rows.len()
    );
}

#[test]
fn repository_reference_equals_the_shared_original() {
    // The shared original is only beside the repository on developer machines and in CI; when
    // it is there, the copy must not have drifted from it.
    match std::fs::read_to_string(SHARED_REFERENCE_CSV) {
        Ok(shared) => {
            let copy = std::fs::read_to_string(REFERENCE_CSV).unwrap();
            assert_eq!(copy, shared, "tests/data copy differs from shared/testdata");
        }
        Err(e) => eprintln!("shared reference not found ({e}); checked the repository copy only"),
    }
}

/// The iiwa XML with the `iiwa_joint_4` element removed.
fn iiwa_without_joint_4() -> String {
    let xml = iiwa14_urdf_str();
    let start = xml
        .find("<joint name=\"iiwa_joint_4\"")
        .expect("joint 4 in the asset");
    let end = start + xml[start..].find("</joint>").unwrap() + "</joint>".len();
    format!("{}{}", &xml[..start], &xml[end..])
}

fn expect_err(result: Result<UrdfChain, UrdfError>, needles: &[&str]) -> UrdfError {
    let err = result.expect_err("malformed input must be an error");
    let message = err.to_string();
    for needle in needles {
        assert!(message.contains(needle), "{message:?} lacks {needle:?}");
    }
    err
}

#[test]
fn malformed_descriptions_are_errors_naming_the_fault() {
    let base = IIWA14_BASE_LINK;
    let tip = IIWA14_FLANGE_LINK;

    let err = expect_err(UrdfChain::from_str("", base, tip), &["<string>", "empty"]);
    assert!(matches!(err, UrdfError::Parse { .. }), "{err:?}");
    let err = expect_err(UrdfChain::from_str("  \n ", base, tip), &["empty"]);
    assert!(matches!(err, UrdfError::Parse { .. }), "{err:?}");

    let xml = iiwa14_urdf_str();
    for cut in [xml.len() / 3, xml.len() / 2, xml.len() - 20] {
        let err = expect_err(UrdfChain::from_str(&xml[..cut], base, tip), &["<string>"]);
        assert!(
            matches!(err, UrdfError::Parse { .. }),
            "cut at {cut}: {err:?}"
        );
    }
    let err = expect_err(
        UrdfChain::from_str("<robot name=\"r\"><link name=", base, tip),
        &["cannot parse URDF"],
    );
    assert!(matches!(err, UrdfError::Parse { .. }), "{err:?}");

    let broken = iiwa_without_joint_4();
    let err = expect_err(
        UrdfChain::from_str(&broken, base, tip),
        &["'iiwa_link_4' has no parent joint", base, tip],
    );
    assert!(matches!(err, UrdfError::ChainNotFound { .. }), "{err:?}");
    // The part of the chain that still exists loads.
    assert_eq!(
        UrdfChain::from_str(&broken, base, "iiwa_link_3")
            .unwrap()
            .dof(),
        3
    );

    let err = expect_err(
        UrdfChain::from_str(xml, base, "iiwa_link_9"),
        &["'iiwa_link_9'", "tip"],
    );
    assert!(matches!(err, UrdfError::MissingLink { .. }), "{err:?}");
    let err = expect_err(UrdfChain::from_str(xml, "world", tip), &["'world'", "base"]);
    assert!(matches!(err, UrdfError::MissingLink { .. }), "{err:?}");
    // Asking for the chain upside down: the base does not descend from the tip.
    let err = expect_err(UrdfChain::from_str(xml, tip, base), &["does not descend"]);
    assert!(matches!(err, UrdfError::ChainNotFound { .. }), "{err:?}");

    // A link that is the child of two joints: the path is ambiguous.
    let branching = xml.replace(
        "</robot>",
        r#"<joint name="extra" type="fixed"><parent link="iiwa_link_0"/><child link="iiwa_link_5"/></joint></robot>"#,
    );
    expect_err(
        UrdfChain::from_str(&branching, base, tip),
        &["'iiwa_link_5'", "iiwa_joint_5", "extra", "branches"],
    );

    // A joint on the path that refers to a link nobody declared.
    let undeclared = xml.replace(
        "<parent link=\"iiwa_link_3\"/>",
        "<parent link=\"iiwa_link_3b\"/>",
    );
    let err = expect_err(
        UrdfChain::from_str(&undeclared, base, tip),
        &[
            "'iiwa_link_3b'",
            "parent of joint 'iiwa_joint_4'",
            "not declared",
        ],
    );
    assert!(matches!(err, UrdfError::MissingLink { .. }), "{err:?}");

    let floating = xml.replace(
        "name=\"iiwa_joint_3\" type=\"revolute\"",
        "name=\"iiwa_joint_3\" type=\"floating\"",
    );
    let err = expect_err(
        UrdfChain::from_str(&floating, base, tip),
        &["iiwa_joint_3", "floating"],
    );
    assert!(matches!(err, UrdfError::UnsupportedJoint { .. }), "{err:?}");

    let nan_origin = xml.replace("xyz=\"0 0 0.2155\"", "xyz=\"0 nan 0.2155\"");
    expect_err(
        UrdfChain::from_str(&nan_origin, base, tip),
        &["iiwa_joint_4", "origin xyz"],
    );
}

#[test]
fn file_errors_name_the_file() {
    let missing = std::env::temp_dir().join("trigrasp-no-such-dir/iiwa14.urdf");
    let err = expect_err(
        UrdfChain::from_file(&missing, IIWA14_BASE_LINK, IIWA14_FLANGE_LINK),
        &["trigrasp-no-such-dir", "cannot read"],
    );
    assert!(matches!(err, UrdfError::Io { .. }), "{err:?}");

    let truncated =
        std::env::temp_dir().join(format!("trigrasp-truncated-{}.urdf", std::process::id()));
    let xml = iiwa14_urdf_str();
    std::fs::write(&truncated, &xml[..xml.len() / 2]).unwrap();
    let result = UrdfChain::from_file(&truncated, IIWA14_BASE_LINK, IIWA14_FLANGE_LINK);
    let _ = std::fs::remove_file(&truncated);
    let name = truncated
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let err = expect_err(result, &[&name, "cannot parse URDF"]);
    assert!(matches!(err, UrdfError::Parse { .. }), "{err:?}");
}

#[test]
fn bad_joint_vectors_are_errors_naming_the_field() {
    let chain = iiwa_chain();
    let err = chain.forward(&[0.0; 6]).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, UrdfError::InvalidInput { .. }), "{err:?}");
    assert!(
        message.contains("q = 6 values") && message.contains("expected 7 values"),
        "{message}"
    );
    let err = chain.forward(&[]).unwrap_err().to_string();
    assert!(err.contains("q = 0 values"), "{err}");

    let mut q = [0.1; JOINT_COUNT];
    q[3] = f64::NAN;
    let err = chain.forward(&q).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, UrdfError::InvalidInput { .. }), "{err:?}");
    assert!(
        message.contains("q[3] (iiwa_joint_4) = NaN") && message.contains("finite"),
        "{message}"
    );
    q[3] = 0.0;
    q[6] = f64::NEG_INFINITY;
    let err = chain.forward(&q).unwrap_err().to_string();
    assert!(err.contains("q[6] (iiwa_joint_7) = -inf"), "{err}");
}

/// A two-link URDF whose first link's visual names `mesh` (inserted verbatim as the
/// `filename` attribute).
fn urdf_with_mesh(mesh: &str) -> String {
    format!(
        r#"<robot name="r">
  <link name="a">
    <visual><geometry><mesh filename="{mesh}"/></geometry></visual>
  </link>
  <link name="b"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>
"#
    )
}

#[test]
fn mesh_paths_cannot_escape_the_folder() {
    use grasp_core::arm::urdf::check_model_path;

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("robot.urdf");
    for hostile in [
        "../../etc/passwd",
        "meshes/../../secret.stl",
        "/etc/passwd",
        "\\\\server\\share\\x.stl",
        "C:\\Windows\\x.stl",
        "file:///etc/passwd",
        "http://example.invalid/x.stl",
        "package://iiwa/../../../etc/passwd",
        "package://../x.stl",
        "meshes/..",
        "",
    ] {
        std::fs::write(&path, urdf_with_mesh(hostile)).unwrap();
        let err = UrdfChain::from_file(&path, "a", "b").unwrap_err();
        assert!(
            matches!(&err, UrdfError::UnsafePath { path: p, link, .. } if p == hostile && link == "a"),
            "{hostile:?}: {err:?}"
        );
        let message = err.to_string();
        assert!(
            message.contains("robot.urdf") && message.contains("must lie inside its folder"),
            "{message}"
        );
        if !hostile.is_empty() {
            // The offending reference and its line (3) are named.
            assert!(message.contains(": line 3:"), "{message}");
        }
        assert!(check_model_path(hostile).is_err(), "{hostile:?}");
        // The in-memory entry points apply the same rule.
        assert!(UrdfChain::from_str(&urdf_with_mesh(hostile), "a", "b").is_err());
    }
    for (fine, resolved) in [
        ("meshes/link_1.stl", "meshes/link_1.stl"),
        ("./meshes/../link_1.stl", "link_1.stl"),
        (
            "package://iiwa_description/meshes/link_1.stl",
            "iiwa_description/meshes/link_1.stl",
        ),
    ] {
        std::fs::write(&path, urdf_with_mesh(fine)).unwrap();
        let chain = UrdfChain::from_file(&path, "a", "b").unwrap();
        assert_eq!(chain.dof(), 1);
        assert_eq!(
            check_model_path(fine).unwrap(),
            std::path::PathBuf::from(resolved)
        );
    }
}

#[test]
fn deep_nesting_and_huge_files_are_refused_before_parsing() {
    use grasp_core::arm::urdf::{MAX_URDF_BYTES, MAX_URDF_DEPTH};

    // Deep enough to overflow urdf-rs's recursion if it ever saw it.
    let deep = format!(
        "<robot name=\"r\">\n<link name=\"a\">{}{}</link></robot>",
        "<x>".repeat(100_000),
        "</x>".repeat(100_000)
    );
    let err = UrdfChain::from_str(&deep, "a", "a").unwrap_err();
    assert!(
        matches!(err, UrdfError::TooDeep { line: 2, limit, .. } if limit == MAX_URDF_DEPTH),
        "{err:?}"
    );
    // Comments, self-closing elements and quoted '>' do not count as nesting.
    let flat = urdf_with_mesh("m.stl").replace(
        "<link name=\"b\"/>",
        &format!(
            "<link name=\"b\"/>{}<!-- <x><x><x> -->",
            "<y k=\"a>b\"/>".repeat(1000)
        ),
    );
    assert_eq!(UrdfChain::from_str(&flat, "a", "b").unwrap().dof(), 1);

    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge.urdf");
    // A sparse file: the size check must refuse it before reading anything.
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(MAX_URDF_BYTES + 1)
        .unwrap();
    let err = UrdfChain::from_file(&huge, "a", "b").unwrap_err();
    assert!(matches!(err, UrdfError::TooLarge { .. }), "{err:?}");
    assert!(err.to_string().contains("huge.urdf"), "{err}");
}

#[test]
fn fifos_and_devices_are_refused_at_once_naming_the_kind() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("p.urdf");
    mkfifo(&fifo);
    let path = fifo.clone();
    let err = within_deadline("reading the FIFO p.urdf", Some(&fifo), move || {
        UrdfChain::from_file(&path, IIWA14_BASE_LINK, IIWA14_FLANGE_LINK).map(|c| c.dof())
    })
    .unwrap_err();
    assert!(matches!(err, UrdfError::NotRegularFile { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        format!("URDF file {}: not a regular file (a FIFO)", fifo.display())
    );
    let err = UrdfChain::from_file(dir.path(), "a", "b").unwrap_err();
    assert!(
        err.to_string()
            .ends_with("not a regular file (a directory)"),
        "{err}"
    );
    let err = within_deadline("reading /dev/zero as URDF", None, || {
        UrdfChain::from_file("/dev/zero", "a", "b").map(|c| c.dof())
    })
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "URDF file /dev/zero: not a regular file (a character device)"
    );
}

#[test]
fn infinite_position_limits_are_refused_naming_the_joint() {
    let joint = |kind: &str, lower: &str, upper: &str| {
        format!(
            r#"<robot name="r"><link name="a"/><link name="b"/>
            <joint name="j1" type="{kind}"><parent link="a"/><child link="b"/>
            <axis xyz="0 0 1"/><limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/>
            </joint></robot>"#
        )
    };
    for (kind, lower, upper, field, value) in [
        ("revolute", "-1", "inf", "limit upper", "inf"),
        ("revolute", "-inf", "1", "limit lower", "-inf"),
        ("prismatic", "-INF", "INF", "limit lower", "-inf"),
    ] {
        let err = UrdfChain::from_str(&joint(kind, lower, upper), "a", "b").unwrap_err();
        assert_eq!(
            err.to_string(),
            format!(
                "URDF <string>: joint 'j1': invalid {field} = {value}; expected a finite \
                 number (a {kind} joint has finite limits; an unbounded revolute joint is \
                 type=\"continuous\")"
            ),
            "{kind} [{lower}, {upper}]"
        );
    }
    // A continuous joint needs no limits and ignores the ones given.
    let chain = UrdfChain::from_str(&joint("continuous", "-inf", "inf"), "a", "b").unwrap();
    assert_eq!(chain.joint_limits()[0].upper, f64::INFINITY);
    // Huge finite limits stay accepted and print compactly when they are reversed.
    let err = UrdfChain::from_str(&joint("revolute", "1e300", "-1e300"), "a", "b").unwrap_err();
    assert!(err.to_string().contains("[1e300, -1e300]"), "{err}");
}
