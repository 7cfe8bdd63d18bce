//! Triangle meshes: validation, volume by the divergence theorem, watertightness and
//! procedural generators.

use std::collections::HashMap;
use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use thiserror::Error;

use super::mass::{surface_mass_properties, MassProperties};
use super::shape::Aabb;
use crate::bounded_read::FileKind;
use crate::float_text::Compact;

/// Why a mesh file or an in-memory mesh was rejected.
///
/// Every variant names the source (`file`: the path, or a label such as `<generated bowl>` for
/// meshes built in memory) and, where it means something, the 1-based line of the file or the
/// 0-based triangle index.
#[derive(Debug, Error)]
pub enum MeshError {
    /// The file could not be opened or read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The file's extension is none of `.obj`, `.stl` and `.ply`.
    #[error("{file}: unsupported mesh format (expected .obj, .stl or .ply)")]
    UnsupportedFormat {
        /// The file.
        file: String,
    },
    /// The file is larger than the configured limit.
    #[error("{file}: file is {bytes} bytes, above the limit of {limit} bytes")]
    FileTooLarge {
        /// The file.
        file: String,
        /// Its size.
        bytes: u64,
        /// The limit ([`LoadOptions::max_file_bytes`]).
        limit: u64,
    },
    /// The file or mesh holds no triangles.
    #[error("{file}: mesh has no triangles")]
    Empty {
        /// The file.
        file: String,
    },
    /// The parser rejected the content.
    #[error("{file}{}: {message}", line.map(|l| format!(": line {l}")).unwrap_or_default())]
    Parse {
        /// The file.
        file: String,
        /// 1-based line, where known.
        line: Option<usize>,
        /// What the parser reported.
        message: String,
    },
    /// A binary STL ends before the triangles its header announces.
    #[error("{file}: truncated binary STL: header announces {triangles} triangles ({expected} bytes), file has {actual} bytes")]
    Truncated {
        /// The file.
        file: String,
        /// Triangles announced in the header.
        triangles: u64,
        /// Bytes those triangles need.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// A binary STL has more bytes than the triangles its header announces (a header that
    /// undercounts would hide the rest of the surface).
    #[error("{file}: binary STL header announces {triangles} triangles ({expected} bytes), file has {actual} bytes")]
    SizeMismatch {
        /// The file.
        file: String,
        /// Triangles announced in the header.
        triangles: u64,
        /// Bytes those triangles need.
        expected: u64,
        /// Bytes present.
        actual: u64,
    },
    /// An `.stl` file holds text that is not ASCII STL (which starts with `solid`): often an
    /// OBJ file saved under the wrong extension. Refused rather than guessed at.
    #[error(
        "{file}: {} not STL (an ASCII STL starts with \"solid\"){}",
        if *obj { "Wavefront OBJ text," } else { "text that is" },
        if *obj { "; rename it to .obj" } else { "" }
    )]
    MisnamedText {
        /// The file.
        file: String,
        /// The text has OBJ vertex or face lines.
        obj: bool,
    },
    /// The path names something other than a regular file (a FIFO, a device, a directory),
    /// refused before anything is read: such a file could block or never end.
    #[error("{file}: not a regular file ({kind})")]
    NotRegularFile {
        /// The file.
        file: String,
        /// What it is.
        kind: FileKind,
    },
    /// More vertices than [`LoadOptions::max_vertices`].
    #[error("{file}: more than {limit} vertices")]
    TooManyVertices {
        /// The file.
        file: String,
        /// The limit.
        limit: usize,
    },
    /// More triangles than [`LoadOptions::max_triangles`].
    #[error("{file}: more than {limit} triangles")]
    TooManyTriangles {
        /// The file.
        file: String,
        /// The limit.
        limit: usize,
    },
    /// A vertex coordinate is NaN or infinite (also after scaling).
    #[error("{file}{}{}{}: non-finite vertex coordinate", line.map(|l| format!(": line {l}")).unwrap_or_default(), vertex.map(|v| format!(": vertex {v}")).unwrap_or_default(), triangle.map(|t| format!(": triangle {t}")).unwrap_or_default())]
    NonFiniteVertex {
        /// The file.
        file: String,
        /// 1-based line of the vertex (OBJ, ASCII PLY).
        line: Option<usize>,
        /// 0-based index of the vertex (PLY).
        vertex: Option<usize>,
        /// Triangle using the vertex (STL, in-memory meshes).
        triangle: Option<usize>,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error(
        "{file}: triangle {triangle}: vertex index {index} out of range ({vertices} vertices)"
    )]
    IndexOutOfRange {
        /// The file.
        file: String,
        /// The triangle.
        triangle: usize,
        /// The bad index.
        index: u64,
        /// Number of vertices.
        vertices: usize,
    },
    /// A triangle with repeated vertices or (numerically) zero area.
    #[error("{file}: triangle {triangle} is degenerate (zero area)")]
    DegenerateTriangle {
        /// The file.
        file: String,
        /// The triangle.
        triangle: usize,
    },
    /// An edge shared by more than two triangles, or twice in the same direction.
    #[error("{file}: triangle {triangle}: edge ({a}, {b}) is non-manifold ({reason})")]
    NonManifoldEdge {
        /// The file.
        file: String,
        /// The triangle that broke the rule.
        triangle: usize,
        /// First vertex of the edge.
        a: u32,
        /// Second vertex of the edge.
        b: u32,
        /// Which rule.
        reason: &'static str,
    },
    /// Every vertex lies in one plane: the surface encloses no volume and cannot be simulated
    /// as a solid (a voxel grid finds nothing inside it either).
    #[error(
        "{file}: the surface is flat ({} m thick across {} m): it encloses no volume, so it \
         cannot be simulated as a solid; give the object some thickness",
        Compact(*thickness), Compact(*extent)
    )]
    Flat {
        /// The file.
        file: String,
        /// Distance between the two planes that enclose every vertex, m.
        thickness: f64,
        /// Largest bounding-box edge, m.
        extent: f64,
    },
    /// The surface has boundary edges although a closed surface was required.
    #[error("{file}: mesh is not watertight ({open_edges} edges not shared by exactly two consistently oriented triangles)")]
    NotWatertight {
        /// The file.
        file: String,
        /// Edges used by one triangle, by more than two, or twice in the same direction.
        open_edges: usize,
    },
    /// The mesh is implausibly small or large for a graspable object (often a unit mistake).
    #[error(
        "{file}: largest extent {} m is outside [{}, {}] m (check the unit scale)",
        Compact(*extent), Compact(*min), Compact(*max)
    )]
    AbsurdSize {
        /// The file.
        file: String,
        /// Largest bounding-box edge after scaling, m.
        extent: f64,
        /// Smallest allowed, m.
        min: f64,
        /// Largest allowed, m.
        max: f64,
    },
    /// The unit scale is not a positive finite number.
    #[error("{file}: invalid unit scale {}", Compact(*scale))]
    InvalidScale {
        /// The file.
        file: String,
        /// The scale.
        scale: f64,
    },
    /// A third-party parser panicked; caught so that hostile input never takes the process down.
    #[error("{file}: the {parser} parser failed internally")]
    ParserPanic {
        /// The file.
        file: String,
        /// Which parser.
        parser: &'static str,
    },
}

/// Limits, checks and repairs applied when a mesh is loaded or validated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LoadOptions {
    /// Factor from file units to metres (0.001 for files in millimetres).
    pub unit_scale: f64,
    /// Largest file accepted, bytes.
    pub max_file_bytes: u64,
    /// Largest vertex count accepted.
    pub max_vertices: usize,
    /// Largest triangle count accepted.
    pub max_triangles: usize,
    /// Smallest accepted largest extent after scaling, m.
    pub min_extent: f64,
    /// Largest accepted largest extent after scaling, m.
    pub max_extent: f64,
    /// Reject meshes with boundary edges.
    pub require_watertight: bool,
    /// Drop degenerate triangles instead of rejecting the mesh (real exports often hold a few);
    /// implied by [`repair`](Self::repair).
    pub drop_degenerate: bool,
    /// Repair the mesh on load ([`TriangleMesh::repair`]: weld, drop degenerate and duplicate
    /// triangles, orient consistently and outward, close small holes). Off, a mesh with
    /// degenerate triangles, edges shared by more than two triangles or inconsistent winding
    /// is refused, as [`TriangleMesh::validate`] does.
    pub repair: bool,
    /// Vertices closer than this fraction of the bounding-box diagonal are welded by the
    /// repair, `[0, 1e-3]` (0: only identical positions).
    pub weld_tolerance: f64,
    /// The repair closes a hole whose perimeter is at most this fraction of its part's
    /// bounding-box diagonal, `[0, 1]` (0: no hole is closed). At the default a bottle's open
    /// neck is closed and a cup's rim is not.
    pub max_hole_fraction: f64,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            unit_scale: 1.0,
            max_file_bytes: 256 << 20,
            max_vertices: 2_000_000,
            max_triangles: 4_000_000,
            min_extent: 1e-3,
            max_extent: 2.0,
            require_watertight: false,
            drop_degenerate: false,
            repair: true,
            weld_tolerance: 1e-6,
            max_hole_fraction: 0.5,
        }
    }
}

/// An indexed triangle mesh in metres, triangles counter-clockwise seen from outside.
#[derive(Debug, Clone, PartialEq)]
pub struct TriangleMesh {
    /// Vertex positions (m).
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
}

/// Edge statistics of a mesh, from [`TriangleMesh::topology`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Topology {
    /// Edges used by exactly one triangle.
    pub boundary_edges: usize,
    /// Edges used by more than two triangles or twice in the same direction.
    pub non_manifold_edges: usize,
    /// Interior edges whose two triangles traverse them in the same direction (inconsistent
    /// orientation).
    pub misoriented_edges: usize,
}

impl Topology {
    /// Closed, manifold and consistently oriented: the divergence theorem applies.
    pub fn is_watertight(&self) -> bool {
        self.boundary_edges == 0 && self.non_manifold_edges == 0 && self.misoriented_edges == 0
    }
}

impl TriangleMesh {
    /// A mesh from raw parts, validated with the default [`LoadOptions`] under the label
    /// `name`.
    pub fn new(
        name: &str,
        vertices: Vec<Point3<f64>>,
        triangles: Vec<[u32; 3]>,
    ) -> Result<Self, MeshError> {
        let mut mesh = Self {
            vertices,
            triangles,
        };
        mesh.validate(name, &LoadOptions::default())?;
        Ok(mesh)
    }

    /// Checks a mesh against `options`, in place (it may drop degenerate triangles when
    /// [`LoadOptions::drop_degenerate`] is set), without repairing it: degenerate triangles,
    /// edges shared by more than two triangles and inconsistent winding are refused. Scaling
    /// is not applied here.
    pub fn validate(&mut self, name: &str, options: &LoadOptions) -> Result<(), MeshError> {
        let file = || name.to_owned();
        self.check_basic(name, options)?;
        let mut kept = Vec::with_capacity(self.triangles.len());
        for (ti, t) in self.triangles.iter().enumerate() {
            if self.is_degenerate(t) {
                if options.drop_degenerate {
                    continue;
                }
                return Err(MeshError::DegenerateTriangle {
                    file: file(),
                    triangle: ti,
                });
            }
            kept.push(*t);
        }
        if kept.is_empty() {
            return Err(MeshError::Empty { file: file() });
        }
        self.triangles = kept;
        self.check_manifold(name)?;
        self.check_watertight(name, options)
    }

    /// The checks no repair can mend: triangles present, counts within the caps, indices in
    /// range, finite coordinates and a plausible size.
    pub fn check_basic(&self, name: &str, options: &LoadOptions) -> Result<(), MeshError> {
        let file = || name.to_owned();
        if self.triangles.is_empty() {
            return Err(MeshError::Empty { file: file() });
        }
        if self.vertices.len() > options.max_vertices {
            return Err(MeshError::TooManyVertices {
                file: file(),
                limit: options.max_vertices,
            });
        }
        if self.triangles.len() > options.max_triangles {
            return Err(MeshError::TooManyTriangles {
                file: file(),
                limit: options.max_triangles,
            });
        }
        for (ti, t) in self.triangles.iter().enumerate() {
            for &i in t {
                let Some(p) = self.vertices.get(i as usize) else {
                    return Err(MeshError::IndexOutOfRange {
                        file: file(),
                        triangle: ti,
                        index: u64::from(i),
                        vertices: self.vertices.len(),
                    });
                };
                if !p.coords.iter().all(|v| v.is_finite()) {
                    return Err(MeshError::NonFiniteVertex {
                        file: file(),
                        line: None,
                        vertex: None,
                        triangle: Some(ti),
                    });
                }
            }
        }
        let extent = self.aabb().extents().max();
        if !(extent >= options.min_extent && extent <= options.max_extent) {
            return Err(MeshError::AbsurdSize {
                file: file(),
                extent,
                min: options.min_extent,
                max: options.max_extent,
            });
        }
        Ok(())
    }

    /// [`MeshError::NotWatertight`] when `options` require a closed surface and this is not one.
    pub fn check_watertight(&self, name: &str, options: &LoadOptions) -> Result<(), MeshError> {
        if options.require_watertight {
            let topo = self.topology();
            if !topo.is_watertight() {
                return Err(MeshError::NotWatertight {
                    file: name.to_owned(),
                    open_edges: topo.boundary_edges
                        + topo.misoriented_edges
                        + topo.non_manifold_edges,
                });
            }
        }
        Ok(())
    }

    pub(super) fn is_degenerate(&self, t: &[u32; 3]) -> bool {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            return true;
        }
        let [a, b, c] = t.map(|i| self.vertices[i as usize]);
        let (ab, ac, bc) = (b - a, c - a, c - b);
        let longest2 = ab
            .norm_squared()
            .max(ac.norm_squared())
            .max(bc.norm_squared());
        // Twice the area against the longest edge squared: scale-free, so millimetre and metre
        // meshes are judged alike; 1e-12 only catches truly collinear (or coincident) points.
        ab.cross(&ac).norm() <= 1e-12 * longest2
    }

    fn check_manifold(&self, name: &str) -> Result<(), MeshError> {
        // Directed edge -> triangle; a directed edge used twice means either a non-manifold fan
        // or flipped neighbours, both of which break the divergence theorem.
        let mut directed: HashMap<(u32, u32), usize> =
            HashMap::with_capacity(self.triangles.len() * 3);
        let mut undirected: HashMap<(u32, u32), u8> =
            HashMap::with_capacity(self.triangles.len() * 3);
        for (ti, t) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let key = (a.min(b), a.max(b));
                let uses = undirected.entry(key).or_insert(0);
                *uses += 1;
                if *uses > 2 {
                    return Err(MeshError::NonManifoldEdge {
                        file: name.to_owned(),
                        triangle: ti,
                        a,
                        b,
                        reason: "shared by more than two triangles",
                    });
                }
                if directed.insert((a, b), ti).is_some() {
                    return Err(MeshError::NonManifoldEdge {
                        file: name.to_owned(),
                        triangle: ti,
                        a,
                        b,
                        reason: "traversed twice in the same direction (inconsistent orientation)",
                    });
                }
            }
        }
        Ok(())
    }

    /// Edge statistics: boundary, non-manifold and misoriented edges.
    pub fn topology(&self) -> Topology {
        let mut edges: HashMap<(u32, u32), (u32, u32)> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let e = edges.entry((a.min(b), a.max(b))).or_insert((0, 0));
                if a < b {
                    e.0 += 1;
                } else {
                    e.1 += 1;
                }
            }
        }
        let mut topo = Topology {
            boundary_edges: 0,
            non_manifold_edges: 0,
            misoriented_edges: 0,
        };
        for &(fwd, back) in edges.values() {
            match (fwd, back) {
                (1, 0) | (0, 1) => topo.boundary_edges += 1,
                (1, 1) => {}
                (2, 0) | (0, 2) => topo.misoriented_edges += 1,
                _ => topo.non_manifold_edges += 1,
            }
        }
        topo
    }

    /// Closed, manifold and consistently oriented.
    pub fn is_watertight(&self) -> bool {
        self.topology().is_watertight()
    }

    /// Signed enclosed volume by the divergence theorem (m^3): positive for outward-oriented
    /// closed meshes, negative for inside-out ones, meaningless for open ones.
    pub fn signed_volume(&self) -> f64 {
        let o = self
            .vertices
            .first()
            .copied()
            .unwrap_or_else(Point3::origin);
        // Triangles with missing vertices (unvalidated meshes) are skipped, not a panic.
        self.triangles
            .iter()
            .filter_map(|t| {
                let v = |k: usize| self.vertices.get(t[k] as usize).map(|p| p - o);
                Some(v(0)?.dot(&v(1)?.cross(&v(2)?)))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Flips every triangle when the signed volume is negative (inside-out export).
    pub fn orient_outward(&mut self) {
        if self.signed_volume() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
    }

    /// Unit-density mass properties of the enclosed solid (closed, outward meshes).
    pub fn unit_mass_properties(&self) -> MassProperties {
        surface_mass_properties(&self.vertices, &self.triangles)
    }

    /// Bounding box.
    pub fn aabb(&self) -> Aabb {
        Aabb::from_points(&self.vertices)
    }

    /// Multiplies every coordinate by `factor`.
    pub fn scale(&mut self, factor: f64) {
        for v in &mut self.vertices {
            v.coords *= factor;
        }
    }

    /// Moves every vertex by `offset`.
    pub fn translate(&mut self, offset: Vector3<f64>) {
        for v in &mut self.vertices {
            v.coords += offset;
        }
    }

    /// SHA-256 of the exact vertex bits and indices: equal digests mean identical meshes.
    pub fn content_digest(&self) -> [u8; 32] {
        let mut h = Sha256::new();
        h.update((self.vertices.len() as u64).to_le_bytes());
        for v in &self.vertices {
            for c in v.coords.iter() {
                h.update(c.to_bits().to_le_bytes());
            }
        }
        h.update((self.triangles.len() as u64).to_le_bytes());
        for t in &self.triangles {
            for i in t {
                h.update(i.to_le_bytes());
            }
        }
        h.finalize().into()
    }

    /// A closed box mesh (12 triangles) centred on the origin, full edge lengths in m.
    pub fn cuboid(size: Vector3<f64>) -> Self {
        let h = size / 2.0;
        let vertices = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                )
            })
            .collect();
        let triangles = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        Self {
            vertices,
            triangles,
        }
    }

    /// A closed surface of revolution about the z axis.
    ///
    /// `profile` is a closed polygon of `(radius, z)` points, listed so that the solid lies on
    /// the left when walking it in the (r, z) half-plane with r to the right and z up
    /// (counter-clockwise), typically starting and ending on the axis. Points with radius 0
    /// become single pole vertices, so the result is watertight. `segments` (>= 3) sets the
    /// angular resolution.
    pub fn revolve(profile: &[(f64, f64)], segments: usize) -> Self {
        let segments = segments.max(3);
        // Radii within round-off of zero (sin(pi) is 1.2e-16, not 0) are poles too, or they
        // would become rings of coincident vertices and degenerate triangles.
        let r_max = profile.iter().fold(0.0f64, |m, p| m.max(p.0));
        let pole = |r: f64| r <= 1e-12 * r_max;
        let mut vertices = Vec::new();
        // Ring of vertex indices per profile point (all equal for a pole).
        let mut rings: Vec<Vec<u32>> = Vec::with_capacity(profile.len());
        for &(r, z) in profile {
            if pole(r) {
                let i = vertices.len() as u32;
                vertices.push(Point3::new(0.0, 0.0, z));
                rings.push(vec![i; segments]);
            } else {
                let start = vertices.len() as u32;
                for s in 0..segments {
                    let a = 2.0 * PI * s as f64 / segments as f64;
                    vertices.push(Point3::new(r * a.cos(), r * a.sin(), z));
                }
                rings.push((0..segments as u32).map(|s| start + s).collect());
            }
        }
        let mut triangles = Vec::new();
        let n = profile.len();
        for k in 0..n {
            let (p, q) = (k, (k + 1) % n);
            let both_poles = pole(profile[p].0) && pole(profile[q].0);
            if both_poles {
                continue;
            }
            for s in 0..segments {
                let s1 = (s + 1) % segments;
                let (a, b) = (rings[p][s], rings[p][s1]);
                let (c, d) = (rings[q][s], rings[q][s1]);
                // Quad a-b (ring p) and c-d (ring q); with the profile counter-clockwise in
                // (r, z) and the angle increasing counter-clockwise about z, (a, b, c) and
                // (b, d, c) face outwards. Pole rings collapse one of the two.
                if a != b {
                    triangles.push([a, b, c]);
                }
                if c != d {
                    triangles.push([b, d, c]);
                }
            }
        }
        let mut mesh = Self {
            vertices,
            triangles,
        };
        mesh.orient_outward();
        mesh
    }

    /// `triangles` triangles with random corners in a cube of edge `size` (m), none sharing a
    /// vertex, from `seed`: the worst input for V-HACD's exact hulls (each large triangle
    /// crosses many voxels), for tests and benchmarks of the decomposition budget.
    pub fn random_triangle_soup(triangles: usize, size: f64, seed: u64) -> Self {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let vertices = (0..3 * triangles)
            .map(|_| {
                Point3::new(
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                    rng.random::<f64>(),
                ) * size
            })
            .collect();
        let triangles = (0..triangles as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        Self {
            vertices,
            triangles,
        }
    }

    /// A UV sphere of `radius` centred on the origin (closed, for tests and examples).
    pub fn uv_sphere(radius: f64, segments: usize, rings: usize) -> Self {
        let rings = rings.max(2);
        let profile: Vec<(f64, f64)> = (0..=rings)
            .map(|i| {
                let polar = PI * i as f64 / rings as f64;
                // From the south pole up the outer side: counter-clockwise in (r, z).
                let r = if i == 0 || i == rings {
                    0.0
                } else {
                    radius * polar.sin()
                };
                (r, -radius * polar.cos())
            })
            .collect();
        Self::revolve(&profile, segments)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_mesh_volume_and_inertia_are_exact() {
        let m = TriangleMesh::cuboid(Vector3::new(0.1, 0.2, 0.3));
        assert!(m.is_watertight());
        assert!((m.signed_volume() - 0.006).abs() < 1e-17);
        let mp = m.unit_mass_properties();
        assert!((mp.inertia[(0, 0)] - 0.006 * 0.13 / 12.0).abs() < 1e-17);
    }

    #[test]
    fn flipped_mesh_has_negative_volume_and_is_reoriented() {
        let mut m = TriangleMesh::cuboid(Vector3::new(0.1, 0.1, 0.1));
        for t in &mut m.triangles {
            t.swap(0, 1);
        }
        assert!(m.signed_volume() < 0.0);
        m.orient_outward();
        assert!((m.signed_volume() - 1e-3).abs() < 1e-17);
    }

    #[test]
    fn revolved_cylinder_is_closed_and_near_analytic() {
        let profile = [(0.0, 0.0), (0.05, 0.0), (0.05, 0.1), (0.0, 0.1)];
        let m = TriangleMesh::revolve(&profile, 256);
        assert!(m.is_watertight(), "{:?}", m.topology());
        // The inscribed 256-gon has area n/2 r^2 sin(2 pi / n).
        let n = 256.0;
        let exact = n / 2.0 * 0.0025 * (2.0 * PI / n).sin() * 0.1;
        assert!((m.signed_volume() - exact).abs() < 1e-15);
    }

    #[test]
    fn validation_catches_bad_indices_nan_and_fans() {
        let mut m = TriangleMesh::cuboid(Vector3::new(0.1, 0.1, 0.1));
        m.triangles[3][1] = 99;
        let e = m
            .clone()
            .validate("t", &LoadOptions::default())
            .unwrap_err();
        assert!(
            matches!(
                e,
                MeshError::IndexOutOfRange {
                    triangle: 3,
                    index: 99,
                    ..
                }
            ),
            "{e}"
        );

        let mut m = TriangleMesh::cuboid(Vector3::new(0.1, 0.1, 0.1));
        m.vertices[5].y = f64::INFINITY;
        let e = m.validate("t", &LoadOptions::default()).unwrap_err();
        assert!(matches!(e, MeshError::NonFiniteVertex { .. }), "{e}");

        let mut m = TriangleMesh::cuboid(Vector3::new(0.1, 0.1, 0.1));
        let extra = m.triangles[0];
        m.triangles.push([extra[0], extra[2], extra[1]]);
        m.triangles.push(extra);
        let e = m.validate("t", &LoadOptions::default()).unwrap_err();
        assert!(matches!(e, MeshError::NonManifoldEdge { .. }), "{e}");
    }
}
