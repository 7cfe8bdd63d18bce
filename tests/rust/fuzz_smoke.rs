//! The short fuzzing run of CI: every cargo-fuzz target's body (`grasp_fuzz_checks`)
//! over its checked-in seed corpus (`fuzz/corpus/<target>/`) plus a few thousand
//! deterministic mutations of it, on stable, in a few seconds of release build.
//!
//! A check fails on a broken promise it detects itself (an error without the file name, a
//! non-finite result, FK(IK(pose)) off the pose), on any panic, even one the library catches
//! (the panic hook below counts them, as libFuzzer's aborts on them), and on an input slower
//! than [`SLOW_INPUT`]. A failing input is written to `target/fuzz-smoke-failures/` so that
//! `cargo +nightly fuzz run <target> <file>` can replay it.
//!
//! The longer runs are by hand with cargo-fuzz; see `fuzz/README.md`. The seed corpus is
//! written by `cargo test --release -p grasp-fuzz-checks --test fuzz_smoke -- --ignored
//! write_seed_corpus` (deterministic; regressions found by the fuzzer are added by hand and
//! never overwritten).

#[path = "support/npy.rs"]
mod npy;
use npy::npy_f4;
use std::cell::Cell;
use std::collections::BTreeMap;
use std::io::{Cursor, Write};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::Once;
use std::time::{Duration, Instant};

use grasp_core::log::{BodyGeometry, EpisodeHeader, EpisodeRecorder, Geometry};
use grasp_core::objects::TriangleMesh;
use grasp_fuzz_checks::{Check, TARGETS};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mutations per target and run, sized so that no target takes much more than a second of
/// release build on one core (the IK, MCAP and policy checks take microseconds an input, the
/// URDF check, which parses a 12 kB document three times, a millisecond).
fn mutations(target: &str) -> usize {
    match target {
        "fuzz_urdf" => 1500,
        "fuzz_urdf_object" => 3000,
        "fuzz_mesh_stl" => 2000,
        "fuzz_mesh_obj" => 4000,
        "fuzz_mesh_ply" => 2000,
        _ => 20_000,
    }
}

/// The slowest a single input may be (a reader that loops or allocates without bound shows
/// up here long before it hangs CI).
const SLOW_INPUT: Duration = Duration::from_secs(5);

/// Largest checked-in corpus, bytes over all targets.
const MAX_CORPUS_BYTES: u64 = 1 << 20;

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz")
}

fn corpus(target: &str) -> Vec<(String, Vec<u8>)> {
    let dir = fuzz_dir().join("corpus").join(target);
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("corpus {}: {e}", dir.display()))
        .map(|entry| {
            let path = entry.expect("directory entry").path();
            let name = path.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&path).expect("corpus file"))
        })
        .collect();
    files.sort();
    files
}

thread_local! {
    /// Panics on this thread since the last look, caught or not.
    static PANICS: Cell<usize> = const { Cell::new(0) };
}

/// Counts every panic on the thread it happens on and prints it on one line (without the
/// backtrace: thousands of inputs, and the failing ones are saved for replay anyway).
fn install_panic_counter() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        std::panic::set_hook(Box::new(|info| {
            PANICS.with(|p| p.set(p.get() + 1));
            eprintln!("panic: {info}");
        }));
    });
}

/// Why one input failed.
fn run_one(check: Check, input: &[u8]) -> Option<String> {
    PANICS.with(|p| p.set(0));
    let start = Instant::now();
    let outcome = catch_unwind(AssertUnwindSafe(|| check(input)));
    let elapsed = start.elapsed();
    let panics = PANICS.with(|p| p.get());
    match outcome {
        Err(_) => Some("panic escaped the library".into()),
        Ok(_) if panics > 0 => Some(format!(
            "{panics} panic(s) inside the library (caught there, but a panic all the same)"
        )),
        Ok(Err(v)) => Some(format!("violation: {v}")),
        Ok(Ok(())) if elapsed > SLOW_INPUT => Some(format!("slow input: {elapsed:?}")),
        Ok(Ok(())) => None,
    }
}

/// Byte strings worth inserting for each target: tokens of its format and numbers that make
/// readers allocate, overflow or divide.
fn dictionary(target: &str) -> &'static [&'static [u8]] {
    match target {
        "fuzz_urdf" => &[
            b"<link name=\"a\">",
            b"</link>",
            b"<joint name=\"j\" type=\"prismatic\">",
            b"<mesh filename=\"../../etc/passwd\"/>",
            b"<mesh filename=\"/etc/passwd\"/>",
            b"package://",
            b"nan",
            b"inf",
            b"1e308",
            b"<a><a><a><a><a><a><a><a>",
            b"<!--",
            b"version=\"1.2\"",
            b"quat_xyzw=\"0 0 0 0\"",
        ],
        "fuzz_urdf_object" => &[
            b"<link name=\"a\">",
            b"</link>",
            b"<collision><geometry><mesh filename=\"m.obj\"/></geometry></collision>",
            b"<mesh filename=\"package://p/../../x.obj\"/>",
            b"scale=\"-1 0 1e308\"",
            b"<mass value=\"nan\"/>",
            b"<contact><lateral_friction value=\"inf\"/></contact>",
            b"<gazebo><mu1>1e9</mu1></gazebo>",
            b"rpy=\"1e308 0 0\"",
            b"<a><a><a><a><a><a><a><a>",
            b"<!--",
        ],
        "fuzz_mesh_obj" => &[
            b"v 0 0 0\n",
            b"f 1 2 3\n",
            b"f -1 -2 -3\n",
            b"f 1/1/1 2/2/2 3/3/3 4/4/4\n",
            b"nan",
            b"inf",
            b"1e308",
            b"-0",
            b"4294967296",
            b"mtllib x.mtl\n",
            b"o part\n",
        ],
        "fuzz_mesh_stl" => &[
            b"solid ",
            b"facet normal 0 0 1\n",
            b"outer loop\n",
            b"vertex 0 0 0\n",
            b"endloop\nendfacet\n",
            b"endsolid\n",
            b"\xff\xff\xff\xff",
            b"\x00\x00\xc0\x7f",
            b"\x00\x00\x80\x7f",
            b"nan",
        ],
        "fuzz_mesh_ply" => &[
            b"ply\n",
            b"format ascii 1.0\n",
            b"format binary_little_endian 1.0\n",
            b"format binary_big_endian 1.0\n",
            b"element vertex 4294967295\n",
            b"element face 3\n",
            b"property float x\n",
            b"property list uchar int vertex_indices\n",
            b"property list uint uint vertex_index\n",
            b"end_header\n",
            b"\xff\xff\xff\xff",
            b"\x00\x00\xc0\x7f",
            b"nan",
            b"-1",
        ],
        "fuzz_mcap" => &[
            b"\x89MCAP0\r\n",
            b"\xff\xff\xff\xff\xff\xff\xff\xff",
            b"\x00\x00\x00\x00\x00\x00\x00\x40",
            b"zstd",
            b"\x28\xb5\x2f\xfd",
            b"\x00\x00\x00\x00",
            b"trigrasp.episode",
        ],
        "fuzz_policy_npz" => &[
            b"PK\x03\x04",
            b"PK\x01\x02",
            b"PK\x05\x06",
            b"\x93NUMPY\x01\x00",
            b"'shape': (99999999, 99999999)",
            b"'descr': '<f8'",
            b"\xff\xff\xff\xff",
            b"\x00\x00\xc0\x7f",
            b"layers.9.weight.npy",
        ],
        _ => &[
            b"\x00\x00\x00\x00\x00\x00\xf8\x7f",
            b"\x00\x00\x00\x00\x00\x00\xf0\x7f",
            b"\xff\xff\xff\xff\xff\xff\xef\x7f",
            b"\x01\x01\x01\x01",
            b"\x00\x00\x00\x00\x00\x00\x00\x00",
        ],
    }
}

/// One deterministic mutation of `seed`: one to four edits of the kinds libFuzzer makes.
fn mutate(rng: &mut ChaCha8Rng, seed: &[u8], others: &[&[u8]], dict: &[&[u8]]) -> Vec<u8> {
    let mut data = seed.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        let len = data.len();
        let at = if len == 0 {
            0
        } else {
            rng.random_range(0..len)
        };
        match rng.random_range(0..9u32) {
            // Flip a bit.
            0 if len > 0 => data[at] ^= 1 << rng.random_range(0..8),
            // Set a byte to a boundary value.
            1 if len > 0 => data[at] = [0u8, 0xff, 0x7f, 0x80, b'0', b'9'][rng.random_range(0..6)],
            // Truncate.
            2 => data.truncate(at),
            // Insert random bytes.
            3 => {
                let n = rng.random_range(1..16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.random()).collect();
                data.splice(at..at, bytes);
            }
            // Repeat a chunk many times (huge counts, deep nesting).
            4 if len > 0 => {
                let end = (at + rng.random_range(1..32)).min(len);
                let chunk = data[at..end].to_vec();
                let times = rng.random_range(2..200);
                let repeated: Vec<u8> = chunk.repeat(times);
                data.splice(at..at, repeated);
            }
            // Delete a range.
            5 if len > 0 => {
                let end = (at + rng.random_range(1..64)).min(len);
                data.drain(at..end);
            }
            // Insert a dictionary token.
            6 if !dict.is_empty() => {
                let token = dict[rng.random_range(0..dict.len())];
                data.splice(at..at, token.iter().copied());
            }
            // Overwrite with a little-endian integer that readers take as a length or count.
            7 if len >= 8 => {
                let at = rng.random_range(0..=len - 8);
                let v: u64 =
                    [u64::MAX, 1 << 62, 1 << 32, u32::MAX as u64, 0, 1][rng.random_range(0..6)];
                let width = [2usize, 4, 8][rng.random_range(0..3)];
                data[at..at + width].copy_from_slice(&v.to_le_bytes()[..width]);
            }
            // Splice in part of another seed.
            _ if !others.is_empty() => {
                let other = others[rng.random_range(0..others.len())];
                if !other.is_empty() {
                    let from = rng.random_range(0..other.len());
                    let to = (from + rng.random_range(1..256)).min(other.len());
                    data.splice(at..at, other[from..to].iter().copied());
                }
            }
            _ => {}
        }
    }
    data
}

/// Runs `check` over the corpus and its [`mutations`]; panics listing every failure.
fn smoke(target: &str, check: Check) {
    install_panic_counter();
    let seeds = corpus(target);
    assert!(!seeds.is_empty(), "no seed corpus for {target}");
    let mut failures: BTreeMap<String, String> = BTreeMap::new();
    let failure_dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../target/fuzz-smoke-failures")
        .join(target);
    let mut record = |name: String, input: &[u8], why: String| {
        if failures.len() < 20 {
            let _ = std::fs::create_dir_all(&failure_dir);
            let path = failure_dir.join(&name);
            let _ = std::fs::write(&path, input);
            failures.insert(name, format!("{why} (input in {})", path.display()));
        }
    };
    let start = Instant::now();
    for (name, bytes) in &seeds {
        if let Some(why) = run_one(check, bytes) {
            record(format!("seed-{name}"), bytes, why);
        }
    }
    let others: Vec<&[u8]> = seeds.iter().map(|(_, b)| b.as_slice()).collect();
    let dict = dictionary(target);
    // Seeded by the target name, so each target sees its own but always the same inputs.
    let mut rng =
        ChaCha8Rng::seed_from_u64(target.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
        }));
    let count = mutations(target);
    for i in 0..count {
        let (_, seed) = &seeds[i % seeds.len()];
        let input = mutate(&mut rng, seed, &others, dict);
        if let Some(why) = run_one(check, &input) {
            record(format!("mutation-{i}"), &input, why);
        }
    }
    println!(
        "{target}: {} seeds + {count} mutations in {:.2} s",
        seeds.len(),
        start.elapsed().as_secs_f64()
    );
    assert!(
        failures.is_empty(),
        "{target}: {} failing input(s):\n{}",
        failures.len(),
        failures
            .iter()
            .map(|(k, v)| format!("  {k}: {v}"))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

fn check_of(target: &str) -> Check {
    TARGETS
        .iter()
        .find(|(name, _)| *name == target)
        .map(|(_, check)| *check)
        .unwrap_or_else(|| panic!("no check for {target}"))
}

#[test]
fn fuzz_urdf() {
    smoke("fuzz_urdf", check_of("fuzz_urdf"));
}

#[test]
fn fuzz_urdf_object() {
    smoke("fuzz_urdf_object", check_of("fuzz_urdf_object"));
}

#[test]
fn fuzz_mesh_obj() {
    smoke("fuzz_mesh_obj", check_of("fuzz_mesh_obj"));
}

#[test]
fn fuzz_mesh_stl() {
    smoke("fuzz_mesh_stl", check_of("fuzz_mesh_stl"));
}

#[test]
fn fuzz_mesh_ply() {
    smoke("fuzz_mesh_ply", check_of("fuzz_mesh_ply"));
}

#[test]
fn fuzz_mcap() {
    smoke("fuzz_mcap", check_of("fuzz_mcap"));
}

#[test]
fn fuzz_policy_npz() {
    smoke("fuzz_policy_npz", check_of("fuzz_policy_npz"));
}

#[test]
fn fuzz_ik() {
    smoke("fuzz_ik", check_of("fuzz_ik"));
}

/// Every cargo-fuzz target has a check and a corpus, and the corpus stays small.
#[test]
fn targets_corpora_and_manifest_agree() {
    let manifest = std::fs::read_to_string(fuzz_dir().join("Cargo.toml")).expect("fuzz/Cargo.toml");
    let mut total = 0u64;
    for (name, _) in TARGETS {
        assert!(
            manifest.contains(&format!("name = \"{name}\"")),
            "{name} is not a [[bin]] of fuzz/Cargo.toml"
        );
        assert!(
            fuzz_dir().join(format!("fuzz_targets/{name}.rs")).is_file(),
            "fuzz/fuzz_targets/{name}.rs is missing"
        );
        let seeds = corpus(name);
        assert!(!seeds.is_empty(), "{name} has no seeds");
        total += seeds.iter().map(|(_, b)| b.len() as u64).sum::<u64>();
    }
    assert!(
        total < MAX_CORPUS_BYTES,
        "the checked-in corpus is {total} bytes; keep it under {MAX_CORPUS_BYTES}"
    );
}

/// The harness itself fails on a panic the library catches, on one it does not, and on a
/// violation: a smoke test that cannot fail would prove nothing.
#[test]
fn harness_detects_panics_and_violations() {
    install_panic_counter();
    fn caught(_: &[u8]) -> Result<(), grasp_fuzz_checks::Violation> {
        let _ = catch_unwind(|| panic!("deliberate panic, caught inside"));
        Ok(())
    }
    fn escaping(data: &[u8]) -> Result<(), grasp_fuzz_checks::Violation> {
        // Indexing out of bounds, as a careless reader would.
        let _ = data[data.len() + 1];
        Ok(())
    }
    fn broken(_: &[u8]) -> Result<(), grasp_fuzz_checks::Violation> {
        Err(grasp_fuzz_checks::Violation("deliberate".into()))
    }
    fn fine(_: &[u8]) -> Result<(), grasp_fuzz_checks::Violation> {
        Ok(())
    }
    assert!(run_one(caught, b"x")
        .unwrap()
        .contains("inside the library"));
    assert!(run_one(escaping, b"x").unwrap().contains("escaped"));
    assert!(run_one(broken, b"x").unwrap().contains("deliberate"));
    assert_eq!(run_one(fine, b"x"), None);
}

// ---------------------------------------------------------------------------------------------
// Seed corpus

fn write_seed(target: &str, name: &str, bytes: &[u8]) {
    let dir = fuzz_dir().join("corpus").join(target);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(name), bytes).unwrap();
}

fn npz(arrays: &[(&str, Vec<u8>)], deflate: bool) -> Vec<u8> {
    let mut zip = zip::ZipWriter::new(Cursor::new(Vec::new()));
    let method = if deflate {
        zip::CompressionMethod::Deflated
    } else {
        zip::CompressionMethod::Stored
    };
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(method)
        .last_modified_time(zip::DateTime::default());
    for (name, bytes) in arrays {
        zip.start_file(format!("{name}.npy"), options).unwrap();
        zip.write_all(bytes).unwrap();
    }
    zip.finish().unwrap().into_inner()
}

fn recorded_episode() -> Vec<u8> {
    let mut rec = EpisodeRecorder::new(Cursor::new(Vec::new()), "seed").unwrap();
    rec.episode_header(&EpisodeHeader::new(7, r#"{"max_steps":2}"#, "cube"))
        .unwrap();
    let bodies = [BodyGeometry {
        name: "cube".into(),
        shapes: vec![(
            Isometry3::identity(),
            Geometry::Box {
                half_extents: Vector3::new(0.02, 0.02, 0.02),
            },
        )],
    }];
    rec.scene(0.0, &bodies).unwrap();
    for step in 0..2 {
        let t = step as f64 * 0.04;
        rec.body_poses(t, &[("cube", Isometry3::translation(0.6, 0.0, 0.02))])
            .unwrap();
        rec.action(t, &[0.1, -0.2, 0.0, 1.0]).unwrap();
        rec.observation(t, &[0.5; 6]).unwrap();
    }
    rec.depth_image(0.08, 2, 2, &[0.9, 0.91, 0.92, 0.93], "camera")
        .unwrap();
    rec.finish().unwrap().into_inner()
}

/// The same messages without compression or CRCs (CRC 0 means "not computed" in MCAP), so
/// that mutations reach the record parsers instead of stopping at a checksum.
fn plain_episode(recorded: &[u8]) -> Vec<u8> {
    let mut writer = mcap::WriteOptions::new()
        .compression(None)
        .calculate_chunk_crcs(false)
        .calculate_data_section_crc(false)
        .calculate_summary_section_crc(false)
        .library("trigrasp fuzz seed")
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let log = grasp_core::log::EpisodeLog::from_bytes(recorded, "seed").unwrap();
    for (name, values) in log.metadata_records() {
        writer
            .write_metadata(&mcap::records::Metadata {
                name: name.clone(),
                metadata: values.clone(),
            })
            .unwrap();
    }
    for message in mcap::MessageStream::new(recorded).unwrap() {
        writer.write(&message.unwrap()).unwrap();
    }
    writer.finish().unwrap();
    writer.into_inner().into_inner()
}

/// A record: opcode, u64 length, body.
fn mcap_record(opcode: u8, body: &[u8]) -> Vec<u8> {
    let mut out = vec![opcode];
    out.extend_from_slice(&(body.len() as u64).to_le_bytes());
    out.extend_from_slice(body);
    out
}

/// Regression of `fuzz_mcap`: an uncompressed chunk whose only record claims 100 bytes but
/// has 4 (mcap's linear reader subtracted past zero).
fn mcap_chunk_overrun() -> Vec<u8> {
    let mut out = mcap::MAGIC.to_vec();
    let mut header = Vec::new();
    header.extend_from_slice(&0u32.to_le_bytes()); // profile ""
    header.extend_from_slice(&1u32.to_le_bytes());
    header.push(b'x'); // library "x"
    out.extend(mcap_record(0x01, &header));
    let mut inner = vec![0x05];
    inner.extend_from_slice(&100u64.to_le_bytes());
    inner.extend_from_slice(&[0; 4]);
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&[0; 28]); // times, uncompressed size, CRC 0 (unchecked)
    chunk.extend_from_slice(&0u32.to_le_bytes()); // compression ""
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&inner);
    out.extend(mcap_record(0x06, &chunk));
    out.extend(mcap_record(0x02, &[0; 20]));
    out.extend_from_slice(mcap::MAGIC);
    out
}

/// IK inputs in the byte language of `grasp_fuzz_checks::ik`: an arm choice, joints, then a pose.
fn ik_seed(rng: &mut ChaCha8Rng, arm: u8) -> Vec<u8> {
    let mut out = vec![arm];
    let value = |out: &mut Vec<u8>, rng: &mut ChaCha8Rng| {
        out.push(2 + rng.random_range(0..14u8));
        out.extend_from_slice(&rng.random::<i16>().to_le_bytes());
    };
    for _ in 0..7 {
        value(&mut out, rng);
    }
    out.push(rng.random_range(0..3u8));
    for _ in 0..12 {
        value(&mut out, rng);
    }
    out.push(rng.random());
    for _ in 0..4 {
        value(&mut out, rng);
    }
    for _ in 0..10 {
        out.push(rng.random());
    }
    out
}

/// Object URDFs of the kinds simulators ship: PyBullet's (a `<contact>` friction, an inertial
/// mass, a scaled collision mesh and a visual one) and Gazebo's (`package://`, `<mu1>`).
const OBJECT_URDF_SEEDS: [(&str, &str); 2] = [
    (
        "pybullet-mug.urdf",
        r#"<?xml version="1.0"?>
<robot name="mug">
  <link name="base_link">
    <contact><lateral_friction value="0.8"/><rolling_friction value="0.001"/></contact>
    <inertial><origin xyz="0 0 0.02"/><mass value="0.25"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><mesh filename="mug_visual.obj" scale="1 1 1"/></geometry></visual>
    <collision><origin rpy="1.5707963 0 0" xyz="0 0 0.01"/>
      <geometry><mesh filename="meshes/mug.stl" scale="0.001 0.001 0.001"/></geometry></collision>
  </link>
</robot>
"#,
    ),
    (
        "gazebo-duck.urdf",
        r#"<robot name="duck">
  <link name="world"/>
  <link name="duck">
    <visual><geometry><mesh filename="package://ducks/meshes/duck.ply"/></geometry></visual>
  </link>
  <joint name="fix" type="fixed"><parent link="world"/><child link="duck"/></joint>
  <gazebo reference="duck"><mu1>0.6</mu1><mu2>0.6</mu2></gazebo>
</robot>
"#,
    ),
];

/// Writes the generated part of the seed corpus (deterministic; run by hand, see the top).
#[test]
#[ignore = "writes fuzz/corpus; run by hand when the formats change"]
fn write_seed_corpus() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    for (name, file) in [
        ("iiwa14.urdf", "assets/iiwa14/iiwa14.urdf"),
        ("robotiq3f.urdf", "assets/robotiq3f/robotiq3f.urdf"),
    ] {
        write_seed("fuzz_urdf", name, &std::fs::read(root.join(file)).unwrap());
    }
    write_seed(
        "fuzz_urdf",
        "small-chain.urdf",
        br#"<robot name="r" version="1.2">
  <link name="a"><visual><geometry><mesh filename="meshes/a.stl" scale="1 1 1"/></geometry></visual></link>
  <link name="b"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="c"/>
  <joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1" quat_xyzw="0 0 0 1"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.5" effort="10" velocity="1"/></joint>
  <joint name="spin" type="continuous"><parent link="b"/><child link="c"/>
    <origin xyz="0.2 0 0" rpy="0 1.5707963 0"/><axis xyz="1 0 0"/></joint>
</robot>
"#,
    );

    for (name, text) in OBJECT_URDF_SEEDS {
        write_seed("fuzz_urdf_object", name, text.as_bytes());
    }

    let cube = TriangleMesh::cuboid(Vector3::new(0.05, 0.04, 0.03));
    write_seed("fuzz_mesh_obj", "cube.obj", cube.to_obj_string().as_bytes());
    write_seed(
        "fuzz_mesh_obj",
        "quads-negative-indices.obj",
        b"# unit cube in mm, quads, relative indices\no cube\n\
          v 0 0 0\nv 40 0 0\nv 40 40 0\nv 0 40 0\nv 0 0 40\nv 40 0 40\nv 40 40 40\nv 0 40 40\n\
          vn 0 0 1\nvt 0 0\n\
          f -8 -5 -6 -7\nf -4 -3 -2 -1\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8\n",
    );
    write_seed(
        "fuzz_mesh_obj",
        "tetra-slashes.obj",
        b"v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nvt 0 0\nvn 0 0 1\n\
          f 1/1/1 3/1/1 2/1/1\nf 1/1 2/1 4/1\nf 1//1 4//1 3//1\nf 2 3 4\n",
    );
    write_seed("fuzz_mesh_stl", "cube-binary.stl", &cube.to_binary_stl());
    write_seed(
        "fuzz_mesh_stl",
        "tetra-ascii.stl",
        b"solid tetra\n\
          facet normal 0 0 -1\n outer loop\n  vertex 0 0 0\n  vertex 0 0.05 0\n  vertex 0.05 0 0\n endloop\nendfacet\n\
          facet normal 0 -1 0\n outer loop\n  vertex 0 0 0\n  vertex 0.05 0 0\n  vertex 0 0 0.05\n endloop\nendfacet\n\
          facet normal -1 0 0\n outer loop\n  vertex 0 0 0\n  vertex 0 0 0.05\n  vertex 0 0.05 0\n endloop\nendfacet\n\
          facet normal 1 1 1\n outer loop\n  vertex 0.05 0 0\n  vertex 0 0.05 0\n  vertex 0 0 0.05\n endloop\nendfacet\n\
          endsolid tetra\n",
    );

    // Meshes as exports come: every defect the repair mends, in one small file each.
    let mut flipped = cube.clone();
    flipped.triangles[4].swap(0, 1);
    flipped.triangles.push(flipped.triangles[0]);
    write_seed(
        "fuzz_mesh_obj",
        "repair-winding-duplicate.obj",
        flipped.to_obj_string().as_bytes(),
    );
    let mut holed = TriangleMesh::uv_sphere(0.03, 8, 4);
    holed.triangles.drain(10..12);
    write_seed(
        "fuzz_mesh_obj",
        "repair-hole.obj",
        holed.to_obj_string().as_bytes(),
    );
    write_seed(
        "fuzz_mesh_obj",
        "repair-unwelded-degenerate-parts.obj",
        b"v 0 0 0\nv 0.04 0 0\nv 0 0.04 0\nv 0 0 0.04\nv 0.04 0 0\nv 0.02 0 0\n\
          f 1 3 2\nf 1 2 4\nf 1 4 3\nf 5 3 4\nf 1 6 2\n\
          v 0.1 0 0\nv 0.14 0 0\nv 0.1 0.04 0\nv 0.1 0 0.04\n\
          f 7 8 9\nf 7 10 8\nf 7 9 10\nf 8 10 9\n",
    );
    write_seed(
        "fuzz_mesh_stl",
        "repair-flipped.stl",
        &flipped.to_binary_stl(),
    );
    let tetra = TriangleMesh {
        vertices: vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.05, 0.0, 0.0),
            Point3::new(0.0, 0.05, 0.0),
            Point3::new(0.0, 0.0, 0.05),
        ],
        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
    };
    write_seed(
        "fuzz_mesh_ply",
        "cube-binary-le.ply",
        &cube.to_binary_ply(false),
    );
    write_seed(
        "fuzz_mesh_ply",
        "tetra-binary-be.ply",
        &tetra.to_binary_ply(true),
    );
    write_seed(
        "fuzz_mesh_ply",
        "cube-ascii-extras.ply",
        b"ply\nformat ascii 1.0\ncomment quads, normals, colours, an edge element\n\
          element vertex 8\nproperty float x\nproperty float y\nproperty float z\n\
          property float nx\nproperty uchar red\n\
          element face 6\nproperty list uchar int vertex_indices\n\
          element edge 1\nproperty int vertex1\nproperty int vertex2\nend_header\n\
          0 0 0 1 255\n0.04 0 0 1 255\n0 0.04 0 1 255\n0.04 0.04 0 1 255\n\
          0 0 0.04 1 255\n0.04 0 0.04 1 255\n0 0.04 0.04 1 255\n0.04 0.04 0.04 1 255\n\
          4 0 2 3 1\n4 4 5 7 6\n4 0 1 5 4\n4 1 3 7 5\n4 3 2 6 7\n4 2 0 4 6\n0 1\n",
    );

    let recorded = recorded_episode();
    write_seed("fuzz_mcap", "episode-zstd.mcap", &recorded);
    write_seed("fuzz_mcap", "episode-plain.mcap", &plain_episode(&recorded));
    write_seed(
        "fuzz_mcap",
        "regression-chunk-overrun.mcap",
        &mcap_chunk_overrun(),
    );

    let actor = [
        (
            "layers.0.weight",
            npy_f4(&[3, 2], &[0.5, -0.25, 1.0, 0.0, -1.0, 2.0]),
        ),
        ("layers.0.bias", npy_f4(&[3], &[0.1, 0.0, -0.1])),
        ("layers.1.weight", npy_f4(&[1, 3], &[1.0, -1.0, 0.5])),
        ("layers.1.bias", npy_f4(&[1], &[0.0])),
    ];
    write_seed("fuzz_policy_npz", "actor-stored.npz", &npz(&actor, false));
    write_seed("fuzz_policy_npz", "actor-deflated.npz", &npz(&actor, true));
    let mut normalised = actor.to_vec();
    normalised.push(("obs_mean", npy_f4(&[2], &[0.0, 1.0])));
    normalised.push(("obs_scale", npy_f4(&[2], &[2.0, 0.5])));
    normalised.push(("obs_clip", npy_f4(&[], &[5.0])));
    normalised.push(("activation", npy_f4(&[], &[1.0])));
    write_seed(
        "fuzz_policy_npz",
        "actor-normalised.npz",
        &npz(&normalised, false),
    );

    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for (i, arm) in [0u8, 1, 2, 3, 0, 1].into_iter().enumerate() {
        write_seed("fuzz_ik", &format!("values-{i}"), &ik_seed(&mut rng, arm));
    }
    write_seed("fuzz_ik", "zeros", &[0u8; 64]);
}
