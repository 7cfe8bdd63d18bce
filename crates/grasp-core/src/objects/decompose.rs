//! Approximate convex decomposition with parry's V-HACD, bounded in time and memory, and its
//! on-disk cache.
//!
//! What V-HACD costs is set by the voxel grid and by how much surface crosses it, not by the
//! triangle count: every voxel a triangle touches is one entry of the voxel-to-triangle map
//! that the exact hulls ([`VhacdParams::exact_hulls`]) clip the triangles against, voxel by
//! voxel. A closed sphere of 100,000 small triangles touches a few thousand voxels; a soup of
//! 10,000 triangles spanning the bounding box touches millions, and the clipped pieces take
//! gigabytes. [`estimate_cost`] predicts that before anything runs, from the grid parry will
//! build and the area of each triangle in voxels, and [`decompose_within`] plans within a
//! [`DecompositionBudget`]: hulls from voxel corners instead of exact ones (which needs no
//! map), then coarser voxels, then a single convex hull. V-HACD itself runs on a worker
//! thread that the caller watches for its deadline and for the cancel request of a
//! [`Progress`]; past the deadline the caller falls back (coarser voxels, then one hull) and
//! leaves the worker to finish on its own (parry cannot be interrupted), its memory counted
//! against later plans until it does. Every fallback is named in the result
//! ([`Decomposition::fallback`]); only results planned from the estimate are cached, under
//! the key of the parameters actually used.
//!
//! parry works in glam vectors; the conversion to and from nalgebra happens only here and in
//! [`super::shape`].

use std::cell::Cell;
use std::fs;
use std::io::Write;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex, Once};
use std::time::{Duration, Instant};

use nalgebra::Point3;
use parry3d_f64::math::Vector as ParryVector;
use parry3d_f64::transformation::vhacd::{VHACDParameters, VHACD};
use parry3d_f64::transformation::voxelization::FillMode;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::mesh::TriangleMesh;
use super::shape::{from_parry, to_parry, ConvexHull};
use crate::bounded_read::{self, ReadError};
use crate::float_text::{Compact, ErrorText};
use crate::progress::Progress;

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
    /// The decomposition was stopped by the cancel request of its [`Progress`].
    #[error("{mesh}: decomposition cancelled")]
    Cancelled {
        /// Label of the mesh.
        mesh: String,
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

/// The time and memory one decomposition may take.
///
/// Before V-HACD runs, its cost is estimated ([`estimate_cost`]); a plan above either limit is
/// made cheaper first (module docs). V-HACD then gets three quarters of `max_seconds`; past
/// that it is abandoned and the rest of the time goes to a coarser run, and past
/// `max_seconds` to a single convex hull.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecompositionBudget {
    /// Wall-clock seconds, `(0, 86400]`.
    pub max_seconds: f64,
    /// Estimated peak memory of V-HACD, MB (2^20 bytes), `[16, 1048576]`.
    pub max_memory_mb: f64,
}

impl Default for DecompositionBudget {
    fn default() -> Self {
        Self {
            max_seconds: 120.0,
            max_memory_mb: 1024.0,
        }
    }
}

impl DecompositionBudget {
    /// Checks both limits against their ranges.
    pub fn validate(&self) -> Result<(), DecompositionError> {
        if !(self.max_seconds > 0.0 && self.max_seconds <= 86_400.0) {
            return Err(DecompositionError::InvalidParameter {
                name: "max_seconds",
                value: self.max_seconds.error_text(),
                reason: "must be within (0, 86400]",
            });
        }
        if !(16.0..=1_048_576.0).contains(&self.max_memory_mb) {
            return Err(DecompositionError::InvalidParameter {
                name: "max_memory_mb",
                value: self.max_memory_mb.error_text(),
                reason: "must be within [16, 1048576]",
            });
        }
        Ok(())
    }
}

/// What [`decompose_within`] did instead of the decomposition it was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FallbackKind {
    /// Hulls from voxel corners rather than from the clipped triangles (`exact_hulls` off).
    VoxelHulls,
    /// A coarser voxel grid (and hulls from voxel corners).
    CoarserVoxels,
    /// One convex hull of the whole mesh.
    ConvexHull,
}

/// A fallback of a decomposition and why it happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fallback {
    /// What was done instead.
    pub kind: FallbackKind,
    /// Decided before running, from the cost estimate (the same on every machine, so the
    /// result is cached under the parameters used); `false` after an overrun or an internal
    /// failure of V-HACD (never cached).
    pub planned: bool,
    /// One sentence for the report: what was asked, why it was not done, what was done.
    pub note: String,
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
    /// The V-HACD parameters the hulls were computed with (those asked for, unless a fallback
    /// changed them).
    pub params: VhacdParams,
    /// Set when the result is not the decomposition asked for.
    pub fallback: Option<Fallback>,
}

impl Decomposition {
    fn from_hulls(
        hulls: Vec<ConvexHull>,
        mesh: &TriangleMesh,
        params: VhacdParams,
        fallback: Option<Fallback>,
    ) -> Self {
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
            params,
            fallback,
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

/// What a V-HACD run is expected to cost ([`estimate_cost`]), from the voxel grid parry will
/// build and the triangles' area in voxels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CostEstimate {
    /// Voxels along each axis of the grid.
    pub grid: [u64; 3],
    /// Voxel-triangle overlap tests of the voxelisation (exact: parry tests every voxel of a
    /// triangle's bounding box).
    pub voxel_tests: u64,
    /// Voxel-triangle intersections (estimated): the entries of the map the exact hulls need.
    pub surface_pairs: u64,
    /// Voxels of the filled set V-HACD splits (estimated; the whole grid for an open mesh
    /// under flood fill, whose inside cannot be told in advance).
    pub voxels: u64,
    /// Peak memory, MB.
    pub memory_mb: f64,
    /// Wall-clock time on one core, s (calibrated to err on the long side).
    pub seconds: f64,
}

// The constants below were fitted to peak memory and run times of V-HACD over meshes from a
// 12-triangle box to a 100,000-triangle sphere and soups of large triangles, at resolutions 32
// to 256 (docs/benchmarks.md). Memory errs on the high side (it guards the budget); time is an
// expected value (how much V-HACD splits depends on the concavity it finds), and the deadline
// guards the rest.

/// Bytes per grid cell while voxelising (a value and an intersection count).
const BYTES_PER_CELL: f64 = 5.0;
/// Bytes per voxel of the filled set, for the set and the copies the splits make.
const BYTES_PER_VOXEL: f64 = 96.0;
/// Bytes per voxel-triangle intersection with exact hulls: the map (a pair while voxelising, an
/// index after) and the clipped polygon each pair adds to its part's point cloud, hulled.
const BYTES_PER_PAIR: f64 = 12.0 + 150.0;
/// Seconds per voxel-triangle overlap test.
const SECONDS_PER_TEST: f64 = 2e-8;
/// Seconds per voxel per cutting plane evaluated, per level of the split tree.
const SECONDS_PER_VOXEL_PLANE: f64 = 5e-9;
/// Seconds per voxel-triangle intersection clipped and hulled for the exact hulls.
const SECONDS_PER_PAIR: f64 = 1.5e-5;

/// Predicts what V-HACD will cost on `mesh` with `params` (see [`CostEstimate`]), in one pass
/// over the triangles and without allocating.
pub fn estimate_cost(mesh: &TriangleMesh, params: &VhacdParams) -> CostEstimate {
    let aabb = mesh.aabb();
    let d = aabb.extents();
    let res = params.resolution.max(2);
    // The grid of parry's `VoxelizedVolume::voxelize`: `resolution` voxels along the longest
    // edge (the first of equal ones), the others in proportion plus two.
    let axis = if d.x >= d.y && d.x >= d.z {
        0
    } else if d.y >= d.x && d.y >= d.z {
        1
    } else {
        2
    };
    let dmax = d[axis];
    let mut grid = [0u64; 3];
    for (i, g) in grid.iter_mut().enumerate() {
        *g = if i == axis || dmax <= 0.0 {
            u64::from(res)
        } else {
            2 + (f64::from(res) * d[i] / dmax) as u64
        };
    }
    let scale = if dmax > 0.0 {
        dmax / (f64::from(res) - 1.0)
    } else {
        1.0
    };
    let origin = aabb.min;
    let cells = grid[0] * grid[1] * grid[2];
    let mut tests = 0u64;
    let mut pairs = 0u64;
    let mut surface = 0.0f64;
    for t in &mesh.triangles {
        let Some(p) = t
            .iter()
            .map(|&i| mesh.vertices.get(i as usize).map(|v| (v - origin) / scale))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let mut lo = [i64::MAX; 3];
        let mut hi = [i64::MIN; 3];
        for v in &p {
            for k in 0..3 {
                let c = (v[k] + 0.5) as i64;
                lo[k] = lo[k].min(c);
                hi[k] = hi[k].max(c);
            }
        }
        let mut box_cells = 1u64;
        for k in 0..3 {
            let a = (lo[k] - 1).max(0);
            let b = (hi[k] + 1).min(grid[k] as i64);
            box_cells = box_cells.saturating_mul((b - a).max(0) as u64);
        }
        tests = tests.saturating_add(box_cells);
        let n = (p[1] - p[0]).cross(&(p[2] - p[0]));
        let area = 0.5 * n.norm();
        let l1 = if area > 0.0 {
            (n.x.abs() + n.y.abs() + n.z.abs()) / n.norm()
        } else {
            0.0
        };
        let perimeter = (p[1] - p[0]).norm() + (p[2] - p[1]).norm() + (p[0] - p[2]).norm();
        let crossed = area * l1;
        surface += crossed;
        pairs = pairs.saturating_add(((crossed + perimeter + 1.0) as u64).min(box_cells));
    }
    let surface_voxels = (surface as u64).min(cells).min(pairs);
    let voxels = match params.fill {
        VoxelFill::SurfaceOnly => surface_voxels,
        VoxelFill::FloodFill | VoxelFill::FloodFillWithCavities => {
            if mesh.is_watertight() {
                let inside = (mesh.signed_volume().abs() / scale.powi(3)) as u64;
                inside.saturating_add(surface_voxels).min(cells)
            } else {
                cells
            }
        }
    };
    // parry's split tree: one more level than the hull count needs (see its `do_compute_acd`),
    // each level evaluating the axis-aligned planes over every voxel, then the refinement.
    let mut depth = 1u32;
    let mut hull_count = 2u32;
    while params.max_convex_hulls > hull_count {
        depth += 1;
        hull_count = hull_count.saturating_mul(2);
    }
    depth += 1;
    let ds = u64::from(params.plane_downsampling.max(1));
    let planes = (grid[0] + grid[1] + grid[2]) / ds + 2 * ds + 1;
    let mesh_bytes = 2.0 * (mesh.vertices.len() as f64 * 24.0 + mesh.triangles.len() as f64 * 12.0);
    let exact_pairs = if params.exact_hulls {
        pairs as f64
    } else {
        0.0
    };
    let bytes = BYTES_PER_CELL * cells as f64
        + BYTES_PER_VOXEL * voxels as f64
        + BYTES_PER_PAIR * exact_pairs
        + mesh_bytes;
    let seconds = SECONDS_PER_TEST * tests as f64
        + SECONDS_PER_VOXEL_PLANE * voxels as f64 * planes as f64 * f64::from(depth)
        + SECONDS_PER_PAIR * exact_pairs;
    CostEstimate {
        grid,
        voxel_tests: tests,
        surface_pairs: pairs,
        voxels,
        memory_mb: bytes / f64::from(1u32 << 20),
        seconds,
    }
}

/// Share of the time budget the first V-HACD run gets; the rest is kept for a coarser one.
const FIRST_RUN_SHARE: f64 = 0.75;

/// How often the caller looks at the deadline and the cancel request while V-HACD runs.
const POLL: Duration = Duration::from_millis(20);

/// Coarsest grid a fallback steps down to.
const MIN_RESOLUTION: u32 = 8;

/// Memory of abandoned V-HACD workers still running, KB: later plans leave it out of their
/// budget, so that abandoned runs and new ones together stay within it.
static ABANDONED_KB: AtomicU64 = AtomicU64::new(0);

/// The memory abandoned V-HACD workers still hold (estimated), MB.
pub fn abandoned_memory_mb() -> f64 {
    ABANDONED_KB.load(Ordering::SeqCst) as f64 / 1024.0
}

/// What will be run: the parameters, and the planned fallback when they are not those asked.
#[derive(Debug, Clone)]
struct Plan {
    params: VhacdParams,
    fallback: Option<Fallback>,
    hull_only: bool,
    memory_mb: f64,
}

/// Why an estimate does not fit (for the fallback note).
fn over_budget(e: &CostEstimate, memory_mb: f64, seconds: f64) -> String {
    if e.memory_mb > memory_mb {
        format!(
            "estimated at {} MB, above the {} MB budget",
            Compact(e.memory_mb.round()),
            Compact(memory_mb.round())
        )
    } else {
        format!(
            "estimated at {} s, above the {} s allowed for it",
            Compact((e.seconds * 10.0).round() / 10.0),
            Compact((seconds * 10.0).round() / 10.0)
        )
    }
}

/// What the run of `params` would be called in a note.
fn describe_run(params: &VhacdParams) -> String {
    format!(
        "V-HACD at resolution {}{}",
        params.resolution,
        if params.exact_hulls {
            " with exact hulls"
        } else {
            ""
        }
    )
}

/// The cheapest change of `params` that fits the budget (module docs).
fn plan(mesh: &TriangleMesh, params: &VhacdParams, budget: &DecompositionBudget) -> Plan {
    let memory = (budget.max_memory_mb - abandoned_memory_mb()).max(0.0);
    let seconds = budget.max_seconds * FIRST_RUN_SHARE;
    let fits = |e: &CostEstimate| e.memory_mb <= memory && e.seconds <= seconds;
    let first = estimate_cost(mesh, params);
    if fits(&first) {
        return Plan {
            params: params.clone(),
            fallback: None,
            hull_only: false,
            memory_mb: first.memory_mb,
        };
    }
    let why = format!(
        "{} was {}",
        describe_run(params),
        over_budget(&first, memory, seconds)
    );
    let mut p = params.clone();
    let mut kind = FallbackKind::CoarserVoxels;
    if p.exact_hulls {
        p.exact_hulls = false;
        kind = FallbackKind::VoxelHulls;
    }
    let mut e = estimate_cost(mesh, &p);
    while !fits(&e) && p.resolution > MIN_RESOLUTION {
        p.resolution = (p.resolution / 2).max(MIN_RESOLUTION);
        kind = FallbackKind::CoarserVoxels;
        e = estimate_cost(mesh, &p);
    }
    if fits(&e) {
        let instead = match kind {
            FallbackKind::VoxelHulls => "hulls from voxel corners instead".to_string(),
            _ => format!(
                "resolution {} with hulls from voxel corners instead",
                p.resolution
            ),
        };
        Plan {
            fallback: Some(Fallback {
                kind,
                planned: true,
                note: format!("{why}: {instead}"),
            }),
            params: p,
            hull_only: false,
            memory_mb: e.memory_mb,
        }
    } else {
        Plan {
            params: params.clone(),
            fallback: Some(Fallback {
                kind: FallbackKind::ConvexHull,
                planned: true,
                note: format!(
                    "{why}, and so was every coarser grid down to resolution {MIN_RESOLUTION}: \
                     one convex hull of the mesh instead"
                ),
            }),
            hull_only: true,
            memory_mb: 0.0,
        }
    }
}

/// Raw hulls as parry returns them.
type RawHulls = Vec<(Vec<ParryVector>, Vec<[u32; 3]>)>;

/// How a bounded V-HACD run ended.
enum Run {
    /// It returned (or panicked: the message).
    Done(Result<RawHulls, String>),
    /// The deadline passed first; the worker was left to finish on its own.
    TimedOut,
    /// The cancel request came first; the worker was left to finish on its own.
    Cancelled,
}

/// Where a V-HACD worker is, for the memory accounting of abandoned ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Worker {
    Running,
    Abandoned,
    Finished,
}

fn vhacd_hulls(params: &VhacdParams, points: &[ParryVector], triangles: &[[u32; 3]]) -> RawHulls {
    let p = params.to_parry();
    let v = VHACD::decompose(&p, points, triangles, params.exact_hulls);
    if params.exact_hulls {
        v.compute_exact_convex_hulls(points, triangles)
    } else {
        v.compute_convex_hulls(params.convex_hull_downsampling)
    }
}

/// Runs V-HACD on a worker thread and waits for it until `deadline` or a cancel request.
fn run_bounded(
    points: &Arc<Vec<ParryVector>>,
    triangles: &Arc<Vec<[u32; 3]>>,
    params: &VhacdParams,
    deadline: Instant,
    cancel: Option<&Progress>,
    memory_mb: f64,
) -> Run {
    let (tx, rx) = mpsc::channel();
    let state = Arc::new(Mutex::new(Worker::Running));
    let memory_kb = (memory_mb * 1024.0).ceil().max(0.0) as u64;
    let (pts, tris, p, st) = (
        Arc::clone(points),
        Arc::clone(triangles),
        params.clone(),
        Arc::clone(&state),
    );
    let spawned = std::thread::Builder::new()
        .name("vhacd".into())
        .spawn(move || {
            let result = quietly(|| vhacd_hulls(&p, &pts, &tris))
                .map_err(|payload| crate::caught_panic::panic_text(&payload));
            drop((pts, tris));
            let _ = tx.send(result);
            if let Ok(mut s) = st.lock() {
                if *s == Worker::Abandoned {
                    ABANDONED_KB.fetch_sub(memory_kb, Ordering::SeqCst);
                }
                *s = Worker::Finished;
            }
        });
    if spawned.is_err() {
        // No thread to be had: run here, unbounded but still contained.
        return Run::Done(
            quietly(|| vhacd_hulls(params, points, triangles))
                .map_err(|payload| crate::caught_panic::panic_text(&payload)),
        );
    }
    let abandon = || {
        if let Ok(mut s) = state.lock() {
            if *s == Worker::Running {
                *s = Worker::Abandoned;
                ABANDONED_KB.fetch_add(memory_kb, Ordering::SeqCst);
            }
        }
    };
    loop {
        match rx.recv_timeout(POLL) {
            Ok(result) => return Run::Done(result),
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Run::Done(Err("the V-HACD worker ended without a result".into()))
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if cancel.is_some_and(Progress::is_cancelled) {
                    abandon();
                    return Run::Cancelled;
                }
                if Instant::now() >= deadline {
                    abandon();
                    return Run::TimedOut;
                }
            }
        }
    }
}

/// Checks what parry would index without checks (a bad index panics deep inside V-HACD).
fn check_input(name: &str, mesh: &TriangleMesh) -> Result<(), DecompositionError> {
    if mesh.triangles.is_empty() || mesh.vertices.is_empty() {
        return Err(DecompositionError::EmptyMesh {
            mesh: name.to_owned(),
        });
    }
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
    Ok(())
}

/// Decomposes `mesh` (labelled `name` in errors) into convex hulls with the default
/// [`DecompositionBudget`], without caching and without a cancel request.
pub fn decompose(
    name: &str,
    mesh: &TriangleMesh,
    params: &VhacdParams,
) -> Result<Decomposition, DecompositionError> {
    decompose_within(name, mesh, params, &DecompositionBudget::default(), None)
}

/// Decomposes `mesh` into convex hulls within `budget`, stopping with
/// [`DecompositionError::Cancelled`] soon after `cancel` is cancelled (module docs).
pub fn decompose_within(
    name: &str,
    mesh: &TriangleMesh,
    params: &VhacdParams,
    budget: &DecompositionBudget,
    cancel: Option<&Progress>,
) -> Result<Decomposition, DecompositionError> {
    params.validate()?;
    budget.validate()?;
    check_input(name, mesh)?;
    let started = Instant::now();
    let plan = plan(mesh, params, budget);
    run_plan(name, mesh, params, plan, budget, cancel, started)
}

/// One convex hull of the whole mesh, as the last fallback.
fn single_hull(
    name: &str,
    mesh: &TriangleMesh,
    params: &VhacdParams,
    fallback: Fallback,
) -> Result<Decomposition, DecompositionError> {
    match ConvexHull::from_points(&mesh.vertices) {
        Ok(h) => Ok(Decomposition::from_hulls(
            vec![h],
            mesh,
            params.clone(),
            Some(fallback),
        )),
        Err(_) => Err(DecompositionError::NoHulls {
            mesh: name.to_owned(),
        }),
    }
}

/// Re-hulls parry's output through our checked constructor: drops flat or empty parts (thin
/// features below the voxel size) instead of handing zero-volume pieces to the physics engine.
fn checked_hulls(raw: RawHulls) -> Vec<ConvexHull> {
    raw.into_iter()
        .filter_map(|(verts, _)| {
            let pts: Vec<Point3<f64>> = verts.iter().map(from_parry).collect();
            ConvexHull::from_points(&pts).ok()
        })
        .collect()
}

fn run_plan(
    name: &str,
    mesh: &TriangleMesh,
    params: &VhacdParams,
    plan: Plan,
    budget: &DecompositionBudget,
    cancel: Option<&Progress>,
    started: Instant,
) -> Result<Decomposition, DecompositionError> {
    let cancelled = || DecompositionError::Cancelled {
        mesh: name.to_owned(),
    };
    if cancel.is_some_and(Progress::is_cancelled) {
        return Err(cancelled());
    }
    if plan.hull_only {
        let fallback = plan.fallback.unwrap_or(Fallback {
            kind: FallbackKind::ConvexHull,
            planned: true,
            note: "one convex hull of the mesh".into(),
        });
        return single_hull(name, mesh, params, fallback);
    }
    let points: Arc<Vec<ParryVector>> = Arc::new(mesh.vertices.iter().map(to_parry).collect());
    let triangles = Arc::new(mesh.triangles.clone());
    let full = Duration::from_secs_f64(budget.max_seconds);
    let end = started + full;
    let first_end = started + full.mul_f64(FIRST_RUN_SHARE);
    let mut attempt = plan.params.clone();
    let mut fallback = plan.fallback.clone();
    let mut memory_mb = plan.memory_mb;
    let mut deadline = first_end;
    let mut retried = false;
    loop {
        let why = match run_bounded(&points, &triangles, &attempt, deadline, cancel, memory_mb) {
            Run::Cancelled => return Err(cancelled()),
            Run::Done(Ok(raw)) => {
                let hulls = checked_hulls(raw);
                if !hulls.is_empty() {
                    return Ok(Decomposition::from_hulls(hulls, mesh, attempt, fallback));
                }
                format!(
                    "{} found no hull with volume (parts thinner than a voxel)",
                    describe_run(&attempt)
                )
            }
            Run::Done(Err(message)) => {
                format!("{} failed internally ({message})", describe_run(&attempt))
            }
            Run::TimedOut => format!(
                "{} ran past {} s",
                describe_run(&attempt),
                Compact(
                    (deadline.saturating_duration_since(started).as_secs_f64() * 100.0).round()
                        / 100.0
                )
            ),
        };
        // One retry on a coarser grid with hulls from voxel corners, in what time is left,
        // when it fits the memory the abandoned run leaves; then one hull.
        let coarser = VhacdParams {
            resolution: (attempt.resolution / 2).max(MIN_RESOLUTION),
            exact_hulls: false,
            ..attempt.clone()
        };
        let available = (budget.max_memory_mb - abandoned_memory_mb()).max(0.0);
        let estimate = estimate_cost(mesh, &coarser);
        let left = end.saturating_duration_since(Instant::now()).as_secs_f64();
        let can_retry = !retried
            && coarser != attempt
            && estimate.memory_mb <= available
            && estimate.seconds <= left;
        if !can_retry {
            return single_hull(
                name,
                mesh,
                params,
                Fallback {
                    kind: FallbackKind::ConvexHull,
                    planned: false,
                    note: format!("{why}: one convex hull of the mesh instead"),
                },
            );
        }
        fallback = Some(Fallback {
            kind: FallbackKind::CoarserVoxels,
            planned: false,
            note: format!(
                "{why}: resolution {} with hulls from voxel corners instead",
                coarser.resolution
            ),
        });
        attempt = coarser;
        memory_mb = estimate.memory_mb;
        deadline = end;
        retried = true;
    }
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
    /// entry is missing or fails its checks, within the default [`DecompositionBudget`].
    pub fn get_or_compute(
        &self,
        name: &str,
        mesh: &TriangleMesh,
        params: &VhacdParams,
    ) -> Result<(Decomposition, CacheOutcome), DecompositionError> {
        self.get_or_compute_within(name, mesh, params, &DecompositionBudget::default(), None)
    }

    /// [`get_or_compute`](Self::get_or_compute) within `budget`, stopping when `cancel` is
    /// cancelled ([`decompose_within`]).
    ///
    /// The entry of `params` is read first, whatever the budget. A planned fallback
    /// ([`Fallback::planned`]) is read from and stored under the key of the parameters it
    /// used, which is exactly what a decomposition with those parameters gives; a fallback
    /// after an overrun or a failure, and a single convex hull, are never stored, so a later
    /// run with more time computes the real decomposition.
    pub fn get_or_compute_within(
        &self,
        name: &str,
        mesh: &TriangleMesh,
        params: &VhacdParams,
        budget: &DecompositionBudget,
        cancel: Option<&Progress>,
    ) -> Result<(Decomposition, CacheOutcome), DecompositionError> {
        params.validate()?;
        budget.validate()?;
        check_input(name, mesh)?;
        let key = Self::key(mesh, params);
        let outcome = match self.read(&key) {
            Ok(hulls) => {
                return Ok((
                    Decomposition::from_hulls(hulls, mesh, params.clone(), None),
                    CacheOutcome::Hit,
                ))
            }
            Err(outcome) => outcome,
        };
        let started = Instant::now();
        let plan = plan(mesh, params, budget);
        self.compute_planned(name, mesh, params, plan, budget, cancel, started, outcome)
    }

    /// The rest of [`get_or_compute_within`](Self::get_or_compute_within) once the entry of
    /// `params` was found missing or invalid (`outcome`) and `plan` made.
    #[allow(clippy::too_many_arguments)]
    fn compute_planned(
        &self,
        name: &str,
        mesh: &TriangleMesh,
        params: &VhacdParams,
        plan: Plan,
        budget: &DecompositionBudget,
        cancel: Option<&Progress>,
        started: Instant,
        outcome: CacheOutcome,
    ) -> Result<(Decomposition, CacheOutcome), DecompositionError> {
        if plan.fallback.is_some() && !plan.hull_only {
            if let Ok(hulls) = self.read(&Self::key(mesh, &plan.params)) {
                return Ok((
                    Decomposition::from_hulls(hulls, mesh, plan.params, plan.fallback),
                    CacheOutcome::Hit,
                ));
            }
        }
        let result = run_plan(name, mesh, params, plan, budget, cancel, started)?;
        let storable = match &result.fallback {
            None => true,
            Some(f) => f.planned && f.kind != FallbackKind::ConvexHull,
        };
        if storable {
            self.store(&Self::key(mesh, &result.params), &result.hulls)?;
        }
        Ok((result, outcome))
    }

    /// The hulls of the entry `key`, or the outcome to report when there is no valid one.
    fn read(&self, key: &str) -> Result<Vec<ConvexHull>, CacheOutcome> {
        let path = self.entry_path(key);
        // A FIFO or a device put where an entry belongs is refused unread (and replaced by
        // the store) rather than waited on.
        match bounded_read::read_regular(&path, MAX_ENTRY_BYTES) {
            Ok(bytes) => Self::parse_entry(&bytes, key).map_err(CacheOutcome::Recomputed),
            Err(ReadError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => {
                Err(CacheOutcome::Miss)
            }
            Err(e @ (ReadError::NotRegular(_) | ReadError::TooLarge { .. })) => Err(
                CacheOutcome::Recomputed(format!("entry {}: {e}", path.display())),
            ),
            Err(e) => Err(CacheOutcome::Recomputed(format!("unreadable entry: {e}"))),
        }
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
            .and_then(|mut f| f.write_all(&bytes).and_then(|()| f.sync_data()))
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
    fn budget_is_validated_and_serde_round_trips() {
        let b = DecompositionBudget::default();
        b.validate().unwrap();
        let text = serde_json::to_string(&b).unwrap();
        assert_eq!(
            serde_json::from_str::<DecompositionBudget>(&text).unwrap(),
            b
        );
        let partial: DecompositionBudget = serde_json::from_str(r#"{"max_seconds": 5}"#).unwrap();
        assert_eq!(partial.max_seconds, 5.0);
        assert_eq!(partial.max_memory_mb, b.max_memory_mb);
        assert!(serde_json::from_str::<DecompositionBudget>(r#"{"max_second": 5}"#).is_err());
        for (bad, field) in [
            (
                DecompositionBudget {
                    max_seconds: 0.0,
                    ..b.clone()
                },
                "max_seconds",
            ),
            (
                DecompositionBudget {
                    max_seconds: f64::NAN,
                    ..b.clone()
                },
                "max_seconds",
            ),
            (
                DecompositionBudget {
                    max_memory_mb: 8.0,
                    ..b.clone()
                },
                "max_memory_mb",
            ),
        ] {
            let e = bad.validate().unwrap_err();
            assert!(
                matches!(e, DecompositionError::InvalidParameter { name, .. } if name == field),
                "{e}"
            );
        }
    }

    #[test]
    fn an_overrun_falls_back_to_one_hull_without_waiting_and_is_not_cached() {
        let dir = tempfile::tempdir().unwrap();
        let cache = DecompositionCache::new(dir.path());
        let mesh = TriangleMesh::random_triangle_soup(150, 0.1, 3);
        let params = VhacdParams::default();
        let budget = DecompositionBudget {
            max_seconds: 0.05,
            ..DecompositionBudget::default()
        };
        // The plan the estimate would make is bypassed: V-HACD is started as asked, as if the
        // estimate had been low, so that only the deadline can stop it.
        let forced = Plan {
            params: params.clone(),
            fallback: None,
            hull_only: false,
            memory_mb: 1.0,
        };
        let t = Instant::now();
        let (d, outcome) = cache
            .compute_planned(
                "soup",
                &mesh,
                &params,
                forced,
                &budget,
                None,
                t,
                CacheOutcome::Miss,
            )
            .unwrap();
        let waited = t.elapsed();
        assert!(waited < Duration::from_secs(2), "waited {waited:?}");
        let f = d.fallback.expect("a fallback");
        assert_eq!(f.kind, FallbackKind::ConvexHull);
        assert!(!f.planned);
        assert!(
            f.note
                .starts_with("V-HACD at resolution 64 with exact hulls ran past 0.04 s"),
            "{}",
            f.note
        );
        assert!(
            f.note.ends_with("one convex hull of the mesh instead"),
            "{}",
            f.note
        );
        assert_eq!(d.hulls.len(), 1);
        assert_eq!(outcome, CacheOutcome::Miss);
        assert!(
            fs::read_dir(dir.path()).map_or(true, |mut d| d.next().is_none()),
            "a fallback after an overrun is never stored"
        );
    }

    #[test]
    fn a_cancel_request_stops_the_wait_at_once() {
        let mesh = TriangleMesh::random_triangle_soup(150, 0.1, 4);
        let progress = Progress::new();
        let canceller = {
            let p = progress.clone();
            std::thread::spawn(move || {
                std::thread::sleep(Duration::from_millis(50));
                p.cancel();
            })
        };
        let t = Instant::now();
        let e = decompose_within(
            "soup",
            &mesh,
            &VhacdParams::default(),
            &DecompositionBudget {
                max_seconds: 3600.0,
                max_memory_mb: 1_048_576.0,
            },
            Some(&progress),
        )
        .unwrap_err();
        let waited = t.elapsed();
        canceller.join().unwrap();
        assert!(matches!(e, DecompositionError::Cancelled { .. }), "{e}");
        assert_eq!(e.to_string(), "soup: decomposition cancelled");
        assert!(waited < Duration::from_secs(1), "waited {waited:?}");
    }

    #[test]
    fn large_triangles_cost_voxels_not_triangle_count() {
        // The exact-hull map grows with the voxels each triangle crosses: 1,000 large triangles
        // cost more than a closed sphere of 60 times as many small ones.
        let soup = TriangleMesh::random_triangle_soup(1000, 0.1, 1);
        let sphere = TriangleMesh::uv_sphere(0.05, 174, 174);
        assert!(sphere.triangles.len() > 60_000);
        let p = VhacdParams::default();
        let (a, b) = (estimate_cost(&soup, &p), estimate_cost(&sphere, &p));
        assert!(a.surface_pairs > 2 * b.surface_pairs, "{a:?} {b:?}");
        assert!(a.memory_mb > 2.0 * b.memory_mb, "{a:?} {b:?}");
        // Without exact hulls the map is not built.
        let voxel = estimate_cost(
            &soup,
            &VhacdParams {
                exact_hulls: false,
                ..p.clone()
            },
        );
        assert!(voxel.memory_mb < a.memory_mb / 4.0, "{voxel:?} {a:?}");
        // The grid is parry's: the longest edge gets the resolution.
        let bar = TriangleMesh::cuboid(nalgebra::Vector3::new(0.2, 0.1, 0.05));
        assert_eq!(estimate_cost(&bar, &p).grid, [64, 34, 18]);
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
