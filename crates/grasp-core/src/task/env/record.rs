//! Episode recording (MCAP, replayed in 3D by Foxglove): which episodes are recorded, which
//! colliders go into the replay, how their shapes become log geometry, and where their poses
//! come from while the episode runs without physics (from the kinematics) and with it (from
//! the world).

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::parry::shape::Shape;
use rapier3d::prelude::ColliderHandle;

use super::episode::Episode;
use super::info::StepInfo;
use super::{GraspEnv, Setup};
use crate::log::{
    BodyGeometry, EpisodeHeader, EpisodeRecorder, Geometry, GripperStatusMsg, JointState, RewardMsg,
};
use crate::sim::convert::{pose_from_rapier, vector_from_rapier};
use crate::sim::World;
use crate::task::error::TaskError;

/// What a recorded collider moves with.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Owner {
    /// Never moves (the table).
    Fixed(Isometry3<f64>),
    /// The object body; the pose is the collider's in the object frame.
    Object,
    /// Entry `k` of the open hand's colliders (poses in the palm frame).
    Hand(usize),
    /// Arm link `i` (0 = base); the pose is the collider's in the link frame.
    ArmLink(usize),
}

/// One collider of the replay.
#[derive(Debug, Clone)]
struct Tracked {
    name: String,
    collider: ColliderHandle,
    owner: Owner,
    rel: Isometry3<f64>,
}

/// An episode being recorded.
pub(super) struct Recording {
    pub(super) recorder: EpisodeRecorder,
    tracked: Vec<Tracked>,
    /// Physics steps between two pose records during the physics phases.
    pub(super) physics_stride: u64,
    pub(super) physics_count: u64,
}

/// The log geometry of a Rapier shape (cylinders and capsules turned from Rapier's y axis to
/// the log's z axis); `None` for shapes the task does not use.
fn geometry_of(shape: &dyn Shape) -> Option<(Isometry3<f64>, Geometry)> {
    let y_to_z = Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -std::f64::consts::FRAC_PI_2),
    );
    if let Some(c) = shape.as_cuboid() {
        return Some((
            Isometry3::identity(),
            Geometry::Box {
                half_extents: vector_from_rapier(c.half_extents),
            },
        ));
    }
    if let Some(b) = shape.as_ball() {
        return Some((
            Isometry3::identity(),
            Geometry::Sphere {
                radius: f64::from(b.radius),
            },
        ));
    }
    if let Some(c) = shape.as_cylinder() {
        return Some((
            y_to_z,
            Geometry::Cylinder {
                radius: f64::from(c.radius),
                half_height: f64::from(c.half_height),
            },
        ));
    }
    if let Some(c) = shape.as_capsule() {
        let (a, b) = (
            vector_from_rapier(c.segment.a),
            vector_from_rapier(c.segment.b),
        );
        let axis = b - a;
        let turn = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
        });
        return Some((
            Isometry3::from_parts(Translation3::from((a + b) / 2.0), turn),
            Geometry::Capsule {
                radius: f64::from(c.radius),
                half_height: axis.norm() / 2.0,
            },
        ));
    }
    if let Some(h) = shape.as_convex_polyhedron() {
        let (vertices, triangles) = h.to_trimesh();
        return Some((
            Isometry3::identity(),
            Geometry::Hull {
                vertices: vertices
                    .iter()
                    .map(|v| Point3::from(vector_from_rapier(*v)))
                    .collect(),
                triangles: triangles.into_iter().map(|t| [t[0], t[1], t[2]]).collect(),
            },
        ));
    }
    None
}

impl Recording {
    /// The scene geometry: one body per tracked collider, named like its `/tf` frame.
    fn geometry(&self, world: &World) -> Vec<BodyGeometry> {
        let physics = world.physics();
        self.tracked
            .iter()
            .filter_map(|t| {
                let c = physics.colliders.get(t.collider)?;
                let (pose, geometry) = geometry_of(c.shape())?;
                Some(BodyGeometry {
                    name: t.name.clone(),
                    shapes: vec![(pose, geometry)],
                })
            })
            .collect()
    }

    /// Poses of every tracked collider read from the world (valid after a physics step).
    pub(super) fn world_poses(&self, world: &World) -> Vec<(String, Isometry3<f64>)> {
        let physics = world.physics();
        self.tracked
            .iter()
            .filter_map(|t| {
                let c = physics.colliders.get(t.collider)?;
                Some((t.name.clone(), pose_from_rapier(c.position())))
            })
            .collect()
    }

    /// Poses computed from the kinematics (between physics phases the world is not moved).
    fn kinematic_poses(
        &self,
        object: &Isometry3<f64>,
        palm: &Isometry3<f64>,
        hand: &[Isometry3<f64>],
        links: &[Isometry3<f64>],
    ) -> Vec<(String, Isometry3<f64>)> {
        self.tracked
            .iter()
            .filter_map(|t| {
                let pose = match t.owner {
                    Owner::Fixed(p) => p,
                    Owner::Object => object * t.rel,
                    Owner::Hand(k) => palm * hand.get(k)?,
                    Owner::ArmLink(i) => links.get(i)? * t.rel,
                };
                Some((t.name.clone(), pose))
            })
            .collect()
    }
}

/// Writes `poses` to `/tf`.
pub(super) fn write_poses(
    recorder: &mut EpisodeRecorder,
    t: f64,
    poses: &[(String, Isometry3<f64>)],
) -> Result<(), crate::log::LogError> {
    let refs: Vec<(&str, Isometry3<f64>)> = poses.iter().map(|(n, p)| (n.as_str(), *p)).collect();
    recorder.body_poses(t, &refs)
}

/// Where and how often episodes are recorded.
pub(super) struct RecordSettings {
    dir: PathBuf,
    every: u64,
    env: usize,
    /// Episodes started while recording was on (which of them get recorded).
    pub(super) episodes: u64,
}

impl GraspEnv {
    /// Records every `every`-th episode of this environment (index `env` in the file names)
    /// to `dir` as MCAP; `None` stops recording.
    pub fn record_episodes(&mut self, dir: Option<PathBuf>, every: u64, env: usize) {
        self.record = dir.map(|dir| RecordSettings {
            dir,
            every: every.max(1),
            env,
            episodes: 0,
        });
    }
}

impl RecordSettings {
    /// Counts a new episode and, when it is one to record, opens its log and writes its
    /// header, geometry and first state (observation `obs`).
    pub(super) fn start(
        &mut self,
        setup: &Setup,
        e: &mut Episode,
        table: ColliderHandle,
        obs: &[f32],
    ) -> Result<(), TaskError> {
        let n = self.episodes;
        self.episodes += 1;
        if !n.is_multiple_of(self.every) {
            return Ok(());
        }
        let path = self
            .dir
            .join(format!("env{:03}_episode{n:06}.mcap", self.env));
        let mut recorder = EpisodeRecorder::create(&path)?;
        // The objects pinned (one entry per file object, with its digest): the replay loads
        // the same objects or refuses a file that changed since.
        let config_json = serde_json::to_string(&setup.models.pinned_config(&setup.config))
            .map_err(|err| TaskError::Config(err.to_string()))?;
        recorder.episode_header(&EpisodeHeader::new(
            e.episode_seed,
            config_json,
            e.object_index.to_string(),
        ))?;
        recorder.metadata(
            "trigrasp.object",
            BTreeMap::from([("name".to_string(), e.model.name.clone())]),
        )?;
        let tracked = tracked_colliders(e, table);
        e.recording = Some(Recording {
            recorder,
            tracked,
            physics_stride: 5,
            physics_count: 0,
        });
        e.record_step(setup, None, obs, None)
    }
}

/// The colliders of the replay: the table, the object's pieces, the hand's and the arm links'.
fn tracked_colliders(e: &Episode, table: ColliderHandle) -> Vec<Tracked> {
    let physics = e.world.physics();
    let mut tracked = Vec::new();
    let rel_of = |h: ColliderHandle| {
        physics
            .colliders
            .get(h)
            .and_then(|c| c.position_wrt_parent().copied())
            .map(|p| pose_from_rapier(&p))
            .unwrap_or_else(Isometry3::identity)
    };
    if let Some(c) = physics.colliders.get(table) {
        tracked.push(Tracked {
            name: "table".into(),
            collider: table,
            owner: Owner::Fixed(pose_from_rapier(c.position())),
            rel: Isometry3::identity(),
        });
    }
    for (k, &h) in e.object.colliders.iter().enumerate() {
        tracked.push(Tracked {
            name: format!("object/{k}"),
            collider: h,
            owner: Owner::Object,
            rel: rel_of(h),
        });
    }
    let hand = std::iter::once(e.body.palm_collider())
        .chain(e.body.phalanx_colliders().iter().flatten().copied());
    for (k, h) in hand.enumerate() {
        tracked.push(Tracked {
            name: format!("hand/{k}"),
            collider: h,
            owner: Owner::Hand(k),
            rel: Isometry3::identity(),
        });
    }
    for (i, &body) in e.arm.link_bodies().iter().enumerate() {
        if let Some(b) = physics.bodies.get(body) {
            for (j, &h) in b.colliders().iter().enumerate() {
                tracked.push(Tracked {
                    name: format!("arm/link{i}/{j}"),
                    collider: h,
                    owner: Owner::ArmLink(i),
                    rel: rel_of(h),
                });
            }
        }
    }
    tracked
}

impl Episode {
    /// Writes the state after a step (or the reset, without action and reward).
    pub(super) fn record_step(
        &mut self,
        setup: &Setup,
        action: Option<&[f32]>,
        obs: &[f32],
        info: Option<&StepInfo>,
    ) -> Result<(), TaskError> {
        self.record_frame(setup)?;
        let Some(rec) = self.recording.as_mut() else {
            return Ok(());
        };
        let t = self.sim_time;
        if let Some(a) = action {
            let values: Vec<f64> = a.iter().map(|v| f64::from(*v)).collect();
            rec.recorder.action(t, &values)?;
        }
        let values: Vec<f64> = obs.iter().map(|v| f64::from(*v)).collect();
        rec.recorder.observation(t, &values)?;
        if let Some(info) = info {
            let r = &info.reward;
            rec.recorder.message(
                crate::log::TOPIC_REWARD,
                t,
                &RewardMsg {
                    total: r.total,
                    terms: BTreeMap::from([
                        ("distance".to_string(), r.distance),
                        ("time".to_string(), r.time),
                        ("collision".to_string(), r.collision),
                        ("success".to_string(), r.success),
                        ("quality".to_string(), r.quality),
                    ]),
                },
            )?;
        }
        Ok(())
    }

    /// Writes the scene, the poses, the joints and the gripper's status now: a step's
    /// picture without its action, observation and reward (those of the grasp choice's
    /// motions between the agent's action and the episode's end).
    pub(super) fn record_frame(&mut self, setup: &Setup) -> Result<(), TaskError> {
        let poses = self.current_poses(setup)?;
        let Some(rec) = self.recording.as_mut() else {
            return Ok(());
        };
        let t = self.sim_time;
        let geometry = rec.geometry(&self.world);
        rec.recorder.scene(t, &geometry)?;
        write_poses(&mut rec.recorder, t, &poses)?;
        rec.recorder.message(
            crate::log::TOPIC_JOINTS,
            t,
            &JointState {
                names: (1..=7).map(|i| format!("iiwa_joint_{i}")).collect(),
                position: self.q.to_vec(),
                velocity: vec![0.0; 7],
            },
        )?;
        rec.recorder.message(
            crate::log::TOPIC_GRIPPER,
            t,
            &GripperStatusMsg::new(&self.gripper.status(), Vec::new()),
        )?;
        Ok(())
    }

    /// Every tracked collider's pose now: from the world when it stands where the episode
    /// is, else from the kinematics.
    fn current_poses(&self, setup: &Setup) -> Result<Vec<(String, Isometry3<f64>)>, TaskError> {
        let Some(rec) = self.recording.as_ref() else {
            return Ok(Vec::new());
        };
        if self.synced {
            return Ok(rec.world_poses(&self.world));
        }
        let palm = setup.palm_pose(&self.q)?;
        let hand: Vec<Isometry3<f64>> = self.hand.iter().map(|(p, _)| *p).collect();
        Ok(rec.kinematic_poses(
            &self.object_pose,
            &palm,
            &hand,
            &self.arm.link_poses(&self.q),
        ))
    }

    /// Ends the recording of the finished episode.
    pub(super) fn finish_recording(&mut self) -> Result<(), TaskError> {
        if let Some(rec) = self.recording.take() {
            rec.recorder.finish()?;
        }
        Ok(())
    }
}
