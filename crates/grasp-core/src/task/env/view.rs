//! The hook for pictures of a finished episode (see [`crate::task::rerun`]): the scene
//! where the episode left it. Kept apart from the episode logic; it reads the episode and
//! only ever moves a world whose episode has ended.

use nalgebra::Point3;

use super::{GraspEnv, TaskError};
use crate::sim::World;

/// The scene of a finished episode, for renders.
pub struct EpisodeScene<'a> {
    /// The episode's physics world, every collider where the episode ended.
    pub world: &'a World,
    /// The object's centre of mass, world frame, m.
    pub object_com: Point3<f64>,
    /// The palm's origin, world frame, m.
    pub palm: Point3<f64>,
}

impl GraspEnv {
    /// The finished episode's scene: the world with the arm and the hand placed at the
    /// episode's last joints (after motions checked without physics the world's arm still
    /// stands where the last physics phase left it) and every collider pose updated.
    ///
    /// `None` while the episode goes on (or before the first reset): a scene in flight is
    /// never touched, so this cannot change an episode.
    pub fn finished_scene(&mut self) -> Result<Option<EpisodeScene<'_>>, TaskError> {
        let Some(e) = self.episode.as_mut().filter(|e| e.done) else {
            return Ok(None);
        };
        e.sync(&self.setup)?;
        let palm = self.setup.palm_pose(&e.q)?;
        let object = e.object.pose(&e.world)?;
        e.world.sync_collider_poses();
        let object_com = object * Point3::from(e.model.mass_properties.center_of_mass.coords);
        Ok(Some(EpisodeScene {
            world: &e.world,
            object_com,
            palm: Point3::from(palm.translation.vector),
        }))
    }
}
