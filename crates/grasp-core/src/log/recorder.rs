//! [`EpisodeRecorder`]: writes one episode as an MCAP file.

use std::collections::{BTreeMap, HashMap};
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use serde::Serialize;

use super::foxglove::{self, Color, Pose, Time};
use super::messages::{schema_for_topic, ActionMsg, EpisodeHeader, ObservationMsg};
use crate::atomic_file::AtomicFile;

use super::{
    sim_time_ns, LogError, EPISODE_METADATA, TOPIC_ACTION, TOPIC_DEPTH, TOPIC_OBSERVATION,
    TOPIC_SCENE, TOPIC_TF, WORLD_FRAME,
};

/// A collision shape in its body's frame, as drawn in the replay.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry {
    /// A box.
    Box {
        /// Half the size along x, y and z, in m.
        half_extents: Vector3<f64>,
    },
    /// A cylinder along the shape's z axis.
    Cylinder {
        /// Radius in m.
        radius: f64,
        /// Half the length in m.
        half_height: f64,
    },
    /// A sphere.
    Sphere {
        /// Radius in m.
        radius: f64,
    },
    /// A capsule along z (drawn as a cylinder and two spheres).
    Capsule {
        /// Radius in m.
        radius: f64,
        /// Half the length of the cylindrical part in m.
        half_height: f64,
    },
    /// A convex hull (or any triangle mesh).
    Hull {
        /// Vertices in m.
        vertices: Vec<Point3<f64>>,
        /// Triangles as indices into `vertices`.
        triangles: Vec<[u32; 3]>,
    },
}

/// One body's shapes, each placed in the body's frame (the frame `/tf` moves).
#[derive(Debug, Clone, PartialEq)]
pub struct BodyGeometry {
    /// Body name: the entity id and its frame id.
    pub name: String,
    /// The shapes and their poses in the body frame.
    pub shapes: Vec<(Isometry3<f64>, Geometry)>,
}

/// The writer under the MCAP writer. Once sealed it drops everything, so that the summary and
/// footer the MCAP writer writes when it is dropped never reach the file.
struct Sink<W> {
    inner: W,
    sealed: Arc<AtomicBool>,
}

impl<W> Sink<W> {
    fn sealed(&self) -> io::Result<()> {
        if self.sealed.load(Ordering::Relaxed) {
            Err(io::Error::other(
                "episode recorder dropped without finish()",
            ))
        } else {
            Ok(())
        }
    }
}

impl<W: Write> Write for Sink<W> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.sealed()?;
        self.inner.write(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.sealed()?;
        self.inner.flush()
    }
}

impl<W: Seek> Seek for Sink<W> {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.sealed()?;
        self.inner.seek(pos)
    }
}

/// Writes one episode as MCAP: Foxglove 3D replay channels (`/tf`, `/scene`,
/// `/camera/depth`), the task's typed channels and the episode header.
///
/// Call [`finish`](Self::finish) at the end of the episode. A recorder of a file
/// ([`create`](Self::create)) writes to a temporary file beside it that `finish` renames to
/// the file's name once the log is complete and on the disk: dropped without `finish` (an
/// aborted episode, a write error, a panic) it leaves no file under that name, and a
/// previous log of the name stays as it was. A recorder on a writer of the caller's
/// ([`new`](Self::new)) leaves the messages written so far but no summary or footer, so that
/// [`EpisodeLog::from_bytes`](super::EpisodeLog::from_bytes) reports them as truncated.
pub struct EpisodeRecorder<W: Write + Seek = BufWriter<AtomicFile>> {
    writer: Option<mcap::Writer<Sink<W>>>,
    file: String,
    sealed: Arc<AtomicBool>,
    channels: HashMap<String, u16>,
    sequences: HashMap<u16, u32>,
    scene: Option<Vec<BodyGeometry>>,
    /// What makes the complete log permanent once `finish` has flushed it (the rename of a
    /// file recorder's temporary file).
    commit: Option<fn(&mut W) -> io::Result<()>>,
}

impl EpisodeRecorder<BufWriter<AtomicFile>> {
    /// Starts the episode log that [`finish`](Self::finish) puts at `path` (replacing a file
    /// there); until then it is written to a temporary file in the same folder.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let handle = AtomicFile::create(path).map_err(|source| LogError::Io {
            file: file.clone(),
            source,
        })?;
        let mut recorder = Self::new(BufWriter::new(handle), file)?;
        recorder.commit = Some(|w: &mut BufWriter<AtomicFile>| {
            w.flush()?;
            w.get_mut().commit()
        });
        Ok(recorder)
    }
}

impl<W: Write + Seek> EpisodeRecorder<W> {
    /// Starts an episode log on any seekable writer; `label` names it in errors.
    pub fn new(writer: W, label: impl Into<String>) -> Result<Self, LogError> {
        let file = label.into();
        let sealed = Arc::new(AtomicBool::new(false));
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(format!(
                "trigrasp {} (mcap-rs {})",
                env!("CARGO_PKG_VERSION"),
                mcap::VERSION
            ));
        let sink = Sink {
            inner: writer,
            sealed: Arc::clone(&sealed),
        };
        let writer = options.create(sink).map_err(|source| LogError::Write {
            file: file.clone(),
            source,
        })?;
        Ok(EpisodeRecorder {
            writer: Some(writer),
            file,
            sealed,
            channels: HashMap::new(),
            sequences: HashMap::new(),
            scene: None,
            commit: None,
        })
    }

    /// The file (or label) this recorder writes.
    pub fn file(&self) -> &str {
        &self.file
    }

    fn write_error(&self, source: mcap::McapError) -> LogError {
        LogError::Write {
            file: self.file.clone(),
            source,
        }
    }

    fn invalid(&self, topic: &str, reason: impl Into<String>) -> LogError {
        LogError::InvalidValue {
            file: self.file.clone(),
            topic: topic.into(),
            reason: reason.into(),
        }
    }

    fn time(&self, topic: &str, t: f64) -> Result<u64, LogError> {
        sim_time_ns(t).map_err(|e| self.invalid(topic, e.to_string()))
    }

    fn writer(&mut self) -> &mut mcap::Writer<Sink<W>> {
        // `writer` is only None inside finish() and drop(), which consume the recorder.
        self.writer
            .as_mut()
            .expect("episode recorder used after finish")
    }

    /// Writes an MCAP Metadata record (the episode header and similar string maps).
    pub fn metadata(
        &mut self,
        name: &str,
        values: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        let record = mcap::records::Metadata {
            name: name.to_string(),
            metadata: values,
        };
        self.writer()
            .write_metadata(&record)
            .map_err(|e| self.write_error(e))
    }

    /// Writes the episode header as the Metadata record [`EPISODE_METADATA`].
    pub fn episode_header(&mut self, header: &EpisodeHeader) -> Result<(), LogError> {
        self.metadata(EPISODE_METADATA, header.to_map())
    }

    fn channel(
        &mut self,
        topic: &str,
        schema: (String, serde_json::Value),
    ) -> Result<u16, LogError> {
        if let Some(&id) = self.channels.get(topic) {
            return Ok(id);
        }
        let (name, schema) = schema;
        let text = schema.to_string();
        let writer = self.writer();
        let result = writer
            .add_schema(&name, "jsonschema", text.as_bytes())
            .and_then(|schema_id| writer.add_channel(schema_id, topic, "json", &BTreeMap::new()));
        let id = result.map_err(|e| self.write_error(e))?;
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    fn write_json(
        &mut self,
        topic: &str,
        schema: impl FnOnce() -> (String, serde_json::Value),
        log_time: u64,
        message: &(impl Serialize + ?Sized),
    ) -> Result<(), LogError> {
        let data = serde_json::to_vec(message).map_err(|e| self.invalid(topic, e.to_string()))?;
        let channel_id = match self.channels.get(topic) {
            Some(&id) => id,
            None => self.channel(topic, schema())?,
        };
        let sequence = self.sequences.entry(channel_id).or_insert(0);
        *sequence = sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer()
            .write_to_known_channel(&header, &data)
            .map_err(|e| self.write_error(e))
    }

    /// Writes a message on a task channel at simulated time `t` (s), registering the channel
    /// the first time: the topics of [`super`]'s table get their named schemas, any other
    /// topic a permissive one.
    ///
    /// JSON cannot hold NaN or infinities (serde_json writes them as `null`); use
    /// [`action`](Self::action) and [`observation`](Self::observation), which check, for the
    /// vectors the replay verifies.
    pub fn message(
        &mut self,
        topic: &str,
        t: f64,
        message: &(impl Serialize + ?Sized),
    ) -> Result<(), LogError> {
        let log_time = self.time(topic, t)?;
        self.write_json(topic, || schema_for_topic(topic), log_time, message)
    }

    fn finite_vector(&self, topic: &str, values: &[f64]) -> Result<(), LogError> {
        match values.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(self.invalid(topic, format!("element {i} is {}", values[i]))),
            None => Ok(()),
        }
    }

    /// Writes the agent's action on `/action` (all elements must be finite).
    pub fn action(&mut self, t: f64, values: &[f64]) -> Result<(), LogError> {
        self.finite_vector(TOPIC_ACTION, values)?;
        let message = ActionMsg {
            values: values.to_vec(),
        };
        self.message(TOPIC_ACTION, t, &message)
    }

    /// Writes an observation vector on `/observation` (all elements must be finite).
    pub fn observation(&mut self, t: f64, values: &[f64]) -> Result<(), LogError> {
        self.finite_vector(TOPIC_OBSERVATION, values)?;
        let message = ObservationMsg {
            values: values.to_vec(),
        };
        self.message(TOPIC_OBSERVATION, t, &message)
    }

    /// Writes every body's pose in the world frame on `/tf`, as one
    /// `foxglove.FrameTransforms` (parent `world`, child the body name).
    pub fn body_poses(
        &mut self,
        t: f64,
        bodies: &[(&str, Isometry3<f64>)],
    ) -> Result<(), LogError> {
        let log_time = self.time(TOPIC_TF, t)?;
        let timestamp = Time::from_ns(log_time);
        let mut transforms = Vec::with_capacity(bodies.len());
        for (name, pose) in bodies {
            let p = fox_pose(pose);
            if !pose_finite(&p) {
                return Err(self.invalid(TOPIC_TF, format!("pose of {name} is not finite")));
            }
            transforms.push(foxglove::FrameTransform {
                timestamp,
                parent_frame_id: WORLD_FRAME.to_string(),
                child_frame_id: (*name).to_string(),
                translation: p.position,
                rotation: p.orientation,
            });
        }
        let message = foxglove::FrameTransforms { transforms };
        self.write_json(
            TOPIC_TF,
            || {
                (
                    foxglove::FRAME_TRANSFORMS.into(),
                    foxglove::frame_transforms_schema(),
                )
            },
            log_time,
            &message,
        )
    }

    /// Writes the bodies' geometry on `/scene` as one frame-locked `foxglove.SceneEntity` per
    /// body in the body's frame, if it differs from the geometry last written (bodies no
    /// longer present are deleted). Returns whether anything was written.
    pub fn scene(&mut self, t: f64, bodies: &[BodyGeometry]) -> Result<bool, LogError> {
        if self.scene.as_deref() == Some(bodies) {
            return Ok(false);
        }
        let log_time = self.time(TOPIC_SCENE, t)?;
        let timestamp = Time::from_ns(log_time);
        let mut entities = Vec::with_capacity(bodies.len());
        for body in bodies {
            let entity = scene_entity(body, timestamp)
                .map_err(|reason| self.invalid(TOPIC_SCENE, format!("{}: {reason}", body.name)))?;
            entities.push(entity);
        }
        let deletions = self
            .scene
            .iter()
            .flatten()
            .filter(|old| !bodies.iter().any(|b| b.name == old.name))
            .map(|old| foxglove::SceneEntityDeletion {
                timestamp,
                kind: 0,
                id: old.name.clone(),
            })
            .collect();
        let update = foxglove::SceneUpdate {
            deletions,
            entities,
        };
        self.write_json(
            TOPIC_SCENE,
            || {
                (
                    foxglove::SCENE_UPDATE.into(),
                    foxglove::scene_update_schema(),
                )
            },
            log_time,
            &update,
        )?;
        self.scene = Some(bodies.to_vec());
        Ok(true)
    }

    /// Writes a depth image (m per pixel, row by row) on `/camera/depth` as a
    /// `foxglove.RawImage` with encoding `32FC1` in the camera frame `frame_id`.
    pub fn depth_image(
        &mut self,
        t: f64,
        width: u32,
        height: u32,
        depth: &[f32],
        frame_id: &str,
    ) -> Result<(), LogError> {
        let expected = (width as usize).checked_mul(height as usize);
        let step = width.checked_mul(4);
        let (Some(expected), Some(step)) = (expected, step) else {
            return Err(self.invalid(TOPIC_DEPTH, format!("image {width} x {height} too large")));
        };
        if depth.len() != expected {
            return Err(self.invalid(
                TOPIC_DEPTH,
                format!(
                    "{} pixels given for a {width} x {height} image",
                    depth.len()
                ),
            ));
        }
        let log_time = self.time(TOPIC_DEPTH, t)?;
        let bytes: Vec<u8> = depth.iter().flat_map(|d| d.to_le_bytes()).collect();
        let image = foxglove::RawImage {
            timestamp: Time::from_ns(log_time),
            frame_id: frame_id.to_string(),
            width,
            height,
            encoding: "32FC1".into(),
            step,
            data: super::base64::encode(&bytes),
        };
        self.write_json(
            TOPIC_DEPTH,
            || (foxglove::RAW_IMAGE.into(), foxglove::raw_image_schema()),
            log_time,
            &image,
        )
    }

    /// Writes the summary, indexes and footer, flushes, and hands back the writer; a file
    /// recorder's log is then synced to the disk and renamed to its name.
    pub fn finish(mut self) -> Result<W, LogError> {
        let Some(mut writer) = self.writer.take() else {
            unreachable!("the writer is only taken by finish and drop, which consume self")
        };
        writer.finish().map_err(|e| self.write_error(e))?;
        let mut inner = writer.into_inner().inner;
        let io_error = |source| LogError::Io {
            file: self.file.clone(),
            source,
        };
        inner.flush().map_err(io_error)?;
        if let Some(commit) = self.commit {
            commit(&mut inner).map_err(io_error)?;
        }
        Ok(inner)
    }
}

impl<W: Write + Seek> Drop for EpisodeRecorder<W> {
    fn drop(&mut self) {
        if let Some(mut writer) = self.writer.take() {
            // Keep the messages recorded so far, then seal the sink so the MCAP writer's own
            // drop cannot make the aborted episode look finished.
            let _ = writer.flush();
            self.sealed.store(true, Ordering::Relaxed);
            drop(writer);
        }
    }
}

fn fox_pose(pose: &Isometry3<f64>) -> Pose {
    let t = &pose.translation.vector;
    let q = pose.rotation.quaternion();
    Pose {
        position: foxglove::Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: foxglove::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

fn pose_finite(p: &Pose) -> bool {
    let o = &p.orientation;
    [p.position.x, p.position.y, p.position.z, o.x, o.y, o.z, o.w]
        .iter()
        .all(|v| v.is_finite())
}

fn size(x: f64, y: f64, z: f64) -> foxglove::Vector3 {
    foxglove::Vector3 { x, y, z }
}

/// A stable colour per body name, so that a body keeps its colour across episodes.
fn body_color(name: &str) -> Color {
    const PALETTE: [[f64; 3]; 6] = [
        [0.93, 0.55, 0.18],
        [0.25, 0.55, 0.85],
        [0.40, 0.75, 0.35],
        [0.80, 0.30, 0.35],
        [0.60, 0.45, 0.80],
        [0.55, 0.55, 0.55],
    ];
    // FNV-1a: std's hasher is randomly seeded per process.
    let hash = name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    let [r, g, b] = PALETTE[(hash % PALETTE.len() as u64) as usize];
    Color { r, g, b, a: 1.0 }
}

fn positive(what: &str, value: f64) -> Result<f64, String> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(format!("{what} {value} must be finite and positive"))
    }
}

fn scene_entity(body: &BodyGeometry, timestamp: Time) -> Result<foxglove::SceneEntity, String> {
    let color = body_color(&body.name);
    let mut entity = foxglove::SceneEntity {
        timestamp,
        frame_id: body.name.clone(),
        id: body.name.clone(),
        lifetime: foxglove::Duration::default(),
        frame_locked: true,
        metadata: Vec::new(),
        arrows: Vec::new(),
        cubes: Vec::new(),
        spheres: Vec::new(),
        cylinders: Vec::new(),
        lines: Vec::new(),
        triangles: Vec::new(),
        texts: Vec::new(),
        models: Vec::new(),
    };
    for (i, (pose, geometry)) in body.shapes.iter().enumerate() {
        let fox = fox_pose(pose);
        if !pose_finite(&fox) {
            return Err(format!("shape {i} pose is not finite"));
        }
        let sphere = |pose: Pose, radius: f64| foxglove::SpherePrimitive {
            pose,
            size: size(2.0 * radius, 2.0 * radius, 2.0 * radius),
            color,
        };
        let cylinder = |pose: Pose, radius: f64, half_height: f64| foxglove::CylinderPrimitive {
            pose,
            size: size(2.0 * radius, 2.0 * radius, 2.0 * half_height),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color,
        };
        match geometry {
            Geometry::Box { half_extents: h } => {
                for v in h.iter() {
                    positive("box half extent", *v)?;
                }
                entity.cubes.push(foxglove::CubePrimitive {
                    pose: fox,
                    size: size(2.0 * h.x, 2.0 * h.y, 2.0 * h.z),
                    color,
                });
            }
            Geometry::Sphere { radius } => {
                entity
                    .spheres
                    .push(sphere(fox, positive("sphere radius", *radius)?));
            }
            Geometry::Cylinder {
                radius,
                half_height,
            } => {
                let r = positive("cylinder radius", *radius)?;
                let h = positive("cylinder half height", *half_height)?;
                entity.cylinders.push(cylinder(fox, r, h));
            }
            Geometry::Capsule {
                radius,
                half_height,
            } => {
                let r = positive("capsule radius", *radius)?;
                let h = positive("capsule half height", *half_height)?;
                entity.cylinders.push(cylinder(fox, r, h));
                for z in [-h, h] {
                    let cap = pose * Translation3::new(0.0, 0.0, z);
                    entity.spheres.push(sphere(fox_pose(&cap), r));
                }
            }
            Geometry::Hull {
                vertices,
                triangles,
            } => {
                if vertices.is_empty() || triangles.is_empty() {
                    return Err(format!("hull {i} has no vertices or no triangles"));
                }
                if let Some(v) = vertices
                    .iter()
                    .position(|p| !p.coords.iter().all(|c| c.is_finite()))
                {
                    return Err(format!("hull {i} vertex {v} is not finite"));
                }
                let n = vertices.len();
                if let Some(t) = triangles
                    .iter()
                    .position(|t| t.iter().any(|&k| k as usize >= n))
                {
                    return Err(format!(
                        "hull {i} triangle {t} indexes past its {n} vertices"
                    ));
                }
                entity.triangles.push(foxglove::TriangleListPrimitive {
                    pose: fox,
                    points: vertices.iter().map(|p| size(p.x, p.y, p.z)).collect(),
                    color,
                    colors: Vec::new(),
                    indices: triangles.iter().flatten().copied().collect(),
                });
            }
        }
    }
    Ok(entity)
}
