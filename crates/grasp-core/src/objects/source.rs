//! Object sources: the entries of a task's `objects` list that name files rather than the
//! objects compiled into the crate, and their resolution into [`ObjectSpec`]s.
//!
//! An entry ([`ObjectEntry`]) is a name (a built-in, a held-out mesh, a random family) or a
//! table ([`ObjectSource`]) with exactly one of:
//!
//! - `mesh = PATH`: one OBJ, STL or PLY file;
//! - `dir = PATH`: every mesh file under a folder, recursively, in sorted order, one object
//!   each, named by its path relative to the folder without the extension (`kitchen/mug`).
//!   Dataset layouts are recognised: a sub-folder holding one of [`DATASET_LAYOUTS`] (YCB's
//!   `google_16k/textured.obj`, Google Scanned Objects' `meshes/model.obj`, ...) or a single
//!   mesh file in all of its tree is one object named by the folder. PATH may also be a
//!   manifest, a `.toml` file listing tables like these under `[[objects]]` (its paths
//!   relative to the manifest's folder; the options of the entry naming it fill in the options
//!   its tables leave out);
//! - `urdf = PATH`: a single-link object URDF ([`super::urdf_object`]).
//!
//! and the options `name` (for a folder or a manifest: a prefix, `prefix/relative/path`),
//! `scale` (a factor, or three) or `fit_extent` (the largest extent scaled to that many
//! metres), `mass` or `density`, `material` (a preset) and `friction` (over the preset's),
//! `up` (`"z"`, or `"y"` for y-up files: turned +90 degrees about x so that +y becomes +z),
//! and `digest` (the content digest the files must still have; [`SourceObject::pinned`]
//! writes it).
//!
//! Relative paths resolve against the base folder the caller gives: the working directory
//! for a configuration given as JSON (the Python loader makes the paths of a TOML run file
//! absolute against the file's folder before handing them over), the manifest's folder for
//! the tables of a manifest.
//!
//! Resolution ([`resolve_entries`]) is cheap: it scans folders, reads URDFs and manifests and
//! hashes every file (in parallel, the order kept), but loads no mesh; names must come out
//! unique. [`SourceObject::spec`] then loads the mesh into an [`ObjectSpec`], whose build goes
//! through the decomposition cache.

use std::collections::HashMap;
use std::fmt;
use std::path::{Path, PathBuf};

use nalgebra::Point3;
use rayon::prelude::*;
use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::builtin::{Family, ObjectError, ObjectGeometry, ObjectSpec};
use super::decompose::VhacdParams;
use super::material::Material;
use super::mesh::{LoadOptions, MeshError, TriangleMesh};
use super::repair::RepairReport;
use super::urdf_object::{parse_object_urdf, ObjectUrdf, ObjectUrdfError, MAX_FRICTION};
use crate::arm::urdf::read_urdf_text;
use crate::bounded_read::{self, ReadError};
use crate::float_text::ErrorText;

/// Extensions (lower case) of the mesh files a folder scan picks up.
pub const MESH_EXTENSIONS: [&str; 3] = ["obj", "stl", "ply"];

/// Files that make a sub-folder one object of a dataset, in order of preference (the first
/// present is the object's mesh): YCB (`google_16k`, `poisson`, `tsdf`), Google Scanned
/// Objects (`meshes/model.obj`), ShapeNet (`models/model_normalized.obj`).
pub const DATASET_LAYOUTS: [&str; 11] = [
    "google_16k/textured.obj",
    "google_16k/nontextured.ply",
    "google_16k/nontextured.stl",
    "google_64k/textured.obj",
    "google_512k/textured.obj",
    "poisson/textured.obj",
    "poisson/nontextured.ply",
    "tsdf/textured.obj",
    "tsdf/nontextured.ply",
    "meshes/model.obj",
    "models/model_normalized.obj",
];

/// Most objects one folder or manifest may give: beyond it an evaluation would take days
/// and a training set hold more than the cache is meant for; split the folder instead.
pub const MAX_FOLDER_OBJECTS: usize = 4096;

/// Most directory entries one folder scan looks at (a wrong path such as `/` or a home folder
/// stops here rather than walking the disk).
pub const MAX_SCAN_ENTRIES: usize = 100_000;

/// Deepest folder nesting a scan descends.
pub const MAX_SCAN_DEPTH: usize = 32;

/// Largest manifest read, bytes.
pub const MAX_MANIFEST_BYTES: u64 = 4 << 20;

/// Deepest chain of manifests naming manifests (a manifest naming itself stops here).
pub const MAX_MANIFEST_NESTING: usize = 8;

/// Longest object name, characters.
pub const MAX_NAME_CHARS: usize = 200;

/// Largest mass of an object source, kg.
pub const MAX_MASS_KG: f64 = 1000.0;

/// Density range of an object source, kg/m^3 (from aerogel-like foams to osmium).
pub const DENSITY_RANGE: [f64; 2] = [1.0, 25_000.0];

/// Range of each scale factor.
pub const SCALE_RANGE: [f64; 2] = [1e-6, 1e6];

/// Why an object source could not be resolved or loaded. Every variant names the entry
/// (`objects[2]`, with the file or folder) and, where there is one, the value and the range.
#[derive(Debug, Error)]
pub enum SourceError {
    /// A field of an entry is out of its range or conflicts with another.
    #[error("invalid object source: {field} = {value}; allowed: {allowed}")]
    Invalid {
        /// The key path (`objects[2].fit_extent`).
        field: String,
        /// The value found.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A file or folder could not be read.
    #[error("{origin}: cannot read {path}: {message}")]
    Io {
        /// The entry.
        origin: String,
        /// The path.
        path: String,
        /// The operating system's message (or why the file was refused unread).
        message: String,
    },
    /// A folder holds more than [`MAX_FOLDER_OBJECTS`] objects or more than
    /// [`MAX_SCAN_ENTRIES`] entries, or nests deeper than [`MAX_SCAN_DEPTH`].
    #[error("{origin}: {what}; split the folder or list the objects in a manifest")]
    TooLarge {
        /// The entry.
        origin: String,
        /// What is too large, with the limit.
        what: String,
    },
    /// A manifest is not valid TOML or not a list of object tables.
    #[error("{origin}: manifest {file}: {message}")]
    Manifest {
        /// The entry.
        origin: String,
        /// The manifest.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// An object URDF could not be used.
    #[error("{origin}: {source}")]
    Urdf {
        /// The entry.
        origin: String,
        /// The cause (names the file).
        #[source]
        source: Box<ObjectUrdfError>,
    },
    /// Two entries give the same object name.
    #[error("object name {name:?} is given twice: by {first} and by {second}; names must be unique (set `name` on one of them)")]
    NameClash {
        /// The name.
        name: String,
        /// Where it came from first.
        first: String,
        /// Where it came from again.
        second: String,
    },
    /// A file's content is no longer what the configuration recorded (`digest`).
    #[error("{origin}: {file} changed since it was recorded (digest {found}, recorded {expected}); re-run from the current files or restore them")]
    Changed {
        /// The entry.
        origin: String,
        /// The file (or files) whose content changed.
        file: String,
        /// The recorded digest.
        expected: String,
        /// The digest of the file now.
        found: String,
    },
    /// The same file (by content) is in the training and the evaluation set.
    #[error("{file} is in both the training set ({train}) and the evaluation set ({eval}); the sets must not share a file")]
    SplitOverlap {
        /// The file of the evaluation set.
        file: String,
        /// The training entry giving it (with its file when that differs).
        train: String,
        /// The evaluation entry giving it.
        eval: String,
    },
    /// A mesh file could not be loaded or built.
    #[error("{origin}: {source}")]
    Object {
        /// The entry.
        origin: String,
        /// The cause (names the file).
        #[source]
        source: Box<ObjectError>,
    },
}

impl SourceError {
    fn invalid(
        field: impl Into<String>,
        value: impl ErrorText,
        allowed: impl Into<String>,
    ) -> Self {
        SourceError::Invalid {
            field: field.into(),
            value: value.error_text(),
            allowed: allowed.into(),
        }
    }
}

/// One entry of an `objects` list: a name or a source table.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum ObjectEntry {
    /// A built-in object, a held-out mesh or a random family.
    Name(String),
    /// Files: a mesh, a folder or manifest, an object URDF.
    Source(Box<ObjectSource>),
}

impl ObjectEntry {
    /// The name of a name entry.
    pub fn name(&self) -> Option<&str> {
        match self {
            ObjectEntry::Name(n) => Some(n),
            ObjectEntry::Source(_) => None,
        }
    }
}

impl From<&str> for ObjectEntry {
    fn from(name: &str) -> Self {
        ObjectEntry::Name(name.to_string())
    }
}

impl From<String> for ObjectEntry {
    fn from(name: String) -> Self {
        ObjectEntry::Name(name)
    }
}

impl From<ObjectSource> for ObjectEntry {
    fn from(source: ObjectSource) -> Self {
        ObjectEntry::Source(Box::new(source))
    }
}

impl PartialEq<&str> for ObjectEntry {
    fn eq(&self, other: &&str) -> bool {
        self.name() == Some(*other)
    }
}

impl<'de> Deserialize<'de> for ObjectEntry {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct EntryVisitor;
        impl<'de> Visitor<'de> for EntryVisitor {
            type Value = ObjectEntry;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str(
                    "an object name or a table with one of mesh, dir, urdf (e.g. {\"dir\": \"my_objects\", \"fit_extent\": 0.08})",
                )
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<ObjectEntry, E> {
                Ok(ObjectEntry::Name(v.to_string()))
            }
            fn visit_string<E: de::Error>(self, v: String) -> Result<ObjectEntry, E> {
                Ok(ObjectEntry::Name(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<ObjectEntry, A::Error> {
                // Through the map access handed in, so that key paths stay tracked.
                ObjectSource::deserialize(de::value::MapAccessDeserializer::new(map))
                    .map(ObjectEntry::from)
            }
        }
        deserializer.deserialize_any(EntryVisitor)
    }
}

/// Which axis of a file points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// +z up (the task's frame; most robotics meshes).
    #[default]
    Z,
    /// +y up (many game and graphics exports): turned +90 degrees about x.
    Y,
}

/// A scale factor for every axis, or one per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Scale {
    /// The same factor on x, y and z.
    Uniform(f64),
    /// Factors on x, y and z.
    Axes([f64; 3]),
}

impl Scale {
    /// The factors on x, y and z.
    pub fn factors(self) -> [f64; 3] {
        match self {
            Scale::Uniform(s) => [s; 3],
            Scale::Axes(a) => a,
        }
    }
}

impl<'de> Deserialize<'de> for Scale {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct ScaleVisitor;
        impl<'de> Visitor<'de> for ScaleVisitor {
            type Value = Scale;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a positive number or a list of three")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Scale, E> {
                Ok(Scale::Uniform(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Scale, E> {
                Ok(Scale::Uniform(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Scale, E> {
                Ok(Scale::Uniform(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Scale, A::Error> {
                let mut axes = [0.0; 3];
                for (i, a) in axes.iter_mut().enumerate() {
                    *a = seq
                        .next_element()?
                        .ok_or_else(|| de::Error::invalid_length(i, &self))?;
                }
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(4, &self));
                }
                Ok(Scale::Axes(axes))
            }
        }
        deserializer.deserialize_any(ScaleVisitor)
    }
}

/// A table of an `objects` list: where the files are and how to make objects of them (the
/// module docs list the keys).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectSource {
    /// One mesh file (OBJ, STL, PLY).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<String>,
    /// A folder of mesh files, or a manifest (`.toml`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dir: Option<String>,
    /// A single-link object URDF.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub urdf: Option<String>,
    /// The object's name (a mesh, a URDF), or the prefix of the names (a folder, a manifest).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    /// Factor(s) from file units to metres (0.001 for millimetres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<Scale>,
    /// The largest extent of the object after loading, m (instead of `scale`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit_extent: Option<f64>,
    /// Mass, kg (instead of `density`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Density, kg/m^3 (instead of `mass`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// Material preset (default `plastic`; a URDF's friction and mass still apply).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub material: Option<String>,
    /// Friction coefficient, over the preset's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction: Option<f64>,
    /// Which axis of the file points up.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub up: Option<UpAxis>,
    /// Content digest the files must have (`sha256:` and 64 hex digits), as
    /// [`SourceObject::pinned`] records it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub digest: Option<String>,
}

/// Range of `fit_extent`, m: the extents a loaded mesh may have.
pub fn fit_extent_range() -> [f64; 2] {
    let d = LoadOptions::default();
    [d.min_extent, d.max_extent]
}

fn in_range(field: String, v: f64, [lo, hi]: [f64; 2], unit: &str) -> Result<(), SourceError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(SourceError::invalid(
            field,
            v,
            format!(
                "a number in [{}, {}]{unit}",
                lo.error_text(),
                hi.error_text()
            ),
        ))
    }
}

impl ObjectSource {
    /// Which file key is set, as (key, path); `None` unless exactly one is.
    fn target(&self) -> Option<(&'static str, &str)> {
        let keys = [
            ("mesh", self.mesh.as_deref()),
            ("dir", self.dir.as_deref()),
            ("urdf", self.urdf.as_deref()),
        ];
        let mut set = keys.into_iter().filter_map(|(k, v)| v.map(|v| (k, v)));
        match (set.next(), set.next()) {
            (Some(one), None) => Some(one),
            _ => None,
        }
    }

    /// Checks shapes and ranges (no file is touched); `field` is the entry's key path
    /// (`objects[2]`), which the errors extend with the key.
    pub fn validate(&self, field: &str) -> Result<(), SourceError> {
        let Some((key, path)) = self.target() else {
            let given: Vec<&str> = [
                ("mesh", &self.mesh),
                ("dir", &self.dir),
                ("urdf", &self.urdf),
            ]
            .iter()
            .filter(|(_, v)| v.is_some())
            .map(|(k, _)| *k)
            .collect();
            return Err(SourceError::invalid(
                field,
                if given.is_empty() {
                    "a table without mesh, dir or urdf".to_string()
                } else {
                    format!("a table with {}", given.join(" and "))
                },
                "exactly one of mesh = PATH, dir = PATH (a folder or a manifest .toml), urdf = PATH",
            ));
        };
        if path.is_empty() || path.contains('\0') {
            return Err(SourceError::invalid(
                format!("{field}.{key}"),
                format!("{path:?}"),
                "a non-empty path",
            ));
        }
        if key == "mesh" && !has_mesh_extension(Path::new(path)) {
            return Err(SourceError::invalid(
                format!("{field}.mesh"),
                format!("{path:?}"),
                "a .obj, .stl or .ply file (a folder or a manifest goes in dir, a URDF in urdf)",
            ));
        }
        if let Some(name) = &self.name {
            check_name(&format!("{field}.name"), name)?;
        }
        if let (Some(_), Some(f)) = (self.scale, self.fit_extent) {
            return Err(SourceError::invalid(
                format!("{field}.fit_extent"),
                f,
                format!("not together with {field}.scale (give one of them)"),
            ));
        }
        if let Some(s) = self.scale {
            for (i, v) in s.factors().into_iter().enumerate() {
                let at = match s {
                    Scale::Uniform(_) => format!("{field}.scale"),
                    Scale::Axes(_) => format!("{field}.scale[{i}]"),
                };
                in_range(at, v, SCALE_RANGE, "")?;
            }
        }
        if let Some(f) = self.fit_extent {
            in_range(format!("{field}.fit_extent"), f, fit_extent_range(), " m")?;
        }
        if let (Some(_), Some(d)) = (self.mass, self.density) {
            return Err(SourceError::invalid(
                format!("{field}.density"),
                d,
                format!("not together with {field}.mass (give one of them)"),
            ));
        }
        if let Some(m) = self.mass {
            if !(m.is_finite() && m > 0.0 && m <= MAX_MASS_KG) {
                return Err(SourceError::invalid(
                    format!("{field}.mass"),
                    m,
                    format!("a mass in (0, {MAX_MASS_KG}] kg"),
                ));
            }
        }
        if let Some(d) = self.density {
            in_range(format!("{field}.density"), d, DENSITY_RANGE, " kg/m^3")?;
        }
        if let Some(m) = &self.material {
            if Material::by_name(m).is_none() {
                let names: Vec<String> = Material::presets().into_iter().map(|m| m.name).collect();
                return Err(SourceError::invalid(
                    format!("{field}.material"),
                    format!("{m:?}"),
                    format!("one of {}", names.join(", ")),
                ));
            }
        }
        if let Some(f) = self.friction {
            in_range(format!("{field}.friction"), f, [0.0, MAX_FRICTION], "")?;
        }
        if let Some(d) = &self.digest {
            if key == "dir" {
                return Err(SourceError::invalid(
                    format!("{field}.digest"),
                    format!("{d:?}"),
                    "a digest on a mesh or urdf entry (a folder's files each have their own)",
                ));
            }
            if parse_digest(d).is_none() {
                return Err(SourceError::invalid(
                    format!("{field}.digest"),
                    format!("{d:?}"),
                    "\"sha256:\" and 64 lower-case hex digits",
                ));
            }
        }
        Ok(())
    }

    /// `self` with the options it leaves out taken from `outer` (the entry naming the
    /// manifest it is in); the name becomes `outer.name/name`.
    fn inheriting(&self, outer: &ObjectSource) -> ObjectSource {
        let mut s = self.clone();
        if s.scale.is_none() && s.fit_extent.is_none() {
            s.scale = outer.scale;
            s.fit_extent = outer.fit_extent;
        }
        if s.mass.is_none() && s.density.is_none() {
            s.mass = outer.mass;
            s.density = outer.density;
        }
        s.material = s.material.or_else(|| outer.material.clone());
        s.friction = s.friction.or(outer.friction);
        s.up = s.up.or(outer.up);
        s.name = match (&outer.name, &s.name) {
            (Some(prefix), Some(name)) => Some(format!("{prefix}/{name}")),
            (Some(prefix), None) => Some(prefix.clone()),
            (None, name) => name.clone(),
        };
        s
    }
}

/// Refuses an empty name, control characters, surrounding spaces and names longer than
/// [`MAX_NAME_CHARS`].
fn check_name(field: &str, name: &str) -> Result<(), SourceError> {
    let ok = !name.is_empty()
        && name.chars().count() <= MAX_NAME_CHARS
        && !name.chars().any(char::is_control)
        && name.trim() == name;
    if ok {
        Ok(())
    } else {
        Err(SourceError::invalid(
            field,
            format!("{name:?}"),
            format!(
                "a name of 1 to {MAX_NAME_CHARS} characters without control characters or surrounding spaces"
            ),
        ))
    }
}

fn has_mesh_extension(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| MESH_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The 32 bytes of a `sha256:<64 hex>` digest.
fn parse_digest(text: &str) -> Option<[u8; 32]> {
    let hex = text.strip_prefix("sha256:")?;
    if hex.len() != 64
        || !hex
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
    {
        return None;
    }
    let mut out = [0u8; 32];
    for (i, byte) in out.iter_mut().enumerate() {
        *byte = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(out)
}

fn digest_text(bytes: &[u8]) -> String {
    let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    format!("sha256:{hex}")
}

/// One object that an entry resolved to, with the digest of its files; [`SourceObject::spec`]
/// loads it.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceObject {
    /// The object's name.
    pub name: String,
    /// Index of the entry in the configuration's list.
    pub entry: usize,
    /// Where it came from, for messages: `objects[2] (folder /data/ycb)`.
    pub origin: String,
    /// The mesh file.
    pub mesh: PathBuf,
    /// The object URDF that named the mesh, with what it says.
    pub urdf: Option<(PathBuf, ObjectUrdf)>,
    /// The options that apply (those of the entry, a manifest's filled in).
    pub options: ObjectSource,
    /// Digest of the object's files: the mesh file, or the URDF and its mesh.
    pub digest: String,
    /// Digest of the mesh file alone (the same file in two sets is found by it).
    pub mesh_digest: String,
}

/// What an entry of an `objects` list resolved to.
#[derive(Debug, Clone, PartialEq)]
pub enum ResolvedEntry {
    /// A name entry (a built-in, a held-out mesh, a random family), as given.
    Name {
        /// The name.
        name: String,
        /// Index of the entry.
        entry: usize,
    },
    /// One object of a source entry (a folder gives many).
    Object(Box<SourceObject>),
}

/// A mesh file found for an entry, before hashing.
struct Candidate {
    name: String,
    entry: usize,
    origin: String,
    mesh: PathBuf,
    urdf: Option<(PathBuf, ObjectUrdf, Vec<u8>)>,
    options: ObjectSource,
}

/// Resolves the entries of an `objects` list (`field`: its key path, e.g. `objects`), relative
/// paths against `base`: folders scanned, manifests and URDFs read, every file hashed (in
/// parallel; the order of the list and of each folder kept), recorded digests checked, and
/// the names checked to be unique. No mesh is loaded.
pub fn resolve_entries(
    entries: &[ObjectEntry],
    base: &Path,
    field: &str,
) -> Result<Vec<ResolvedEntry>, SourceError> {
    enum Slot {
        Name(String, usize),
        Files(Vec<Candidate>),
    }
    let mut slots = Vec::with_capacity(entries.len());
    for (i, entry) in entries.iter().enumerate() {
        let at = format!("{field}[{i}]");
        match entry {
            ObjectEntry::Name(n) => slots.push(Slot::Name(n.clone(), i)),
            ObjectEntry::Source(s) => {
                s.validate(&at)?;
                let mut found = Vec::new();
                expand(s, i, &at, base, 0, &mut found)?;
                slots.push(Slot::Files(found));
            }
        }
    }
    let mut out = Vec::new();
    for slot in slots {
        match slot {
            Slot::Name(name, entry) => out.push(ResolvedEntry::Name { name, entry }),
            Slot::Files(found) => {
                let hashed: Result<Vec<SourceObject>, SourceError> =
                    found.into_par_iter().map(hash_candidate).collect();
                out.extend(
                    hashed?
                        .into_iter()
                        .map(|o| ResolvedEntry::Object(Box::new(o))),
                );
            }
        }
    }
    let mut seen: HashMap<&str, String> = HashMap::new();
    for r in &out {
        let (name, origin) = match r {
            ResolvedEntry::Name { name, entry } => (name.as_str(), format!("{field}[{entry}]")),
            ResolvedEntry::Object(o) => (o.name.as_str(), o.origin_with_file()),
        };
        if let Some(first) = seen.get(name) {
            return Err(SourceError::NameClash {
                name: name.to_string(),
                first: first.clone(),
                second: origin,
            });
        }
        seen.insert(name, origin);
    }
    Ok(out)
}

/// Refuses a training and an evaluation set that share a mesh file (by content); both as
/// [`resolve_entries`] gave them.
pub fn check_split(train: &[ResolvedEntry], eval: &[ResolvedEntry]) -> Result<(), SourceError> {
    let mut by_digest: HashMap<&str, &SourceObject> = HashMap::new();
    for r in train {
        if let ResolvedEntry::Object(o) = r {
            by_digest.entry(o.mesh_digest.as_str()).or_insert(o);
        }
    }
    for r in eval {
        if let ResolvedEntry::Object(o) = r {
            if let Some(t) = by_digest.get(o.mesh_digest.as_str()) {
                let train = if t.mesh == o.mesh {
                    t.origin.clone()
                } else {
                    t.origin_with_file()
                };
                return Err(SourceError::SplitOverlap {
                    file: o.mesh.display().to_string(),
                    train,
                    eval: o.origin.clone(),
                });
            }
        }
    }
    Ok(())
}

/// `path` against `base` when relative, made absolute (against the working directory) so
/// that recorded configurations do not depend on where they are read.
fn locate(base: &Path, path: &str) -> PathBuf {
    let p = base.join(path);
    std::path::absolute(&p).unwrap_or(p)
}

fn expand(
    source: &ObjectSource,
    entry: usize,
    at: &str,
    base: &Path,
    nesting: usize,
    out: &mut Vec<Candidate>,
) -> Result<(), SourceError> {
    if let Some(mesh) = &source.mesh {
        let path = locate(base, mesh);
        let name = match &source.name {
            Some(n) => n.clone(),
            None => stem_name(&path),
        };
        out.push(Candidate {
            name,
            entry,
            origin: format!("{at} (mesh {})", path.display()),
            mesh: path,
            urdf: None,
            options: source.clone(),
        });
    } else if let Some(urdf) = &source.urdf {
        let path = locate(base, urdf);
        let origin = format!("{at} (urdf {})", path.display());
        let urdf_error = |source: ObjectUrdfError| SourceError::Urdf {
            origin: origin.clone(),
            source: Box::new(source),
        };
        let text = read_urdf_text(&path).map_err(|e| urdf_error(e.into()))?;
        let parsed = parse_object_urdf(&text, &path.display().to_string()).map_err(urdf_error)?;
        let mesh = parsed.mesh_file(&path);
        if !has_mesh_extension(&mesh) {
            return Err(SourceError::Urdf {
                origin,
                source: Box::new(ObjectUrdfError::NotAnObject {
                    file: path.display().to_string(),
                    message: format!(
                        "the mesh {:?} is not a .obj, .stl or .ply file",
                        parsed.mesh_reference
                    ),
                }),
            });
        }
        let name = match &source.name {
            Some(n) => n.clone(),
            None if !parsed.robot.trim().is_empty() => parsed.robot.clone(),
            None => stem_name(&path),
        };
        check_name(&format!("{at} (the URDF's robot name)"), &name)?;
        out.push(Candidate {
            name,
            entry,
            origin,
            mesh,
            urdf: Some((path, parsed, text.into_bytes())),
            options: source.clone(),
        });
    } else if let Some(dir) = &source.dir {
        let path = locate(base, dir);
        let meta = std::fs::metadata(&path).map_err(|e| SourceError::Io {
            origin: at.to_string(),
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        if meta.is_dir() {
            let origin = format!("{at} (folder {})", path.display());
            let before = out.len();
            for (rel, file) in scan_folder(&path, &origin)? {
                let name = match &source.name {
                    Some(prefix) => format!("{prefix}/{rel}"),
                    None => rel,
                };
                check_name(&format!("{origin}: the name of {}", file.display()), &name)?;
                out.push(Candidate {
                    name,
                    entry,
                    origin: origin.clone(),
                    mesh: file,
                    urdf: None,
                    options: source.clone(),
                });
            }
            if out.len() == before {
                return Err(SourceError::Invalid {
                    field: format!("{at}.dir"),
                    value: path.display().to_string(),
                    allowed: format!(
                        "a folder holding mesh files ({}); it has none",
                        MESH_EXTENSIONS.map(|e| format!(".{e}")).join(", ")
                    ),
                });
            }
        } else if path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
        {
            expand_manifest(source, &path, entry, at, nesting, out)?;
        } else {
            return Err(SourceError::invalid(
                format!("{at}.dir"),
                path.display().to_string(),
                "a folder or a manifest .toml",
            ));
        }
    }
    Ok(())
}

/// The tables of a manifest file.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    objects: Vec<ObjectSource>,
}

fn expand_manifest(
    outer: &ObjectSource,
    path: &Path,
    entry: usize,
    at: &str,
    nesting: usize,
    out: &mut Vec<Candidate>,
) -> Result<(), SourceError> {
    let origin = format!("{at} (manifest {})", path.display());
    let manifest_error = |message: String| SourceError::Manifest {
        origin: at.to_string(),
        file: path.display().to_string(),
        message,
    };
    if nesting >= MAX_MANIFEST_NESTING {
        return Err(manifest_error(format!(
            "manifests name manifests more than {MAX_MANIFEST_NESTING} deep (does one name itself?)"
        )));
    }
    let bytes = bounded_read::read_regular(path, MAX_MANIFEST_BYTES)
        .map_err(|e| io_error(&origin, path, e))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        manifest_error(format!(
            "not UTF-8 text (at byte {})",
            e.utf8_error().valid_up_to()
        ))
    })?;
    let manifest: Manifest = toml::from_str(&text).map_err(|e| {
        manifest_error(format!(
            "{} (a manifest lists its objects as [[objects]] tables with mesh, dir or urdf)",
            e.to_string().trim_end()
        ))
    })?;
    let folder = path.parent().unwrap_or(Path::new(""));
    let before = out.len();
    for (j, inner) in manifest.objects.iter().enumerate() {
        let inner_at = format!("{}: objects[{j}]", path.display());
        inner.validate(&inner_at)?;
        let merged = inner.inheriting(outer);
        merged.validate(&inner_at)?;
        // A manifest's own digests are its tables'; the entry naming it has none to pass on.
        expand(&merged, entry, &inner_at, folder, nesting + 1, out)?;
        if out.len() - before > MAX_FOLDER_OBJECTS {
            return Err(SourceError::TooLarge {
                origin,
                what: format!("more than {MAX_FOLDER_OBJECTS} objects"),
            });
        }
    }
    Ok(())
}

fn io_error(origin: &str, path: &Path, e: ReadError) -> SourceError {
    SourceError::Io {
        origin: origin.to_string(),
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// The file stem, as the name of a single mesh.
fn stem_name(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mesh".into())
}

/// A folder as a scan saw it.
struct Node {
    path: PathBuf,
    /// Relative path from the scanned folder, '/'-separated.
    rel: String,
    meshes: Vec<PathBuf>,
    children: Vec<Node>,
    /// The first of [`DATASET_LAYOUTS`] present.
    layout: Option<PathBuf>,
    /// Mesh files in the whole tree.
    total: usize,
    /// A folder below this one holds a dataset layout.
    layout_below: bool,
}

/// The objects of a folder as (name, mesh file), in sorted order (module docs).
pub fn scan_folder(root: &Path, origin: &str) -> Result<Vec<(String, PathBuf)>, SourceError> {
    let mut visited = 0usize;
    let tree = walk(root, String::new(), 0, &mut visited, origin)?;
    let mut out = Vec::new();
    flatten(&tree, true, &mut out);
    if out.len() > MAX_FOLDER_OBJECTS {
        return Err(SourceError::TooLarge {
            origin: origin.to_string(),
            what: format!(
                "{} objects, above the limit of {MAX_FOLDER_OBJECTS}",
                out.len()
            ),
        });
    }
    Ok(out)
}

fn walk(
    dir: &Path,
    rel: String,
    depth: usize,
    visited: &mut usize,
    origin: &str,
) -> Result<Node, SourceError> {
    let io = |path: &Path, e: std::io::Error| SourceError::Io {
        origin: origin.to_string(),
        path: path.display().to_string(),
        message: e.to_string(),
    };
    if depth > MAX_SCAN_DEPTH {
        return Err(SourceError::TooLarge {
            origin: origin.to_string(),
            what: format!(
                "folders nested more than {MAX_SCAN_DEPTH} deep at {}",
                dir.display()
            ),
        });
    }
    let mut entries: Vec<(String, PathBuf, std::fs::FileType)> = Vec::new();
    for item in std::fs::read_dir(dir).map_err(|e| io(dir, e))? {
        let item = item.map_err(|e| io(dir, e))?;
        *visited += 1;
        if *visited > MAX_SCAN_ENTRIES {
            return Err(SourceError::TooLarge {
                origin: origin.to_string(),
                what: format!("more than {MAX_SCAN_ENTRIES} files and folders"),
            });
        }
        let file_name = item.file_name();
        let Some(name) = file_name.to_str() else {
            let path = item.path();
            if has_mesh_extension(&path) {
                return Err(SourceError::Io {
                    origin: origin.to_string(),
                    path: path.display().to_string(),
                    message: "the file name is not UTF-8; rename it".into(),
                });
            }
            continue;
        };
        if name.starts_with('.') {
            continue;
        }
        let kind = item.file_type().map_err(|e| io(&item.path(), e))?;
        entries.push((name.to_string(), item.path(), kind));
    }
    entries.sort_by(|a, b| a.0.cmp(&b.0));
    let mut node = Node {
        path: dir.to_path_buf(),
        rel: rel.clone(),
        meshes: Vec::new(),
        children: Vec::new(),
        layout: None,
        total: 0,
        layout_below: false,
    };
    for (name, path, kind) in entries {
        // Symbolic links to files are followed; links to folders are not (no cycles).
        let is_file = kind.is_file()
            || (kind.is_symlink() && std::fs::metadata(&path).is_ok_and(|m| m.is_file()));
        if kind.is_dir() {
            let child_rel = if rel.is_empty() {
                name
            } else {
                format!("{rel}/{name}")
            };
            let child = walk(&path, child_rel, depth + 1, visited, origin)?;
            node.total += child.total;
            node.layout_below |= child.layout.is_some() || child.layout_below;
            node.children.push(child);
        } else if is_file && has_mesh_extension(&path) {
            node.meshes.push(path);
            node.total += 1;
        }
    }
    node.layout = DATASET_LAYOUTS
        .iter()
        .map(|l| node.path.join(l))
        .find(|p| p.is_file());
    Ok(node)
}

fn flatten(node: &Node, root: bool, out: &mut Vec<(String, PathBuf)>) {
    if !root {
        if let Some(layout) = &node.layout {
            out.push((node.rel.clone(), layout.clone()));
            return;
        }
        // A dataset folder holding one object is that object's collection, not the object.
        if node.total == 1 && !node.layout_below {
            if let Some(file) = single_mesh(node) {
                out.push((node.rel.clone(), file));
                return;
            }
        }
    }
    for m in &node.meshes {
        let stem = stem_name(m);
        let name = if node.rel.is_empty() {
            stem
        } else {
            format!("{}/{stem}", node.rel)
        };
        out.push((name, m.clone()));
    }
    for child in &node.children {
        flatten(child, false, out);
    }
}

fn single_mesh(node: &Node) -> Option<PathBuf> {
    node.meshes
        .first()
        .cloned()
        .or_else(|| node.children.iter().find_map(single_mesh))
}

/// Reads and hashes a candidate's files.
fn hash_candidate(c: Candidate) -> Result<SourceObject, SourceError> {
    let limit = LoadOptions::default().max_file_bytes;
    let bytes = bounded_read::read_regular(&c.mesh, limit).map_err(|e| {
        let origin = match &c.urdf {
            Some((urdf, ..)) => format!("{} (mesh of {})", c.origin, urdf.display()),
            None => c.origin.clone(),
        };
        io_error(&origin, &c.mesh, e)
    })?;
    let mesh_hash: [u8; 32] = Sha256::digest(&bytes).into();
    let mesh_digest = digest_text(&mesh_hash);
    let (digest, files) = match &c.urdf {
        None => (mesh_digest.clone(), c.mesh.display().to_string()),
        Some((urdf, _, text)) => {
            let mut h = Sha256::new();
            h.update(b"trigrasp object urdf\0");
            h.update(Sha256::digest(text));
            h.update(mesh_hash);
            (
                digest_text(&h.finalize()),
                format!("{} or its mesh {}", urdf.display(), c.mesh.display()),
            )
        }
    };
    if let Some(expected) = &c.options.digest {
        if *expected != digest {
            return Err(SourceError::Changed {
                origin: c.origin,
                file: files,
                expected: expected.clone(),
                found: digest,
            });
        }
    }
    Ok(SourceObject {
        name: c.name,
        entry: c.entry,
        origin: c.origin,
        mesh: c.mesh,
        urdf: c.urdf.map(|(p, u, _)| (p, u)),
        options: c.options,
        digest,
        mesh_digest,
    })
}

impl SourceObject {
    /// The origin with the mesh file, for messages where the folder alone is not enough.
    pub fn origin_with_file(&self) -> String {
        if self.origin.contains(&self.mesh.display().to_string()) {
            self.origin.clone()
        } else {
            format!("{}: {}", self.origin, self.mesh.display())
        }
    }

    /// The entry that stands for this object alone, with absolute paths, its name and the
    /// digest of its files: what a recorded configuration keeps, so that a re-run resolves
    /// the same object or refuses a file that changed.
    pub fn pinned(&self) -> ObjectSource {
        let o = &self.options;
        let mut p = ObjectSource {
            name: Some(self.name.clone()),
            scale: o.scale,
            fit_extent: o.fit_extent,
            mass: o.mass,
            density: o.density,
            material: o.material.clone(),
            friction: o.friction,
            up: o.up,
            digest: Some(self.digest.clone()),
            ..ObjectSource::default()
        };
        match &self.urdf {
            Some((urdf, _)) => p.urdf = Some(urdf.display().to_string()),
            None => p.mesh = Some(self.mesh.display().to_string()),
        }
        p
    }

    /// Loads the mesh (repairs as [`load_mesh`](super::io::load_mesh) makes them), applies
    /// the URDF's scale and origin, `up`, `scale` or `fit_extent`, and makes the object spec
    /// with its material and mass; `params` are the decomposition parameters of the build.
    pub fn spec(&self, params: &VhacdParams) -> Result<ObjectSpec, SourceError> {
        Ok(self.spec_with_repairs(params, true)?.0)
    }

    /// [`spec`](Self::spec), with what the repair on load changed; `repair` false refuses a
    /// defective mesh instead ([`LoadOptions::repair`]).
    pub fn spec_with_repairs(
        &self,
        params: &VhacdParams,
        repair: bool,
    ) -> Result<(ObjectSpec, RepairReport), SourceError> {
        let wrap = |source: ObjectError| SourceError::Object {
            origin: self.origin.clone(),
            source: Box::new(source),
        };
        let o = &self.options;
        let file = self.mesh.display().to_string();
        let urdf = self.urdf.as_ref().map(|(_, u)| u);
        let urdf_scale = urdf.map_or([1.0; 3], |u| u.scale);
        let user_scale = o.scale.map_or([1.0; 3], Scale::factors);
        let factors: [f64; 3] = std::array::from_fn(|i| urdf_scale[i] * user_scale[i]);
        let uniform = factors[0] == factors[1] && factors[1] == factors[2];
        let defaults = LoadOptions {
            repair,
            ..LoadOptions::default()
        };
        // A uniform factor goes through the loader, so that a file imported with the same
        // factor gives bit for bit the same mesh (and the same cache entry); anything else is
        // loaded as it is and sized afterwards, the size checked then.
        let direct = uniform
            && o.fit_extent.is_none()
            && urdf.is_none_or(|u| u.origin == nalgebra::Isometry3::identity());
        let options = if direct {
            LoadOptions {
                unit_scale: factors[0],
                ..defaults.clone()
            }
        } else {
            LoadOptions {
                min_extent: 0.0,
                max_extent: f64::MAX,
                ..defaults.clone()
            }
        };
        let material = match &o.material {
            Some(name) => Material::by_name(name).ok_or_else(|| {
                SourceError::invalid(
                    format!("{} material", self.origin),
                    format!("{name:?}"),
                    "a material preset",
                )
            })?,
            None => Material::plastic(),
        };
        let (mut spec, repairs) =
            ObjectSpec::from_mesh_file_with_repairs(&self.mesh, &options, material, params.clone())
                .map_err(wrap)?;
        if let ObjectGeometry::Mesh { mesh, .. } = &mut spec.geometry {
            if !direct {
                for v in &mut mesh.vertices {
                    *v = Point3::new(v.x * factors[0], v.y * factors[1], v.z * factors[2]);
                }
                if let Some(u) = urdf {
                    for v in &mut mesh.vertices {
                        *v = u.origin * *v;
                    }
                }
            }
            if o.up == Some(UpAxis::Y) {
                // +90 degrees about x: (x, y, z) -> (x, -z, y), exact in floating point.
                for v in &mut mesh.vertices {
                    *v = Point3::new(v.x, -v.z, v.y);
                }
            }
            if let Some(fit) = o.fit_extent {
                let extent = mesh.aabb().extents().max();
                if !(extent.is_finite() && extent > 0.0) {
                    return Err(wrap(ObjectError::Mesh(MeshError::AbsurdSize {
                        file: file.clone(),
                        extent,
                        min: defaults.min_extent,
                        max: defaults.max_extent,
                    })));
                }
                mesh.scale(fit / extent);
            }
            if !direct {
                check_extent(mesh, &file, &defaults).map_err(|e| wrap(ObjectError::Mesh(e)))?;
            }
        }
        spec.name = self.name.clone();
        spec.family = Family::Everyday;
        spec.description = match &self.urdf {
            Some((u, _)) => format!("{} (URDF {})", file, u.display()),
            None => file,
        };
        if let Some(f) = o.friction.or(urdf.and_then(|u| u.friction)) {
            spec.material.friction = f;
        }
        spec.mass = o.mass.or(if o.density.is_some() {
            None
        } else {
            urdf.and_then(|u| u.mass)
        });
        if let Some(d) = o.density {
            spec.material = spec.material.with_density(d);
        }
        Ok((spec, repairs))
    }
}

fn check_extent(mesh: &TriangleMesh, file: &str, options: &LoadOptions) -> Result<(), MeshError> {
    let extent = mesh.aabb().extents().max();
    if extent.is_finite() && extent >= options.min_extent && extent <= options.max_extent {
        Ok(())
    } else {
        Err(MeshError::AbsurdSize {
            file: file.to_string(),
            extent,
            min: options.min_extent,
            max: options.max_extent,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entries(json: &str) -> Vec<ObjectEntry> {
        serde_json::from_str(json).unwrap()
    }

    #[test]
    fn entries_are_names_or_tables() {
        let e = entries(
            r#"["mug", {"dir": "objs", "fit_extent": 0.08}, {"mesh": "a.obj", "scale": [1, 2, 3]}]"#,
        );
        assert_eq!(e[0], "mug");
        let ObjectEntry::Source(s) = &e[1] else {
            panic!()
        };
        assert_eq!(s.dir.as_deref(), Some("objs"));
        assert_eq!(s.fit_extent, Some(0.08));
        let ObjectEntry::Source(s) = &e[2] else {
            panic!()
        };
        assert_eq!(s.scale, Some(Scale::Axes([1.0, 2.0, 3.0])));
        let back: Vec<ObjectEntry> =
            serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
        assert_eq!(back, e);
    }

    #[test]
    fn validation_names_the_field_the_value_and_the_range() {
        for (json, expected) in [
            (
                r#"{"mesh": "a.obj", "scale": 0.001, "fit_extent": 0.1}"#,
                "objects[0].fit_extent = 0.1; allowed: not together with objects[0].scale",
            ),
            (
                r#"{"mesh": "a.obj", "mass": 1, "density": 900}"#,
                "objects[0].density = 900",
            ),
            (
                r#"{"mesh": "a.obj", "fit_extent": 5}"#,
                "objects[0].fit_extent = 5; allowed: a number in [0.001, 2] m",
            ),
            (
                r#"{"mesh": "a.obj", "scale": [1, 0, 1]}"#,
                "objects[0].scale[1] = 0",
            ),
            (
                r#"{"mesh": "a.obj", "material": "cheese"}"#,
                "objects[0].material = \"cheese\"; allowed: one of plastic",
            ),
            (r#"{"mesh": "a.dae"}"#, "objects[0].mesh = \"a.dae\""),
            (
                r#"{"mesh": "a.obj", "dir": "b"}"#,
                "objects[0] = a table with mesh and dir",
            ),
            (r#"{"name": "x"}"#, "exactly one of mesh"),
            (
                r#"{"mesh": "a.obj", "friction": -1}"#,
                "objects[0].friction = -1; allowed: a number in [0, 10]",
            ),
            (r#"{"mesh": "a.obj", "name": ""}"#, "objects[0].name = \"\""),
            (
                r#"{"mesh": "a.obj", "digest": "md5:1"}"#,
                "objects[0].digest",
            ),
        ] {
            let s: ObjectSource = serde_json::from_str(json).unwrap();
            let e = s.validate("objects[0]").unwrap_err().to_string();
            assert!(e.contains(expected), "{json}: {e}");
        }
    }

    #[test]
    fn digests_round_trip() {
        let d = digest_text(&[0xab; 32]);
        assert_eq!(parse_digest(&d), Some([0xab; 32]));
        assert_eq!(parse_digest(&d.to_uppercase()), None);
    }
}
