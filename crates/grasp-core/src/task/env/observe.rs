//! Observation: what the episode knows of the object (the simulator's truth, or what the
//! camera saw), and the observation vector written from it (layout in
//! [`crate::task::observation`]).

use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::parry::query as pq;
use rapier3d::parry::shape::SharedShape;
use rapier3d::prelude::Pose;

use super::episode::Episode;
use super::info::{Failure, StepInfo};
use super::Setup;
use crate::camera::{CameraConfig, DepthCamera, DepthNoise, Threads};
use crate::perception::{perceive, Perception, PerceptionConfig};
use crate::sim::convert::{pose_to_rapier, vector_from_rapier, vector_to_rapier};
use crate::sim::world::groups;
use crate::task::config::{TaskConfig, VisionRefresh};
use crate::task::error::TaskError;
use crate::task::observation::{write_observation, write_shape_features, ObjectEstimate};
use crate::task::outline::outline;

/// The task's cameras: one that sees only the table and the object (the picture of an
/// episode's start, arm parked out of view) and one that sees everything (per-step vision).
pub(in crate::task) struct VisionRig {
    parked: DepthCamera,
    live: DepthCamera,
    perception: PerceptionConfig,
}

impl VisionRig {
    /// The rig of a configuration (its checks of the camera and perception settings are the
    /// configuration's).
    pub(in crate::task) fn new(config: &TaskConfig) -> Result<Self, TaskError> {
        let top = config.scene.table_top_z;
        let mut base = CameraConfig::top_down([0.6, 0.0], top);
        if let Some(seed) = config.observation.camera_noise_seed {
            base.noise = DepthNoise::kinect_like(seed);
        }
        let mut parked = base.clone();
        parked.visible = groups::TABLE.memberships | groups::OBJECT.memberships;
        let perception = PerceptionConfig {
            table_top_z: top,
            points: config.observation.perimeter_points,
            ..PerceptionConfig::default()
        };
        perception
            .validate()
            .map_err(|e| TaskError::Config(e.to_string()))?;
        let cam =
            |c: CameraConfig| DepthCamera::new(c).map_err(|e| TaskError::Config(e.to_string()));
        Ok(VisionRig {
            parked: cam(parked)?,
            live: cam(base)?,
            perception,
        })
    }

    /// Reseeds both cameras' noise for the episode of `episode_seed`.
    pub(super) fn reseed(&mut self, config: &TaskConfig, episode_seed: u64) {
        let base = config.observation.camera_noise_seed.unwrap_or(0);
        self.parked.reseed(base.wrapping_add(episode_seed));
        self.live
            .reseed(base.wrapping_add(episode_seed).wrapping_add(1));
    }
}

impl Episode {
    /// After a step: a fresh picture when the episode goes on, the perception status into
    /// `info`, and the observation into `obs` (zeros after a physics fault).
    pub(super) fn observe(
        &mut self,
        setup: &Setup,
        vision: Option<&mut VisionRig>,
        info: &mut StepInfo,
        obs: &mut [f32],
    ) -> Result<(), TaskError> {
        let faulted = info.failure == Failure::SimFault;
        if !self.done && !faulted {
            self.look(setup, vision, false)?;
        }
        info.perception = self.perception;
        if faulted {
            obs.fill(0.0);
            return Ok(());
        }
        self.write_observation(setup, obs)
    }

    /// Takes a picture (at the episode start with the parked camera; later, under per-step
    /// refresh, with the live one) and updates the estimate from it. Without a camera, nothing.
    pub(super) fn look(
        &mut self,
        setup: &Setup,
        vision: Option<&mut VisionRig>,
        episode_start: bool,
    ) -> Result<(), TaskError> {
        let Some(rig) = vision else {
            return Ok(());
        };
        if !episode_start && setup.config.observation.refresh == VisionRefresh::PerEpisode {
            return Ok(());
        }
        let top = setup.config.scene.table_top_z;
        if self.randomized.picture_lost() {
            self.perception = "dropout";
            if episode_start {
                self.forget_estimate(top);
            }
            return Ok(());
        }
        let camera = if episode_start {
            &mut rig.parked
        } else {
            // The live camera sees the arm where the episode has it.
            self.sync(setup)?;
            &mut rig.live
        };
        self.world.sync_collider_poses();
        let mut image = camera.render(&self.world, Threads::One);
        camera.add_noise(&mut image, camera.frames());
        let result = perceive(camera, &image, &rig.perception)
            .map_err(|err| TaskError::Config(err.to_string()))?;
        match &result {
            Perception::Object(p) => {
                self.perception = "ok";
                self.estimate = ObjectEstimate {
                    position: Vector3::new(p.position[0], p.position[1], top + p.height_m / 2.0),
                    height: p.height_m,
                    outline: p
                        .outline
                        .iter()
                        .map(|q| nalgebra::Point2::new(q[0], q[1]))
                        .collect(),
                };
                let mut points = Vec::with_capacity(2 * p.outline.len());
                for q in &p.outline {
                    points.push(vector_to_rapier(&Vector3::new(q[0], q[1], top)));
                    points.push(vector_to_rapier(&Vector3::new(
                        q[0],
                        q[1],
                        top + p.height_m.max(1e-3),
                    )));
                }
                self.perceived = SharedShape::convex_hull(&points);
            }
            Perception::Degenerate { reason, .. } => {
                self.perception = reason.tag();
                if episode_start {
                    self.forget_estimate(top);
                }
            }
        }
        Ok(())
    }

    /// Nothing clean to keep at the episode's start: an empty estimate at the table centre
    /// rather than the simulator's truth.
    fn forget_estimate(&mut self, top: f64) {
        self.estimate = ObjectEstimate {
            position: Vector3::new(0.6, 0.0, top),
            height: 0.0,
            outline: Vec::new(),
        };
        self.perceived = None;
    }

    /// The ground-truth estimate from the simulator (no-op under perception).
    pub(super) fn refresh_estimate(&mut self, setup: &Setup) {
        if setup.perception {
            return;
        }
        let com = self.object_pose * Point3::from(self.model.mass_properties.center_of_mass.coords);
        let top = self
            .surface
            .iter()
            .map(|p| (self.object_pose * p).z)
            .fold(f64::NEG_INFINITY, f64::max);
        let n = setup.config.observation.perimeter_points;
        self.estimate = ObjectEstimate {
            position: com.coords,
            height: (top - setup.config.scene.table_top_z).max(0.0),
            outline: outline(&self.surface, &self.object_pose, n),
        };
    }

    /// Writes the observation of the episode's current state into `obs`.
    pub(super) fn write_observation(
        &self,
        setup: &Setup,
        obs: &mut [f32],
    ) -> Result<(), TaskError> {
        let palm = setup.palm_pose(&self.q)?;
        let tool = setup.models.arm.tool_pose(&self.q)?;
        let closest = self.closest_vector(setup, &palm);
        let mut grip = tool.translation.vector;
        grip.z -= setup.config.scene.table_top_z;
        let mut est = self.estimate.clone();
        est.position.z -= setup.config.scene.table_top_z;
        let table_len = setup.config.table_frame_dim().min(obs.len());
        let (table_frame, shape) = obs.split_at_mut(table_len);
        write_observation(table_frame, &grip, self.target[3], &est, &closest);
        if setup.config.observation.shape_features {
            write_shape_features(shape, &est.outline);
        }
        Ok(())
    }

    /// Vector from the hand's nearest point to the object's nearest point (zero when they
    /// touch).
    fn closest_vector(&self, setup: &Setup, palm: &Isometry3<f64>) -> Vector3<f64> {
        let mut best = (f64::INFINITY, Vector3::zeros());
        // Under perception the object is what the camera saw: the outline prism.
        let perceived: Vec<(Pose, SharedShape)> = self
            .perceived
            .iter()
            .map(|s| (Pose::IDENTITY, s.clone()))
            .collect();
        let object: &[(Pose, SharedShape)] = if setup.perception {
            &perceived
        } else {
            &self.object_shapes
        };
        for (rel, hand_shape) in &self.hand {
            let hp = pose_to_rapier(&(palm * rel));
            for (op, obj_shape) in object {
                if let Ok(cp) =
                    pq::closest_points(&hp, hand_shape.as_ref(), op, obj_shape.as_ref(), 10.0)
                {
                    match cp {
                        pq::ClosestPoints::WithinMargin(a, b) => {
                            let v = vector_from_rapier(b - a);
                            if v.norm() < best.0 {
                                best = (v.norm(), v);
                            }
                        }
                        pq::ClosestPoints::Intersecting => return Vector3::zeros(),
                        pq::ClosestPoints::Disjoint => {}
                    }
                }
            }
        }
        best.1
    }
}
