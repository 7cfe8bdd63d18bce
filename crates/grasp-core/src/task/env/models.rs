//! The object models shared by every environment of a batch: the arm, the built-in,
//! held-out and file objects with their surface points, and the random families.

use std::path::Path;
use std::sync::Arc;

use nalgebra::Point3;
use rayon::prelude::*;

use crate::arm::ArmModel;
use crate::objects::decompose::DecompositionError;
use crate::objects::heldout::{heldout_mesh, random_heldout_object, PROCEDURAL_HELDOUT_NAME};
use crate::objects::procedural::{random_object, PROCEDURAL_NAME};
use crate::objects::source::{resolve_entries, ObjectEntry, ResolvedEntry, SourceError};
use crate::objects::{builtin_objects, DecompositionCache, ObjectError, ObjectModel, VhacdParams};
use crate::task::config::TaskConfig;
use crate::task::error::TaskError;
use crate::task::graspability::{graspability, Graspability};
use crate::task::outline::surface_points;

/// Surface points of an object (object frame), shared.
pub(super) type SurfacePoints = Arc<Vec<Point3<f64>>>;

/// Models shared by every environment of a batch: the arm, the built-in objects and their
/// outlines, and whether procedural objects are drawn too.
#[derive(Debug)]
pub struct TaskModels {
    /// The iiwa 14 with the default tool (the tool point between the open fingers).
    pub arm: ArmModel,
    /// The fixed objects of the set (built-ins, held-out meshes, files), in the
    /// configuration's order.
    pub objects: Vec<Arc<ObjectModel>>,
    /// Whether the hand can grasp each fixed object, by index (shown, never enforced).
    pub graspability: Vec<Graspability>,
    /// The configuration's `objects` with every file source replaced by one entry per object
    /// (absolute paths, its name, the digest of its files): what an episode log records, so
    /// that its replay loads the same objects or refuses a file that changed.
    pub pinned: Vec<ObjectEntry>,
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
    /// held-out meshes, file sources (resolved against the working directory, see
    /// [`crate::objects::source`]) and random families. Meshes are loaded and decomposed in
    /// parallel through the on-disk cache ([`DecompositionCache::default_location`]), the
    /// configuration's order kept.
    pub fn load(config: &TaskConfig) -> Result<Self, TaskError> {
        Self::load_from(config, Path::new(""))
    }

    /// [`TaskModels::load`] with relative paths resolved against `base`.
    pub fn load_from(config: &TaskConfig, base: &Path) -> Result<Self, TaskError> {
        let resolved = if config.objects.is_empty() {
            builtin_objects()
                .into_iter()
                .enumerate()
                .map(|(entry, s)| ResolvedEntry::Name {
                    name: s.name,
                    entry,
                })
                .collect()
        } else {
            resolve_entries(&config.objects, base, "objects").map_err(TaskError::from_source)?
        };
        let cache = DecompositionCache::default_location();
        let builtins = builtin_objects();
        let params = VhacdParams::default();
        enum Slot {
            Fixed(Arc<ObjectModel>),
            Family(RandomFamily),
        }
        let slots: Vec<Slot> = resolved
            .par_iter()
            .map(|r| -> Result<Slot, TaskError> {
                Ok(match r {
                    ResolvedEntry::Name { name, .. } => {
                        if let Some(family) = RandomFamily::from_name(name) {
                            Slot::Family(family)
                        } else if let Some(spec) = builtins.iter().find(|s| s.name == *name) {
                            Slot::Fixed(Arc::new(spec.build(None)?))
                        } else if let Some(mesh) = heldout_mesh(name) {
                            Slot::Fixed(Arc::new(mesh?))
                        } else {
                            return Err(TaskError::invalid(
                                "objects",
                                name,
                                "a known object name (TaskConfig::validate lists them)",
                            ));
                        }
                    }
                    ResolvedEntry::Object(o) => {
                        let spec = o.spec(&params).map_err(TaskError::from_source)?;
                        let built = match spec.build(Some(&cache)) {
                            // An unwritable cache only costs the decomposition.
                            Err(ObjectError::Decomposition(DecompositionError::Cache {
                                ..
                            })) => spec.build(None),
                            other => other,
                        };
                        Slot::Fixed(Arc::new(built.map_err(|source| {
                            TaskError::Source(SourceError::Object {
                                origin: o.origin_with_file(),
                                source: Box::new(source),
                            })
                        })?))
                    }
                })
            })
            .collect::<Result<_, _>>()?;
        let mut objects = Vec::new();
        let mut families = Vec::new();
        for slot in slots {
            match slot {
                Slot::Fixed(m) => objects.push(m),
                Slot::Family(f) => families.push(f),
            }
        }
        let surface = objects
            .par_iter()
            .map(|m| Arc::new(surface_points(m)))
            .collect();
        let graspability = objects.iter().map(|m| graspability(m, config)).collect();
        let pinned = resolved
            .iter()
            .map(|r| match r {
                ResolvedEntry::Name { name, .. } => ObjectEntry::Name(name.clone()),
                ResolvedEntry::Object(o) => ObjectEntry::from(o.pinned()),
            })
            .collect();
        Ok(TaskModels {
            arm: ArmModel::iiwa14(),
            objects,
            graspability,
            pinned: if config.objects.is_empty() {
                Vec::new()
            } else {
                pinned
            },
            surface,
            families,
        })
    }

    /// `config` with its `objects` replaced by [`TaskModels::pinned`].
    pub fn pinned_config(&self, config: &TaskConfig) -> TaskConfig {
        TaskConfig {
            objects: self.pinned.clone(),
            ..config.clone()
        }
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
