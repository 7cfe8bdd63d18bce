//! The object models shared by every environment of a batch: the arm, the built-in and
//! held-out objects with their surface points, and the random families.

use std::sync::Arc;

use nalgebra::Point3;

use crate::arm::ArmModel;
use crate::objects::heldout::{heldout_mesh, random_heldout_object, PROCEDURAL_HELDOUT_NAME};
use crate::objects::procedural::{random_object, PROCEDURAL_NAME};
use crate::objects::ObjectModel;
use crate::task::config::TaskConfig;
use crate::task::error::TaskError;
use crate::task::outline::surface_points;

/// Surface points of an object (object frame), shared.
pub(super) type SurfacePoints = Arc<Vec<Point3<f64>>>;

/// Models shared by every environment of a batch: the arm, the built-in objects and their
/// outlines, and whether procedural objects are drawn too.
#[derive(Debug)]
pub struct TaskModels {
    /// The iiwa 14 with the default tool (the tool point between the open fingers).
    pub arm: ArmModel,
    /// The built-in objects of the set, in the configuration's order.
    pub objects: Vec<Arc<ObjectModel>>,
    surface: Vec<SurfacePoints>,
    /// The random families of the set (`"procedural"`, `"procedural_heldout"`), in the
    /// configuration's order, each one slot after the fixed objects: every episode of such a
    /// slot draws a fresh object.
    pub families: Vec<RandomFamily>,
}

/// A family whose every episode draws a fresh random object.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RandomFamily {
    /// The training family ([`crate::objects::procedural`]).
    Training,
    /// The disjoint held-out family ([`crate::objects::heldout`]).
    HeldOut,
}

impl RandomFamily {
    /// The family's name in object lists.
    pub fn name(self) -> &'static str {
        match self {
            RandomFamily::Training => PROCEDURAL_NAME,
            RandomFamily::HeldOut => PROCEDURAL_HELDOUT_NAME,
        }
    }

    fn from_name(name: &str) -> Option<Self> {
        [RandomFamily::Training, RandomFamily::HeldOut]
            .into_iter()
            .find(|f| f.name() == name)
    }

    fn draw<R: rand::Rng>(self, rng: &mut R) -> Result<ObjectModel, TaskError> {
        Ok(match self {
            RandomFamily::Training => random_object(rng)?,
            RandomFamily::HeldOut => random_heldout_object(rng)?,
        })
    }
}

impl TaskModels {
    /// Builds the configured objects (all 24 built-ins when the list is empty): built-ins,
    /// held-out meshes (decomposed through the on-disk cache) and random families.
    pub fn load(config: &TaskConfig) -> Result<Self, TaskError> {
        let mut objects = Vec::new();
        for spec in crate::objects::builtin_objects() {
            if config.objects.is_empty() || config.objects.contains(&spec.name) {
                objects.push(Arc::new(spec.build(None)?));
            }
        }
        for name in &config.objects {
            if let Some(mesh) = heldout_mesh(name) {
                objects.push(Arc::new(mesh?));
            }
        }
        if !config.objects.is_empty() {
            // Keep the configuration's order: object indices in infos refer to it.
            objects.sort_by_key(|m| config.objects.iter().position(|n| *n == m.name));
        }
        let surface = objects
            .iter()
            .map(|m| Arc::new(surface_points(m)))
            .collect();
        Ok(TaskModels {
            arm: ArmModel::iiwa14(),
            objects,
            surface,
            families: config
                .objects
                .iter()
                .filter_map(|n| RandomFamily::from_name(n))
                .collect(),
        })
    }

    /// Number of object slots (fixed objects, plus one per random family).
    pub fn slots(&self) -> usize {
        self.objects.len() + self.families.len()
    }

    /// Object names by slot index (a random family by its name).
    pub fn object_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.objects.iter().map(|o| o.name.clone()).collect();
        names.extend(self.families.iter().map(|f| f.name().to_string()));
        names
    }

    /// The model of slot `index` (a fresh random one for a family's slot).
    pub(super) fn model<R: rand::Rng>(
        &self,
        index: usize,
        rng: &mut R,
    ) -> Result<(Arc<ObjectModel>, SurfacePoints), TaskError> {
        if let (Some(m), Some(s)) = (self.objects.get(index), self.surface.get(index)) {
            return Ok((m.clone(), s.clone()));
        }
        let family = self
            .families
            .get(index.saturating_sub(self.objects.len()))
            .copied()
            .ok_or_else(|| {
                TaskError::invalid("object", index, format!("an index below {}", self.slots()))
            })?;
        let m = family.draw(rng)?;
        let s = surface_points(&m);
        Ok((Arc::new(m), Arc::new(s)))
    }
}
