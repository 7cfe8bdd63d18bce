//! Episode logs (MCAP): bit-exact round trips, the Foxglove structure of `/tf` and `/scene`,
//! and hostile input (truncation at every offset, garbage, huge lengths, bit flips); recordings
//! that are dropped or hit a write error leave no file under their name.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::fs;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::path::Path;
use std::process::Command;
use std::rc::Rc;

use grasp_core::log::{
    self, foxglove, ActionMsg, BodyGeometry, Contact, ContactsMsg, EpisodeHeader, EpisodeLog,
    EpisodeRecorder, Geometry, GripperStatusMsg, JointState, LogError, LogSummary, RewardMsg,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

#[path = "support/fifo.rs"]
mod fifo;
use fifo::{mkfifo, within_deadline};

/// A finite f64 from random bits: every exponent and mantissa pattern, subnormals included.
fn any_finite(rng: &mut ChaCha8Rng) -> f64 {
    loop {
        let v = f64::from_bits(rng.random::<u64>());
        if v.is_finite() {
            return v;
        }
    }
}

/// Awkward decimal values, then random bit patterns.
fn hard_floats(rng: &mut ChaCha8Rng, n: usize) -> Vec<f64> {
    let mut v = vec![
        0.1 + 0.2,
        -0.0,
        0.0,
        f64::MIN_POSITIVE,
        f64::MIN_POSITIVE / 3.0,
        5e-324,
        f64::MAX,
        f64::MIN,
        1.0 / 3.0,
        2.0f64.sqrt(),
        9007199254740993.0,
        1e23,
        8.98846567431158e307,
    ];
    while v.len() < n {
        if rng.random::<bool>() {
            v.push(any_finite(rng));
        } else {
            v.push(rng.random_range(-2.0..2.0));
        }
    }
    v.truncate(n);
    v
}

fn random_pose(rng: &mut ChaCha8Rng) -> Isometry3<f64> {
    let axis = Vector3::new(
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
        rng.random_range(-1.0..1.0),
    );
    Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.0..1.0),
        ),
        UnitQuaternion::from_scaled_axis(axis * 3.0),
    )
}

fn scene_bodies() -> Vec<BodyGeometry> {
    vec![
        BodyGeometry {
            name: "table".into(),
            shapes: vec![(
                Isometry3::translation(0.0, 0.0, -0.025),
                Geometry::Box {
                    half_extents: Vector3::new(0.5, 0.4, 0.025),
                },
            )],
        },
        BodyGeometry {
            name: "object".into(),
            shapes: vec![
                (
                    Isometry3::identity(),
                    Geometry::Cylinder {
                        radius: 0.03,
                        half_height: 0.05,
                    },
                ),
                (
                    Isometry3::translation(0.0, 0.0, 0.08),
                    Geometry::Sphere { radius: 0.02 },
                ),
                (
                    Isometry3::translation(0.05, 0.0, 0.0),
                    Geometry::Capsule {
                        radius: 0.01,
                        half_height: 0.04,
                    },
                ),
                (
                    Isometry3::identity(),
                    Geometry::Hull {
                        vertices: vec![
                            Point3::new(0.0, 0.0, 0.0),
                            Point3::new(0.1, 0.0, 0.0),
                            Point3::new(0.0, 0.1, 0.0),
                            Point3::new(0.0, 0.0, 0.1),
                        ],
                        triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
                    },
                ),
            ],
        },
    ]
}

const JOINTS: [&str; 7] = [
    "iiwa_joint_1",
    "iiwa_joint_2",
    "iiwa_joint_3",
    "iiwa_joint_4",
    "iiwa_joint_5",
    "iiwa_joint_6",
    "iiwa_joint_7",
];

struct Recorded {
    actions: Vec<Vec<f64>>,
    observations: Vec<Vec<f64>>,
    poses: Vec<Vec<(String, Isometry3<f64>)>>,
    depth: Vec<f32>,
    header: EpisodeHeader,
}

/// Records a complete episode of `steps` steps on every channel.
fn record_episode<W: std::io::Write + std::io::Seek>(
    recorder: &mut EpisodeRecorder<W>,
    steps: usize,
    seed: u64,
) -> Recorded {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let header = EpisodeHeader::new(seed, r#"{"action_type":1,"max_steps":200}"#, "mug");
    recorder.episode_header(&header).unwrap();
    let bodies = scene_bodies();
    assert!(recorder.scene(0.0, &bodies).unwrap());
    let (w, h) = (8u32, 6u32);
    let depth: Vec<f32> = (0..w * h).map(|i| 0.3 + i as f32 * 1e-3).collect();
    let mut recorded = Recorded {
        actions: Vec::new(),
        observations: Vec::new(),
        poses: Vec::new(),
        depth: depth.clone(),
        header,
    };
    for step in 0..steps {
        // 25 control steps per second of simulated time, exact in ns.
        let t = step as f64 * 0.04;
        let poses: Vec<(String, Isometry3<f64>)> = ["table", "object", "gripper"]
            .iter()
            .map(|n| (n.to_string(), random_pose(&mut rng)))
            .collect();
        let refs: Vec<(&str, Isometry3<f64>)> =
            poses.iter().map(|(n, p)| (n.as_str(), *p)).collect();
        recorder.body_poses(t, &refs).unwrap();
        // The same geometry again is not rewritten.
        assert!(!recorder.scene(t, &bodies).unwrap());
        let action = hard_floats(&mut rng, 4);
        recorder.action(t, &action).unwrap();
        let observation = hard_floats(&mut rng, 24);
        recorder.observation(t, &observation).unwrap();
        recorder
            .message(
                log::TOPIC_JOINTS,
                t,
                &JointState {
                    names: JOINTS.iter().map(|s| s.to_string()).collect(),
                    position: hard_floats(&mut rng, 7),
                    velocity: hard_floats(&mut rng, 7),
                },
            )
            .unwrap();
        let status = grasp_core::gripper::GripperStatus::default();
        recorder
            .message(
                log::TOPIC_GRIPPER,
                t,
                &GripperStatusMsg::new(&status, vec![0.1; 9]),
            )
            .unwrap();
        recorder
            .message(
                log::TOPIC_REWARD,
                t,
                &RewardMsg {
                    total: -0.5,
                    terms: BTreeMap::from([("distance".into(), -0.4), ("time".into(), -0.1)]),
                },
            )
            .unwrap();
        recorder
            .message(
                log::TOPIC_CONTACTS,
                t,
                &ContactsMsg {
                    contacts: vec![Contact {
                        point: [0.6, 0.0, 0.05],
                        normal: [0.0, 1.0, 0.0],
                        force: 3.5,
                        phalanx: "finger_a_link_2".into(),
                    }],
                },
            )
            .unwrap();
        if step % 10 == 0 {
            recorder
                .depth_image(t, w, h, &depth, "camera_depth_optical_frame")
                .unwrap();
        }
        recorded.actions.push(action);
        recorded.observations.push(observation);
        recorded.poses.push(poses);
    }
    recorded
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn pose_bits(p: &Isometry3<f64>) -> Vec<u64> {
    let t = p.translation.vector;
    let q = p.rotation.quaternion().coords;
    bits(&[t.x, t.y, t.z, q.x, q.y, q.z, q.w])
}

#[test]
fn episode_round_trips_bit_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.mcap");
    let mut recorder = EpisodeRecorder::create(&path).unwrap();
    let steps = 120;
    let recorded = record_episode(&mut recorder, steps, 7);
    recorder.finish().unwrap();

    let log = EpisodeLog::open(&path).unwrap();
    let actions = log.actions().unwrap();
    assert_eq!(actions.len(), steps);
    for (got, want) in actions.iter().zip(&recorded.actions) {
        assert_eq!(
            bits(got),
            bits(want),
            "action {want:?} came back as {got:?}"
        );
    }
    let observations = log.observations().unwrap();
    assert_eq!(observations.len(), steps);
    for (got, want) in observations.iter().zip(&recorded.observations) {
        assert_eq!(bits(got), bits(want));
    }
    let poses = log.body_poses().unwrap();
    assert_eq!(poses.len(), steps);
    for (i, (got, want)) in poses.iter().zip(&recorded.poses).enumerate() {
        assert_eq!(got.log_time, i as u64 * 40_000_000);
        assert_eq!(got.bodies.len(), want.len());
        for ((gn, gp), (wn, wp)) in got.bodies.iter().zip(want) {
            assert_eq!(gn, wn);
            assert_eq!(pose_bits(gp), pose_bits(wp), "pose of {wn} at step {i}");
        }
    }
    let joints = log.decode::<JointState>(log::TOPIC_JOINTS).unwrap();
    assert_eq!(joints.len(), steps);
    assert_eq!(joints[0].1.names.len(), 7);
    assert_eq!(log.episode_header().unwrap(), Some(recorded.header.clone()));

    let images = log.decode::<foxglove::RawImage>(log::TOPIC_DEPTH).unwrap();
    assert_eq!(images.len(), steps.div_ceil(10));
    let image = &images[0].1;
    assert_eq!(
        (
            image.encoding.as_str(),
            image.width,
            image.height,
            image.step
        ),
        ("32FC1", 8, 6, 32)
    );
    assert_eq!(image.pixels_f32().unwrap(), recorded.depth);

    let summary = log.summary();
    let count = |topic: &str| {
        summary
            .channels
            .iter()
            .find(|c| c.topic == topic)
            .map(|c| c.messages)
    };
    assert_eq!(count(log::TOPIC_TF), Some(steps as u64));
    assert_eq!(count(log::TOPIC_SCENE), Some(1));
    assert_eq!(count(log::TOPIC_ACTION), Some(steps as u64));
    assert_eq!(count(log::TOPIC_CONTACTS), Some(steps as u64));
    assert_eq!(summary.start_ns, Some(0));
    assert_eq!(summary.end_ns, Some((steps as u64 - 1) * 40_000_000));
    assert!((summary.duration_s - (steps - 1) as f64 * 0.04).abs() < 1e-9);
    assert_eq!(summary.episode.as_ref(), Some(&recorded.header));
    let schema = |topic: &str| {
        summary
            .channels
            .iter()
            .find(|c| c.topic == topic)
            .map(|c| c.schema.as_str())
    };
    assert_eq!(schema(log::TOPIC_TF), Some("foxglove.FrameTransforms"));
    assert_eq!(schema(log::TOPIC_SCENE), Some("foxglove.SceneUpdate"));
    assert_eq!(schema(log::TOPIC_DEPTH), Some("foxglove.RawImage"));
    assert_eq!(schema(log::TOPIC_REWARD), Some("trigrasp.Reward"));
    assert!(summary
        .channels
        .iter()
        .all(|c| c.message_encoding == "json"));
    let text = summary.to_string();
    assert!(
        text.contains("/gripper/status") && text.contains("seed 7"),
        "{text}"
    );
    let json = serde_json::to_string(&summary).unwrap();
    let back: LogSummary = serde_json::from_str(&json).unwrap();
    assert_eq!(back, summary);
    println!("{text}");
    // To open the episode in Foxglove: TRIGRASP_KEEP_LOG=/some/dir cargo test ...
    if let Ok(keep) = std::env::var("TRIGRASP_KEEP_LOG") {
        let kept = std::path::Path::new(&keep).join("episode.mcap");
        std::fs::copy(&path, &kept).unwrap();
        println!("kept {}", kept.display());
    }
    println!(
        "{} steps: {} bytes",
        steps,
        std::fs::metadata(&path).unwrap().len()
    );
}

/// Batched environments hand recorders and logs between threads.
#[test]
fn recorder_and_log_are_send() {
    fn send<T: Send>() {}
    fn sync<T: Sync>() {}
    send::<EpisodeRecorder>();
    send::<EpisodeRecorder<Cursor<Vec<u8>>>>();
    send::<EpisodeLog>();
    sync::<EpisodeLog>();
}

#[test]
fn in_memory_recorder_and_repeated_scene() {
    let mut recorder = EpisodeRecorder::new(Cursor::new(Vec::new()), "memory-episode").unwrap();
    let mut bodies = scene_bodies();
    assert!(recorder.scene(0.0, &bodies).unwrap());
    assert!(!recorder.scene(0.1, &bodies).unwrap());
    // The object is removed: the scene is rewritten and the object deleted.
    bodies.pop();
    assert!(recorder.scene(0.2, &bodies).unwrap());
    recorder
        .message(
            "/custom/debug",
            0.2,
            &serde_json::json!({"note": "free-form"}),
        )
        .unwrap();
    recorder
        .message(log::TOPIC_ACTION, 0.3, &ActionMsg { values: vec![1.0] })
        .unwrap();
    let bytes = recorder.finish().unwrap().into_inner();
    let log = EpisodeLog::from_bytes(&bytes, "memory-episode").unwrap();
    assert_eq!(log.actions().unwrap(), vec![vec![1.0]]);
    let scenes = log
        .decode::<foxglove::SceneUpdate>(log::TOPIC_SCENE)
        .unwrap();
    assert_eq!(scenes.len(), 2);
    assert_eq!(scenes[1].0, 200_000_000);
    assert_eq!(scenes[1].1.entities.len(), 1);
    assert_eq!(scenes[1].1.deletions.len(), 1);
    assert_eq!(scenes[1].1.deletions[0].id, "object");
    assert_eq!(
        log.topics(),
        vec![log::TOPIC_SCENE, "/custom/debug", log::TOPIC_ACTION]
    );
    let custom: Vec<_> = log.messages("/custom/debug").collect();
    assert_eq!(custom.len(), 1);
    assert_eq!(custom[0].sequence, 1);
}

/// Checks `value` against the subset of JSON Schema our schemas use: type, required,
/// properties, items, const/oneOf, min/max. Returns the first violation.
fn check_schema(schema: &Value, value: &Value, at: &str) -> Result<(), String> {
    if let Some(options) = schema.get("oneOf").and_then(Value::as_array) {
        if !options.iter().any(|o| check_schema(o, value, at).is_ok()) {
            return Err(format!("{at}: {value} matches no oneOf option"));
        }
    }
    if let Some(c) = schema.get("const") {
        if c != value {
            return Err(format!("{at}: {value} != const {c}"));
        }
    }
    match schema.get("type").and_then(Value::as_str) {
        Some("object") => {
            let object = value
                .as_object()
                .ok_or_else(|| format!("{at}: not an object"))?;
            for key in schema
                .get("required")
                .and_then(Value::as_array)
                .into_iter()
                .flatten()
            {
                let key = key.as_str().unwrap();
                if !object.contains_key(key) {
                    return Err(format!("{at}: missing required field {key}"));
                }
            }
            if let Some(props) = schema.get("properties").and_then(Value::as_object) {
                for (key, sub) in props {
                    if let Some(v) = object.get(key) {
                        check_schema(sub, v, &format!("{at}.{key}"))?;
                    }
                }
                for key in object.keys() {
                    if !props.contains_key(key) {
                        return Err(format!("{at}: field {key} not in the schema"));
                    }
                }
            }
            if let Some(extra) = schema.get("additionalProperties") {
                for (key, v) in object {
                    check_schema(extra, v, &format!("{at}.{key}"))?;
                }
            }
        }
        Some("array") => {
            let array = value
                .as_array()
                .ok_or_else(|| format!("{at}: not an array"))?;
            if let Some(items) = schema.get("items") {
                for (i, v) in array.iter().enumerate() {
                    check_schema(items, v, &format!("{at}[{i}]"))?;
                }
            }
        }
        Some("number") if !value.is_number() => return Err(format!("{at}: not a number")),
        Some("integer") if !(value.is_u64() || value.is_i64()) => {
            return Err(format!("{at}: not an integer"))
        }
        Some("string") if !value.is_string() => return Err(format!("{at}: not a string")),
        Some("boolean") if !value.is_boolean() => return Err(format!("{at}: not a boolean")),
        _ => {}
    }
    if let (Some(min), Some(v)) = (
        schema.get("minimum").and_then(Value::as_f64),
        value.as_f64(),
    ) {
        if v < min {
            return Err(format!("{at}: {v} < minimum {min}"));
        }
    }
    if let (Some(max), Some(v)) = (
        schema.get("maximum").and_then(Value::as_f64),
        value.as_f64(),
    ) {
        if v > max {
            return Err(format!("{at}: {v} > maximum {max}"));
        }
    }
    Ok(())
}

/// The JSON of every channel validates against the schema stored with it, and `/tf` and
/// `/scene` have the structure Foxglove's 3D panel reads.
#[test]
fn foxglove_structure_and_schemas() {
    let mut recorder = EpisodeRecorder::new(Cursor::new(Vec::new()), "fox").unwrap();
    record_episode(&mut recorder, 12, 3);
    let bytes = recorder.finish().unwrap().into_inner();

    // Schemas as stored in the file, read with mcap's own reader.
    let mut checked = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let schema = message
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        assert_eq!(schema.encoding, "jsonschema");
        assert_eq!(message.channel.message_encoding, "json");
        let schema_json: Value = serde_json::from_slice(&schema.data).unwrap();
        assert_eq!(schema_json["title"], Value::String(schema.name.clone()));
        let value: Value = serde_json::from_slice(&message.data).unwrap();
        check_schema(&schema_json, &value, &message.channel.topic)
            .unwrap_or_else(|e| panic!("{} does not match {}: {e}", value, schema.name));
        *checked.entry(message.channel.topic.clone()).or_insert(0) += 1;
    }
    assert_eq!(checked.len(), 9, "{checked:?}");

    let log = EpisodeLog::from_bytes(&bytes, "fox").unwrap();
    let tf: Value =
        serde_json::from_slice(log.messages(log::TOPIC_TF).next().unwrap().data).unwrap();
    let transforms = tf["transforms"].as_array().unwrap();
    assert_eq!(transforms.len(), 3);
    for t in transforms {
        assert_eq!(t["parent_frame_id"], "world");
        for key in ["x", "y", "z"] {
            assert!(t["translation"][key].is_number());
        }
        for key in ["x", "y", "z", "w"] {
            assert!(t["rotation"][key].is_number());
        }
        assert_eq!(t["timestamp"]["sec"], 0);
        assert_eq!(t["timestamp"]["nsec"], 0);
    }
    assert_eq!(transforms[1]["child_frame_id"], "object");

    let scene: Value =
        serde_json::from_slice(log.messages(log::TOPIC_SCENE).next().unwrap().data).unwrap();
    let entities = scene["entities"].as_array().unwrap();
    assert_eq!(entities.len(), 2);
    for entity in entities {
        assert_eq!(entity["frame_id"], entity["id"]);
        assert_eq!(entity["frame_locked"], true);
        assert_eq!(entity["lifetime"]["sec"], 0);
    }
    let table = &entities[0];
    assert_eq!(table["frame_id"], "table");
    assert_eq!(table["cubes"][0]["size"]["x"], 1.0);
    assert_eq!(table["cubes"][0]["size"]["z"], 0.05);
    assert_eq!(table["cubes"][0]["pose"]["position"]["z"], -0.025);
    assert_eq!(table["cubes"][0]["pose"]["orientation"]["w"], 1.0);
    let object = &entities[1];
    // Cylinder and capsule shaft; sphere and two capsule caps; the hull.
    assert_eq!(object["cylinders"].as_array().unwrap().len(), 2);
    assert_eq!(object["cylinders"][0]["size"]["x"], 0.06);
    assert_eq!(object["cylinders"][0]["size"]["z"], 0.1);
    assert_eq!(object["cylinders"][0]["top_scale"], 1.0);
    let spheres = object["spheres"].as_array().unwrap();
    assert_eq!(spheres.len(), 3);
    assert_eq!(spheres[1]["pose"]["position"]["x"], 0.05);
    assert_eq!(spheres[1]["pose"]["position"]["z"], -0.04);
    assert_eq!(spheres[2]["pose"]["position"]["z"], 0.04);
    assert_eq!(spheres[2]["size"]["y"], 0.02);
    let hull = &object["triangles"][0];
    assert_eq!(hull["points"].as_array().unwrap().len(), 4);
    assert_eq!(hull["indices"].as_array().unwrap().len(), 12);
    assert_eq!(hull["color"]["a"], 1.0);
}

#[test]
fn invalid_values_are_refused() {
    let mut recorder = EpisodeRecorder::new(Cursor::new(Vec::new()), "bad-values").unwrap();
    let refused = |r: Result<(), LogError>| match r {
        Err(e @ LogError::InvalidValue { .. }) => {
            assert!(e.to_string().contains("bad-values"), "{e}");
        }
        other => panic!("expected InvalidValue, got {other:?}"),
    };
    refused(recorder.action(0.0, &[1.0, f64::NAN]));
    refused(recorder.observation(0.0, &[f64::INFINITY]));
    refused(recorder.action(-1.0, &[1.0]));
    refused(recorder.action(f64::NAN, &[1.0]));
    refused(recorder.depth_image(0.0, 4, 4, &[0.0; 15], "cam"));
    let nan_pose = Isometry3::translation(f64::NAN, 0.0, 0.0);
    refused(recorder.body_poses(0.0, &[("object", nan_pose)]));
    let bad_hull = BodyGeometry {
        name: "object".into(),
        shapes: vec![(
            Isometry3::identity(),
            Geometry::Hull {
                vertices: vec![Point3::origin(); 3],
                triangles: vec![[0, 1, 3]],
            },
        )],
    };
    refused(recorder.scene(0.0, &[bad_hull]).map(|_| ()));
    let bad_box = BodyGeometry {
        name: "table".into(),
        shapes: vec![(
            Isometry3::identity(),
            Geometry::Box {
                half_extents: Vector3::new(1.0, -1.0, 1.0),
            },
        )],
    };
    refused(recorder.scene(0.0, &[bad_box]).map(|_| ()));
    // The recorder is still usable after refusals.
    recorder.action(0.0, &[1.0]).unwrap();
    let bytes = recorder.finish().unwrap().into_inner();
    let log = EpisodeLog::from_bytes(&bytes, "bad-values").unwrap();
    assert_eq!(log.actions().unwrap(), vec![vec![1.0]]);
}

/// The names in `dir`, sorted.
fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn dropped_recorder_leaves_no_file_and_keeps_the_previous_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("aborted.mcap");
    {
        let mut recorder = EpisodeRecorder::create(&path).unwrap();
        record_episode(&mut recorder, 5, 1);
        // Dropped here, without finish().
    }
    assert_eq!(names_in(dir.path()), Vec::<String>::new());

    let mut recorder = EpisodeRecorder::create(&path).unwrap();
    let recorded = record_episode(&mut recorder, 3, 2);
    recorder.finish().unwrap();
    let complete = fs::read(&path).unwrap();
    {
        let mut recorder = EpisodeRecorder::create(&path).unwrap();
        record_episode(&mut recorder, 5, 3);
    }
    assert!(
        fs::read(&path).unwrap() == complete,
        "the complete log was replaced"
    );
    assert_eq!(names_in(dir.path()), ["aborted.mcap"]);
    let log = EpisodeLog::open(&path).unwrap();
    assert_eq!(log.actions().unwrap(), recorded.actions);
}

/// A writer whose bytes outlive it: what an aborted recorder left in it can be read.
#[derive(Clone, Default)]
struct SharedBuffer(Rc<RefCell<Cursor<Vec<u8>>>>);

impl Write for SharedBuffer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for SharedBuffer {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.borrow_mut().seek(pos)
    }
}

#[test]
fn a_recorder_dropped_on_its_own_writer_leaves_a_truncated_log() {
    let buffer = SharedBuffer::default();
    {
        let mut recorder = EpisodeRecorder::new(buffer.clone(), "aborted").unwrap();
        record_episode(&mut recorder, 5, 1);
    }
    let bytes = buffer.0.borrow().get_ref().clone();
    let error = EpisodeLog::from_bytes(&bytes, "aborted").unwrap_err();
    let text = error.to_string();
    match &error {
        LogError::Truncated { messages, .. } => assert!(*messages > 5, "{text}"),
        other => panic!("expected Truncated, got {other:?}"),
    }
    assert!(
        text.contains("aborted") && text.contains("truncated"),
        "{text}"
    );
}

/// Set in the child process of [`a_write_error_leaves_no_truncated_log`]: the folder it
/// records into under the file size limit.
const FSIZE_LIMITED_CHILD: &str = "TRIGRASP_TEST_RECORD_UNDER_A_FILE_SIZE_LIMIT";

/// Records hard-to-compress observations into `dir/episode.mcap` until a write fails.
fn record_until_a_write_fails(dir: &Path) {
    let mut recorder = EpisodeRecorder::create(dir.join("episode.mcap")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let failed = (0..2000).find_map(|i| {
        let values: Vec<f64> = (0..500).map(|_| any_finite(&mut rng)).collect();
        recorder.observation(i as f64 * 0.01, &values).err()
    });
    let error = match failed {
        Some(error) => error,
        None => recorder
            .finish()
            .map(|_| ())
            .expect_err("12 MB of log cannot fit under a 32 KiB file size limit"),
    };
    println!("write failed: {error}");
}

#[test]
fn a_write_error_leaves_no_truncated_log() {
    if let Some(dir) = std::env::var_os(FSIZE_LIMITED_CHILD) {
        record_until_a_write_fails(Path::new(&dir));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.mcap");
    let previous = small_valid_file();
    fs::write(&path, &previous).unwrap();
    // This test again in a child that no file may grow past 32 KiB in (`ulimit -f` counts
    // 512-byte blocks), as on a full disk; with SIGXFSZ ignored the write that would pass
    // the limit fails (EFBIG) instead of killing the child.
    let out = Command::new("sh")
        .arg("-c")
        .arg(r#"trap '' XFSZ; ulimit -f 64 && exec "$@""#)
        .arg("sh")
        .arg(std::env::current_exe().unwrap())
        .args(["--exact", "a_write_error_leaves_no_truncated_log"])
        .args(["--nocapture", "--test-threads", "1"])
        .env(FSIZE_LIMITED_CHILD, dir.path())
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "{text}");
    assert!(text.contains("write failed:"), "{text}");
    let now = fs::read(&path).unwrap();
    assert!(
        now == previous,
        "the previous log ({} bytes) was replaced by {} bytes: {text}",
        previous.len(),
        now.len()
    );
    assert_eq!(names_in(dir.path()), ["episode.mcap"], "{text}");
}

fn small_valid_file() -> Vec<u8> {
    let mut recorder = EpisodeRecorder::new(Cursor::new(Vec::new()), "small").unwrap();
    record_episode(&mut recorder, 3, 11);
    recorder.finish().unwrap().into_inner()
}

#[test]
fn truncated_at_every_offset_is_a_typed_error() {
    let bytes = small_valid_file();
    assert!(EpisodeLog::from_bytes(&bytes, "whole").is_ok());
    let mut kinds = BTreeMap::new();
    for cut in 0..bytes.len() {
        let label = format!("cut-at-{cut}");
        let error = EpisodeLog::from_bytes(&bytes[..cut], &label)
            .expect_err("a truncated file must not read as complete");
        assert!(error.to_string().contains(&label), "{error}");
        let kind = match error {
            LogError::Empty { .. } => "empty",
            LogError::Truncated { .. } => "truncated",
            other => panic!(
                "cut at {cut} of {}: expected Truncated, got {other}",
                bytes.len()
            ),
        };
        *kinds.entry(kind).or_insert(0) += 1;
    }
    assert_eq!(kinds.get("empty"), Some(&1));
    println!(
        "{} truncations of a {}-byte file: {kinds:?}",
        bytes.len(),
        bytes.len()
    );
}

#[test]
fn garbage_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("missing.mcap");
    assert!(matches!(
        EpisodeLog::open(&missing),
        Err(LogError::Io { ref file, .. }) if file.contains("missing.mcap")
    ));
    let empty = dir.path().join("empty.mcap");
    std::fs::write(&empty, b"").unwrap();
    assert!(matches!(
        EpisodeLog::open(&empty),
        Err(LogError::Empty { .. })
    ));
    let text = dir.path().join("notes.mcap");
    std::fs::write(&text, b"# not an episode\nseed = 3\n").unwrap();
    let error = EpisodeLog::open(&text).unwrap_err();
    assert!(matches!(error, LogError::NotMcap { .. }), "{error}");
    assert!(error.to_string().contains("notes.mcap"));

    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let magic = mcap::MAGIC;
    for _ in 0..200 {
        let n = rng.random_range(1..4096);
        let noise: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        assert!(EpisodeLog::from_bytes(&noise, "noise").is_err());
        let mut framed = magic.to_vec();
        framed.extend_from_slice(&noise);
        assert!(EpisodeLog::from_bytes(&framed, "framed-noise").is_err());
        framed.extend_from_slice(magic);
        assert!(EpisodeLog::from_bytes(&framed, "framed-noise").is_err());
    }

    // Records that claim huge lengths: a header, a chunk claiming 2^62 bytes decompressed,
    // and a bare length of u64::MAX.
    let huge_record = |opcode: u8, body: &[u8], claimed: u64| {
        let mut b = magic.to_vec();
        b.push(opcode);
        b.extend_from_slice(&claimed.to_le_bytes());
        b.extend_from_slice(body);
        b.extend_from_slice(magic);
        b
    };
    for opcode in [0x01u8, 0x03, 0x04, 0x05, 0x06, 0x0C, 0x80] {
        for claimed in [u64::MAX, 1 << 62, 1 << 40, 300 << 20] {
            let b = huge_record(opcode, &[0u8; 64], claimed);
            let error = EpisodeLog::from_bytes(&b, "huge").unwrap_err();
            assert!(error.to_string().contains("huge"), "{error}");
        }
    }
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message start time
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message end time
    chunk.extend_from_slice(&(1u64 << 62).to_le_bytes()); // uncompressed size
    chunk.extend_from_slice(&0u32.to_le_bytes()); // uncompressed crc
    chunk.extend_from_slice(&4u32.to_le_bytes());
    chunk.extend_from_slice(b"zstd");
    chunk.extend_from_slice(&16u64.to_le_bytes()); // compressed size
    chunk.extend_from_slice(&[0x28, 0xb5, 0x2f, 0xfd, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    let mut b = magic.to_vec();
    b.push(0x01);
    b.extend_from_slice(&8u64.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.extend_from_slice(&0u32.to_le_bytes());
    b.push(0x06);
    b.extend_from_slice(&(chunk.len() as u64).to_le_bytes());
    b.extend_from_slice(&chunk);
    b.extend_from_slice(magic);
    let error = EpisodeLog::from_bytes(&b, "huge-chunk").unwrap_err();
    println!("huge chunk: {error}");

    // A flipped bit anywhere in a valid file: refused, or (where the bit is one no reader
    // uses) read back with the same content - never silently different values.
    let valid = small_valid_file();
    let original = EpisodeLog::from_bytes(&valid, "valid").unwrap();
    let content = |log: &EpisodeLog| {
        (
            log.messages("/tf")
                .map(|m| m.data.to_vec())
                .collect::<Vec<_>>(),
            log.actions().unwrap(),
            log.summary().channels,
            log.metadata_records().to_vec(),
        )
    };
    let mut refused = 0;
    let mut accepted = Vec::new();
    for i in 0..valid.len() {
        let mut damaged = valid.clone();
        damaged[i] ^= 1 << rng.random_range(0..8);
        match EpisodeLog::from_bytes(&damaged, "flipped") {
            Err(_) => refused += 1,
            Ok(log) => {
                assert_eq!(
                    content(&log),
                    content(&original),
                    "flip at byte {i} changed the content"
                );
                accepted.push(i);
            }
        }
    }
    println!(
        "bit flips: {refused} of {} damaged files refused; accepted with unchanged content at {accepted:?}",
        valid.len()
    );
}

/// Two findings of the `fuzz_mcap` target: a string whose declared length is far beyond its
/// record (mcap's record parser reserved the declared size, up to 4 GiB, before reading), and
/// an uncompressed chunk whose record overruns it (mcap's reader subtracted past zero, a panic
/// in debug builds).
#[test]
fn lying_lengths_inside_records_are_corrupt_not_allocations() {
    let record = |opcode: u8, body: &[u8]| {
        let mut b = vec![opcode];
        b.extend_from_slice(&(body.len() as u64).to_le_bytes());
        b.extend_from_slice(body);
        b
    };
    let file = |records: &[Vec<u8>]| {
        let mut b = mcap::MAGIC.to_vec();
        for r in records {
            b.extend_from_slice(r);
        }
        b.extend_from_slice(&record(0x02, &[0; 20]));
        b.extend_from_slice(mcap::MAGIC);
        b
    };
    let mut header = 0xffff_fff0u32.to_le_bytes().to_vec(); // profile "4 GiB"
    header.extend_from_slice(b"abc");
    let bytes = file(&[record(0x01, &header)]);
    let error = EpisodeLog::from_bytes(&bytes, "long-string.mcap").unwrap_err();
    assert!(matches!(error, LogError::Corrupt { .. }), "{error}");
    assert!(error.to_string().contains("profile"), "{error}");

    let mut inner = vec![0x05];
    inner.extend_from_slice(&100u64.to_le_bytes());
    inner.extend_from_slice(&[0; 4]);
    let mut chunk = vec![0; 28];
    chunk.extend_from_slice(&0u32.to_le_bytes());
    chunk.extend_from_slice(&(inner.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&inner);
    let bytes = file(&[record(0x06, &chunk)]);
    let error = EpisodeLog::from_bytes(&bytes, "overrun.mcap").unwrap_err();
    assert!(matches!(error, LogError::Corrupt { .. }), "{error}");
    assert!(error.to_string().contains("overruns the chunk"), "{error}");
}

// ---------------------------------------------------------------------------------------------
// Special files, caps, appended logs

#[test]
fn fifos_and_devices_are_refused_at_once_naming_the_kind() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("p.mcap");
    mkfifo(&fifo);
    let path = fifo.clone();
    let error = within_deadline("opening the FIFO p.mcap", Some(&fifo), move || {
        EpisodeLog::open(&path).map(|log| log.summary().messages)
    })
    .unwrap_err();
    assert!(
        matches!(error, LogError::NotRegularFile { .. }),
        "{error:?}"
    );
    assert_eq!(
        error.to_string(),
        format!("{}: not a regular file (a FIFO)", fifo.display())
    );
    // /dev/null rather than /dev/zero: a reader that regressed to reading the file whole
    // ends (with another error) instead of filling memory; the CLI test reads /dev/zero under
    // a memory cap.
    let null = dir.path().join("null.mcap");
    std::os::unix::fs::symlink("/dev/null", &null).unwrap();
    let error = EpisodeLog::open(&null).unwrap_err();
    assert_eq!(
        error.to_string(),
        format!(
            "{}: not a regular file (a character device)",
            null.display()
        )
    );
}

#[test]
fn files_above_the_size_cap_are_refused_unread() {
    let dir = tempfile::tempdir().unwrap();
    let huge = dir.path().join("huge.mcap");
    // Sparse: the size check must refuse it before reading anything.
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(EpisodeLog::MAX_FILE_BYTES + 1)
        .unwrap();
    let error = EpisodeLog::open(&huge).unwrap_err();
    assert!(matches!(error, LogError::TooLarge { .. }), "{error:?}");
    assert_eq!(
        error.to_string(),
        format!(
            "{}: file is {} bytes, above the limit of {} bytes for an episode log",
            huge.display(),
            EpisodeLog::MAX_FILE_BYTES + 1,
            EpisodeLog::MAX_FILE_BYTES
        )
    );
}

/// An MCAP file of `chunks` copies of one zstd chunk that holds a 16 MiB message of spaces
/// (a few hundred bytes compressed): a decompression bomb whose chunks declare their sizes
/// honestly.
fn zstd_bomb(chunks: usize) -> Vec<u8> {
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(64 << 20))
        .create(Cursor::new(Vec::new()))
        .unwrap();
    let channel = writer
        .add_channel(0, "/bomb", "json", &BTreeMap::new())
        .unwrap();
    let header = mcap::records::MessageHeader {
        channel_id: channel,
        sequence: 1,
        log_time: 0,
        publish_time: 0,
    };
    writer
        .write_to_known_channel(&header, &vec![b' '; 16 << 20])
        .unwrap();
    writer.finish().unwrap();
    let written = writer.into_inner().into_inner();
    let (mut header, mut chunk) = (None, None);
    let mut pos = mcap::MAGIC.len();
    while pos + 9 <= written.len() {
        let len = u64::from_le_bytes(written[pos + 1..pos + 9].try_into().unwrap()) as usize;
        let end = pos + 9 + len;
        match written[pos] {
            0x01 => header = Some(written[pos..end].to_vec()),
            0x06 => chunk = Some(written[pos..end].to_vec()),
            _ => {}
        }
        pos = end;
    }
    let (header, chunk) = (header.unwrap(), chunk.unwrap());
    assert!(
        chunk.len() < 4096,
        "the chunk compresses ({} bytes)",
        chunk.len()
    );
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend_from_slice(&header);
    for _ in 0..chunks {
        bytes.extend_from_slice(&chunk);
    }
    // Data end without a CRC, a footer without a summary, the closing magic.
    bytes.push(0x0F);
    bytes.extend_from_slice(&4u64.to_le_bytes());
    bytes.extend_from_slice(&0u32.to_le_bytes());
    bytes.push(0x02);
    bytes.extend_from_slice(&20u64.to_le_bytes());
    bytes.extend_from_slice(&[0; 20]);
    bytes.extend_from_slice(mcap::MAGIC);
    bytes
}

#[test]
fn a_zstd_bomb_is_refused_before_decompressing_naming_the_cap() {
    let one = EpisodeLog::from_bytes(&zstd_bomb(1), "one.mcap").unwrap();
    assert_eq!(
        one.summary().messages,
        1,
        "the bomb's framing is valid MCAP"
    );
    let chunks = (EpisodeLog::MAX_DECOMPRESSED_BYTES / (16 << 20)) as usize + 1;
    let bomb = zstd_bomb(chunks);
    assert!(bomb.len() < 256 << 10, "{} bytes", bomb.len());
    let started = std::time::Instant::now();
    let error = EpisodeLog::from_bytes(&bomb, "bomb.mcap").unwrap_err();
    let took = started.elapsed();
    assert!(
        matches!(error, LogError::DecompressedTooLarge { .. }),
        "{error:?}"
    );
    let LogError::DecompressedTooLarge { bytes, limit, .. } = error else {
        unreachable!()
    };
    assert!(bytes > limit && bytes < limit + (17 << 20), "{bytes}");
    assert_eq!(
        error.to_string(),
        format!(
            "bomb.mcap: chunks decompress to at least {bytes} bytes, above the limit of {} \
             bytes for an episode log",
            EpisodeLog::MAX_DECOMPRESSED_BYTES
        )
    );
    assert!(took.as_secs_f64() < 0.5, "refused after {took:?}");
}

#[test]
fn a_second_log_appended_after_the_first_is_refused() {
    let one = small_valid_file();
    assert!(EpisodeLog::from_bytes(&one, "one.mcap").is_ok());
    let mut two = one.clone();
    two.extend_from_slice(&one);
    let error = EpisodeLog::from_bytes(&two, "two.mcap").unwrap_err();
    assert!(matches!(error, LogError::TrailingData { .. }), "{error:?}");
    assert_eq!(
        error.to_string(),
        format!(
            "two.mcap: the episode log ends at byte {} of {}; what follows is a second MCAP \
             log, and a file holds one episode log",
            one.len(),
            two.len()
        )
    );
    let mut junk = one.clone();
    junk.extend_from_slice(b"\n");
    let error = EpisodeLog::from_bytes(&junk, "junk.mcap").unwrap_err();
    assert_eq!(
        error.to_string(),
        format!(
            "junk.mcap: the episode log ends at byte {} of {}; what follows is not MCAP, and \
             a file holds one episode log",
            one.len(),
            junk.len()
        )
    );
}
