//! Approximate convex decomposition with parry's V-HACD, and its on-disk cache.
//!
//! parry works in glam vectors; the conversion to and from nalgebra happens only here and in
//! [`super::shape`].

use std::cell::Cell;
use std::fs;
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Once;

use nalgebra::Point3;
use parry3d_f64::transformation::vhacd::{VHACDParameters, VHACD};
use parry3d_f64::transformation::voxelization::FillMode;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::mesh::TriangleMesh;
use super::shape::{from_parry, to_parry, ConvexHull};
use crate::bounded_read::{self, ReadError};
use crate::float_text::ErrorText;

/// Why a decomposition failed.
#[derive(Debug, Error)]
pub enum DecompositionError {
    /// A V-HACD parameter is outside its range.
    #[error("invalid V-HACD parameter {name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value, as text.
        value: String,
        /// The allowed range.
        reason: &'static str,
    },
    /// The mesh has no triangles or vertices.
    #[error("{mesh}: cannot decompose an empty mesh")]
    EmptyMesh {
        /// Label of the mesh.
        mesh: String,
    },
    /// The mesh refers to missing vertices or holds non-finite coordinates (meshes built by
    /// hand rather than loaded and validated).
    #[error("{mesh}: invalid mesh for decomposition: {reason}")]
    InvalidMesh {
        /// Label of the mesh.
        mesh: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// V-HACD produced no usable hull (for example a mesh thinner than one voxel).
    #[error("{mesh}: V-HACD produced no convex hull with volume (try a finer resolution)")]
    NoHulls {
        /// Label of the mesh.
        mesh: String,
    },
    /// V-HACD panicked on this input; caught so the caller can report it.
    #[error("{mesh}: V-HACD failed internally: {message}")]
    Failed {
        /// Label of the mesh.
        mesh: String,
        /// The panic message, where there was one.
        message: String,
    },
    /// The cache directory could not be created or written.
    #[error("decomposition cache {path}: {source}")]
    Cache {
        /// The path involved.
        path: String,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
}

/// How the voxel grid is filled before decomposition (parry's `FillMode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VoxelFill {
    /// Flood fill from outside: the solid is everything enclosed (closed meshes).
    FloodFill,
    /// Flood fill that also keeps enclosed cavities empty.
    FloodFillWithCavities,
    /// Only the voxels the surface touches (open or thin-shelled meshes).
    SurfaceOnly,
}

/// V-HACD parameters (see parry's `VHACDParameters` for the algorithm's view of each).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VhacdParams {
    /// Voxels along the longest bounding-box edge, 8..=512 (cost grows with its cube).
    pub resolution: u32,
    /// Largest concavity accepted in a piece, relative to the mesh volume, in `[0, 1]`.
    pub concavity: f64,
    /// Most convex hulls returned, 1..=1024.
    pub max_convex_hulls: u32,
    /// Bias towards cuts along symmetry planes, `[0, 1]`.
    pub alpha: f64,
    /// Bias towards cuts along revolution axes, `[0, 1]`.
    pub beta: f64,
    /// Stride of the cutting-plane search, 1..=64.
    pub plane_downsampling: u32,
    /// Stride of the voxels used for trial hulls, 1..=64.
    pub convex_hull_downsampling: u32,
    /// Approximate trial hulls (much faster, little loss).
    pub convex_hull_approximation: bool,
    /// Voxel fill mode.
    pub fill: VoxelFill,
    /// Build the final hulls from the original triangles clipped to each part (tighter) rather
    /// than from voxel corners.
    pub exact_hulls: bool,
}

impl Default for VhacdParams {
    fn default() -> Self {
        Self {
            resolution: 64,
            concavity: 0.01,
            max_convex_hulls: 32,
            alpha: 0.05,
            beta: 0.05,
            plane_downsampling: 4,
            convex_hull_downsampling: 4,
            convex_hull_approximation: true,
            fill: VoxelFill::FloodFill,
            exact_hulls: true,
        }
    }
}

impl VhacdParams {
    /// Checks every parameter against its range.
    pub fn validate(&self) -> Result<(), DecompositionError> {
        fn bad(
            name: &'static str,
            value: impl ErrorText,
            reason: &'static str,
        ) -> DecompositionError {
            DecompositionError::InvalidParameter {
                name,
                value: value.error_text(),
                reason,
            }
        }
        if !(8..=512).contains(&self.resolution) {
            return Err(bad("resolution", self.resolution, "must be within 8..=512"));
        }
        for (name, v) in [
            ("concavity", self.concavity),
            ("alpha", self.alpha),
            ("beta", self.beta),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(name, v, "must be within [0, 1]"));
            }
        }
        if !(1..=1024).contains(&self.max_convex_hulls) {
            return Err(bad(
                "max_convex_hulls",
                self.max_convex_hulls,
                "must be within 1..=1024",
            ));
        }
        for (name, v) in [
            ("plane_downsampling", self.plane_downsampling),
            ("convex_hull_downsampling", self.convex_hull_downsampling),
        ] {
            if !(1..=64).contains(&v) {
                return Err(bad(name, v, "must be within 1..=64"));
            }
        }
        Ok(())
    }

    fn to_parry(&self) -> VHACDParameters {
        VHACDParameters {
            concavity: self.concavity,
            alpha: self.alpha,
            beta: self.beta,
            resolution: self.resolution,
            plane_downsampling: self.plane_downsampling,
            convex_hull_downsampling: self.convex_hull_downsampling,
            fill_mode: match self.fill {
                VoxelFill::FloodFill => FillMode::FloodFill {
                    detect_cavities: false,
                },
                VoxelFill::FloodFillWithCavities => FillMode::FloodFill {
                    detect_cavities: true,
                },
                VoxelFill::SurfaceOnly => FillMode::SurfaceOnly,
            },
            convex_hull_approximation: self.convex_hull_approximation,
            max_convex_hulls: self.max_convex_hulls,
        }
    }
}

/// The result of a decomposition: convex hulls in the mesh's frame and how well they match.
#[derive(Debug, Clone, PartialEq)]
pub struct Decomposition {
    /// The convex pieces.
    pub hulls: Vec<ConvexHull>,
    /// Sum of the hull volumes, m^3 (overlaps counted twice).
    pub hull_volume: f64,
    /// Signed divergence-theorem volume of the input mesh, m^3.
    pub mesh_volume: f64,
    /// `|hull_volume - mesh_volume| / |mesh_volume|` (infinite for a zero-volume mesh).
    pub volume_error: f64,
}

impl Decomposition {
    fn from_hulls(hulls: Vec<ConvexHull>, mesh: &TriangleMesh) -> Self {
        let hull_volume: f64 = hulls.iter().map(ConvexHull::volume).sum();
        let mesh_volume = mesh.signed_volume();
        let volume_error = if mesh_volume.abs() > 0.0 {
            (hull_volume - mesh_volume).abs() / mesh_volume.abs()
        } else {
            f64::INFINITY
        };
        Self {
            hulls,
            hull_volume,
            mesh_volume,
            volume_error,
        }
    }
}

thread_local! {
    /// Set while this thread runs V-HACD under [`quietly`].
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

/// Runs `f` (parry's V-HACD), turning a panic into `Err` without the panic message.
///
/// parry's V-HACD unwraps its internal convex hulls, which fail on some ordinary open meshes
/// (a box with a face missing and a duplicated corner, found by the `fuzz_mesh_obj` target).
/// It has no fallible entry point and its input cannot be checked for the failure in advance,
/// so the panic is contained here and becomes [`DecompositionError::Failed`]. Printing it as
/// well would tell the user of a crash that did not happen: the process panic hook is wrapped
/// (once) so that it stays silent for a panic on a thread inside this function and forwards
/// every other panic, on any thread, unchanged.
fn quietly<R>(f: impl FnOnce() -> R) -> std::thread::Result<R> {
    static WRAP_HOOK: Once = Once::new();
    WRAP_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let result = catch_unwind(AssertUnwindSafe(f));
    QUIET.with(|q| q.set(was));
    result
}

/// Decomposes `mesh` (labelled `name` in errors) into convex hulls, without caching.
pub fn decompose(
    name: &str,
    mesh: &TriangleMesh,
    params: &VhacdParams,
) -> Result<Decomposition, DecompositionError> {
    params.validate()?;
    if mesh.triangles.is_empty() || mesh.vertices.is_empty() {
        return Err(DecompositionError::EmptyMesh {
            mesh: name.to_owned(),
        });
    }
    // parry indexes without checks; a bad index would panic deep inside V-HACD.
    let n = mesh.vertices.len();
    if mesh
        .triangles
        .iter()
        .any(|t| t.iter().any(|&i| i as usize >= n))
    {
        return Err(DecompositionError::InvalidMesh {
            mesh: name.to_owned(),
            reason: "vertex index out of range",
        });
    }
    if !mesh
        .vertices
        .iter()
        .all(|p| p.coords.iter().all(|c| c.is_finite()))
    {
        return Err(DecompositionError::InvalidMesh {
            mesh: name.to_owned(),
            reason: "non-finite vertex",
        });
    }
    let points: Vec<_> = mesh.vertices.iter().map(to_parry).collect();
    let p = params.to_parry();
    let raw = quietly(|| {
        let v = VHACD::decompose(&p, &points, &mesh.triangles, params.exact_hulls);
        if params.exact_hulls {
            v.compute_exact_convex_hulls(&points, &mesh.triangles)
        } else {
            v.compute_convex_hulls(params.convex_hull_downsampling)
        }
    })
    .map_err(|payload| DecompositionError::Failed {
        mesh: name.to_owned(),
        message: crate::caught_panic::panic_text(&payload),
    })?;
    let mut hulls = Vec::with_capacity(raw.len());
    for (verts, _) in raw {
        let pts: Vec<Point3<f64>> = verts.iter().map(from_parry).collect();
        // Re-hull through our checked constructor: drops flat or empty parts (thin features
        // below the voxel size) instead of handing zero-volume pieces to the physics engine.
        if let Ok(h) = ConvexHull::from_points(&pts) {
            hulls.push(h);
        }
    }
    if hulls.is_empty() {
        return Err(DecompositionError::NoHulls {
            mesh: name.to_owned(),
        });
    }
    Ok(Decomposition::from_hulls(hulls, mesh))
}

/// Where a decomposition came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CacheOutcome {
    /// Read from a valid cache entry.
    Hit,
    /// No entry: computed and stored.
    Miss,
    /// An entry existed but failed its checks (named in the string): recomputed and replaced.
    Recomputed(String),
}

/// Decomposition results on disk, one JSON file per (mesh content, parameters) key.
///
/// Entries carry their key and a SHA-256 digest of the hull data; an entry that does not parse,
/// belongs to another key or fails its digest is never trusted but recomputed and replaced.
/// Entries are written to a temporary file and renamed into place, so readers never see a
/// partial file, even with several processes sharing the directory.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DecompositionCache {
    dir: PathBuf,
}

/// Largest cache entry read, bytes: far above the 1024 hulls of the largest parameter set,
/// low enough that a stray huge file in the cache folder is not read into memory.
pub const MAX_ENTRY_BYTES: u64 = 256 << 20;

/// Bump when the stored format or the decomposition pipeline changes meaning.
const CACHE_FORMAT: u32 = 1;

#[derive(Serialize, Deserialize)]
struct CacheEntry {
    format: u32,
    key: String,
    /// Hulls with coordinates stored as f64 bit patterns, so that reading back is exact.
    hulls: Vec<StoredHull>,
    digest: String,
}

#[derive(Serialize, Deserialize)]
struct StoredHull {
    vertices: Vec<[u64; 3]>,
    triangles: Vec<[u32; 3]>,
}

fn hull_digest(hulls: &[StoredHull]) -> String {
    let mut h = Sha256::new();
    h.update((hulls.len() as u64).to_le_bytes());
    for hull in hulls {
        h.update((hull.vertices.len() as u64).to_le_bytes());
        for v in &hull.vertices {
            for c in v {
                h.update(c.to_le_bytes());
            }
        }
        h.update((hull.triangles.len() as u64).to_le_bytes());
        for t in &hull.triangles {
            for i in t {
                h.update(i.to_le_bytes());
            }
        }
    }
    hex(&h.finalize())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl DecompositionCache {
    /// A cache in `dir` (created on first write).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        Self { dir: dir.into() }
    }

    /// The default location: `$TRIGRASP_CACHE_DIR/vhacd`, else `$XDG_CACHE_HOME/trigrasp/vhacd`,
    /// else `$HOME/.cache/trigrasp/vhacd`, else `trigrasp/vhacd` under the system temp dir.
    pub fn default_location() -> Self {
        let env_dir = |var: &str| {
            std::env::var_os(var)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from)
        };
        let base = env_dir("TRIGRASP_CACHE_DIR")
            .or_else(|| env_dir("XDG_CACHE_HOME").map(|d| d.join("trigrasp")))
            .or_else(|| env_dir("HOME").map(|d| d.join(".cache").join("trigrasp")))
            .unwrap_or_else(|| std::env::temp_dir().join("trigrasp"));
        Self::new(base.join("vhacd"))
    }

    /// The cache directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The key of a mesh and parameter set: SHA-256 over the format version, parry's version,
    /// the parameters and the exact mesh content.
    pub fn key(mesh: &TriangleMesh, params: &VhacdParams) -> String {
        let mut h = Sha256::new();
        h.update(b"trigrasp-vhacd");
        h.update(CACHE_FORMAT.to_le_bytes());
        h.update(b"parry3d-f64 0.31");
        // serde_json of a plain struct is deterministic (field order is declaration order).
        h.update(serde_json::to_vec(params).unwrap_or_default());
        h.update(mesh.content_digest());
        hex(&h.finalize())
    }

    /// The file an entry with `key` lives in.
    pub fn entry_path(&self, key: &str) -> PathBuf {
        self.dir.join(format!("{key}.json"))
    }

    /// The cached decomposition of `mesh` with `params`, computing and storing it when the
    /// entry is missing or fails its checks.
    pub fn get_or_compute(
        &self,
        name: &str,
        mesh: &TriangleMesh,
        params: &VhacdParams,
    ) -> Result<(Decomposition, CacheOutcome), DecompositionError> {
        params.validate()?;
        let key = Self::key(mesh, params);
        let path = self.entry_path(&key);
        // A FIFO or a device put where an entry belongs is refused unread (and replaced by
        // the store below) rather than waited on.
        let outcome = match bounded_read::read_regular(&path, MAX_ENTRY_BYTES) {
            Ok(bytes) => match Self::parse_entry(&bytes, &key) {
                Ok(hulls) => {
                    return Ok((Decomposition::from_hulls(hulls, mesh), CacheOutcome::Hit))
                }
                Err(reason) => CacheOutcome::Recomputed(reason),
            },
            Err(ReadError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => CacheOutcome::Miss,
            Err(e @ (ReadError::NotRegular(_) | ReadError::TooLarge { .. })) => {
                CacheOutcome::Recomputed(format!("entry {}: {e}", path.display()))
            }
            Err(e) => CacheOutcome::Recomputed(format!("unreadable entry: {e}")),
        };
        let result = decompose(name, mesh, params)?;
        self.store(&key, &result.hulls)?;
        Ok((result, outcome))
    }

    fn parse_entry(bytes: &[u8], key: &str) -> Result<Vec<ConvexHull>, String> {
        let entry: CacheEntry =
            serde_json::from_slice(bytes).map_err(|e| format!("entry does not parse: {e}"))?;
        if entry.format != CACHE_FORMAT {
            return Err(format!("format {} instead of {CACHE_FORMAT}", entry.format));
        }
        if entry.key != key {
            return Err("entry belongs to another key".into());
        }
        if hull_digest(&entry.hulls) != entry.digest {
            return Err("digest mismatch".into());
        }
        let mut hulls = Vec::with_capacity(entry.hulls.len());
        for (i, h) in entry.hulls.into_iter().enumerate() {
            let vertices: Vec<Point3<f64>> = h
                .vertices
                .iter()
                .map(|v| {
                    Point3::new(
                        f64::from_bits(v[0]),
                        f64::from_bits(v[1]),
                        f64::from_bits(v[2]),
                    )
                })
                .collect();
            let in_range = h
                .triangles
                .iter()
                .all(|t| t.iter().all(|&k| (k as usize) < vertices.len()));
            let finite = vertices
                .iter()
                .all(|p| p.coords.iter().all(|c| c.is_finite()));
            if !in_range || !finite || h.triangles.is_empty() {
                return Err(format!("hull {i} is malformed"));
            }
            hulls.push(ConvexHull {
                vertices,
                triangles: h.triangles,
            });
        }
        if hulls.is_empty() {
            return Err("entry holds no hulls".into());
        }
        Ok(hulls)
    }

    fn store(&self, key: &str, hulls: &[ConvexHull]) -> Result<(), DecompositionError> {
        let cache_err = |path: &Path, source| DecompositionError::Cache {
            path: path.display().to_string(),
            source,
        };
        fs::create_dir_all(&self.dir).map_err(|e| cache_err(&self.dir, e))?;
        let stored: Vec<StoredHull> = hulls
            .iter()
            .map(|h| StoredHull {
                vertices: h
                    .vertices
                    .iter()
                    .map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                    .collect(),
                triangles: h.triangles.clone(),
            })
            .collect();
        let entry = CacheEntry {
            format: CACHE_FORMAT,
            key: key.to_owned(),
            digest: hull_digest(&stored),
            hulls: stored,
        };
        let bytes = serde_json::to_vec(&entry).map_err(|e| cache_err(&self.dir, e.into()))?;
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let tmp = self.dir.join(format!(
            ".{key}.{}.{}.tmp",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let path = self.entry_path(key);
        // `create_new`: a FIFO planted under the temporary name fails the open instead of
        // blocking it.
        let written = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .and_then(|mut f| f.write_all(&bytes))
            .and_then(|()| fs::rename(&tmp, &path));
        if let Err(e) = written {
            // Best effort: a leftover temp file is harmless but untidy.
            let _ = fs::remove_file(&tmp);
            return Err(cache_err(&path, e));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_are_validated_and_serde_round_trips() {
        let p = VhacdParams::default();
        p.validate().unwrap();
        let text = serde_json::to_string(&p).unwrap();
        assert_eq!(serde_json::from_str::<VhacdParams>(&text).unwrap(), p);
        let partial: VhacdParams = serde_json::from_str(r#"{"resolution": 32}"#).unwrap();
        assert_eq!(partial.resolution, 32);
        assert!(serde_json::from_str::<VhacdParams>(r#"{"resolutoin": 32}"#).is_err());
        for bad in [
            VhacdParams {
                resolution: 4,
                ..p.clone()
            },
            VhacdParams {
                concavity: f64::NAN,
                ..p.clone()
            },
            VhacdParams {
                max_convex_hulls: 0,
                ..p.clone()
            },
            VhacdParams {
                plane_downsampling: 0,
                ..p.clone()
            },
            VhacdParams {
                beta: 2.0,
                ..p.clone()
            },
        ] {
            assert!(matches!(
                bad.validate(),
                Err(DecompositionError::InvalidParameter { .. })
            ));
        }
    }

    #[test]
    fn a_box_decomposes_into_tight_hulls() {
        let mesh = TriangleMesh::cuboid(nalgebra::Vector3::new(0.1, 0.06, 0.04));
        let p = VhacdParams {
            resolution: 32,
            concavity: 0.05,
            ..VhacdParams::default()
        };
        let d = decompose("box", &mesh, &p).unwrap();
        assert_eq!(d.hulls.len(), 1);
        // Exact hulls are clipped from the original triangles, so a box is reproduced.
        assert!(d.volume_error < 1e-9, "{}", d.volume_error);
        // Voxel-corner hulls shrink by up to a voxel layer.
        let voxel = decompose(
            "box",
            &mesh,
            &VhacdParams {
                exact_hulls: false,
                ..p
            },
        )
        .unwrap();
        assert!(
            voxel.volume_error > 1e-3 && voxel.volume_error < 0.3,
            "{}",
            voxel.volume_error
        );
    }

    #[test]
    fn hand_built_bad_meshes_are_rejected_before_vhacd() {
        let mut m = TriangleMesh::cuboid(nalgebra::Vector3::new(0.1, 0.06, 0.04));
        m.triangles[2][0] = 8;
        let e = decompose("bad", &m, &VhacdParams::default()).unwrap_err();
        assert!(matches!(e, DecompositionError::InvalidMesh { .. }), "{e}");
        let mut m = TriangleMesh::cuboid(nalgebra::Vector3::new(0.1, 0.06, 0.04));
        m.vertices[1].z = f64::NAN;
        let e = decompose("bad", &m, &VhacdParams::default()).unwrap_err();
        assert!(matches!(e, DecompositionError::InvalidMesh { .. }), "{e}");
        assert!(m.signed_volume().is_nan());
        m.triangles[0][0] = 99;
        let _ = m.signed_volume(); // must not panic
    }

    #[test]
    fn keys_change_with_mesh_and_parameters() {
        let a = TriangleMesh::cuboid(nalgebra::Vector3::new(0.1, 0.06, 0.04));
        let mut b = a.clone();
        b.vertices[0].x += 1e-12;
        let p = VhacdParams::default();
        let q = VhacdParams {
            concavity: 0.02,
            ..p.clone()
        };
        assert_ne!(
            DecompositionCache::key(&a, &p),
            DecompositionCache::key(&b, &p)
        );
        assert_ne!(
            DecompositionCache::key(&a, &p),
            DecompositionCache::key(&a, &q)
        );
        assert_eq!(
            DecompositionCache::key(&a, &p),
            DecompositionCache::key(&a.clone(), &p)
        );
    }
}
