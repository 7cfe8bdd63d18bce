//! Repair of meshes as real exports come: scans, CAD and game assets routinely hold
//! duplicated vertices, zero-area and repeated triangles, faces wound the wrong way, small
//! holes and several disconnected parts. [`TriangleMesh::repair`] fixes what can be fixed
//! without guessing and counts every change in a [`RepairReport`]:
//!
//! 1. vertices closer than a tolerance relative to the mesh size are welded, and vertices no
//!    triangle uses are dropped;
//! 2. zero-area triangles and repeats of a triangle (same three corners) are dropped;
//! 3. the mesh is split into parts connected across manifold edges (edges with exactly two
//!    triangles), and each part's triangles are flipped, breadth first, until neighbours
//!    traverse their shared edge in opposite directions; edges shared by more than two
//!    triangles separate parts instead of joining them, so two solids touching along an edge
//!    stay two closed solids;
//! 4. boundary loops (holes) are counted, and a loop whose perimeter is small against its part
//!    is closed by a fan of triangles;
//! 5. every closed part is turned outward by its signed volume, unless it lies inside another
//!    closed part (a cavity), which is turned inward.
//!
//! A mesh that needs none of this comes out bit for bit as it went in, so that content
//! digests and decomposition cache keys of clean meshes do not change. A surface without
//! volume (every vertex in one plane) is refused: nothing can be voxelised from it.

use std::collections::{HashMap, HashSet, VecDeque};

use nalgebra::{Matrix3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use super::mesh::{LoadOptions, MeshError, TriangleMesh};

/// What [`TriangleMesh::repair`] changed, and the state of the mesh afterwards.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct RepairReport {
    /// Whether the repairs ran (`false`: the mesh was only checked, as [`LoadOptions::repair`]
    /// was off; the counts of changes are then zero and the rest describes the mesh as read).
    pub repaired: bool,
    /// Vertices merged into a nearby one (within [`LoadOptions::weld_tolerance`]).
    pub welded_vertices: usize,
    /// Vertices no triangle used, dropped.
    pub unused_vertices: usize,
    /// Zero-area triangles dropped (repeated corners, or collinear ones).
    pub dropped_degenerate: usize,
    /// Triangles dropped because another one has the same three corners.
    pub dropped_duplicate: usize,
    /// Triangles whose winding was reversed (to agree with their neighbours, or to face out).
    pub flipped: usize,
    /// Edges whose two triangles could not be made to agree (a one-sided, Moebius-like part).
    pub orientation_conflicts: usize,
    /// Boundary loops (holes) found.
    pub holes: usize,
    /// Holes closed by a fan of triangles.
    pub filled_holes: usize,
    /// Triangles added to close holes.
    pub added_triangles: usize,
    /// Edges used by exactly one triangle, after repair.
    pub boundary_edges: usize,
    /// Edges shared by more than two triangles, after repair (kept: the parts they separate
    /// are repaired each on its own).
    pub non_manifold_edges: usize,
    /// Parts connected across manifold edges.
    pub parts: usize,
    /// Parts that are closed surfaces (they enclose a volume).
    pub closed_parts: usize,
    /// After repair: closed, manifold and consistently oriented as a whole.
    pub watertight: bool,
}

impl RepairReport {
    /// Whether the repairs changed nothing.
    pub fn is_unchanged(&self) -> bool {
        self.welded_vertices == 0
            && self.unused_vertices == 0
            && self.dropped_degenerate == 0
            && self.dropped_duplicate == 0
            && self.flipped == 0
            && self.added_triangles == 0
    }

    /// The repairs and defects as short phrases ("welded 312 vertices", "flipped 57
    /// triangles", "2 holes, 1 filled"); empty for a clean mesh.
    pub fn describe(&self) -> Vec<String> {
        fn count(n: usize, one: &str, many: &str) -> String {
            format!("{n} {}", if n == 1 { one } else { many })
        }
        let mut out = Vec::new();
        if self.welded_vertices > 0 {
            out.push(format!(
                "welded {}",
                count(self.welded_vertices, "vertex", "vertices")
            ));
        }
        if self.unused_vertices > 0 {
            out.push(format!(
                "dropped {}",
                count(self.unused_vertices, "unused vertex", "unused vertices")
            ));
        }
        if self.dropped_degenerate > 0 {
            out.push(format!(
                "dropped {}",
                count(
                    self.dropped_degenerate,
                    "degenerate triangle",
                    "degenerate triangles"
                )
            ));
        }
        if self.dropped_duplicate > 0 {
            out.push(format!(
                "dropped {}",
                count(
                    self.dropped_duplicate,
                    "duplicate triangle",
                    "duplicate triangles"
                )
            ));
        }
        if self.flipped > 0 {
            out.push(format!(
                "flipped {}",
                count(self.flipped, "triangle", "triangles")
            ));
        }
        if self.holes > 0 {
            let mut s = count(self.holes, "hole", "holes");
            if self.filled_holes > 0 {
                s.push_str(&format!(", {} filled", self.filled_holes));
            }
            out.push(s);
        }
        if self.orientation_conflicts > 0 {
            out.push(count(
                self.orientation_conflicts,
                "edge that cannot be oriented (one-sided surface)",
                "edges that cannot be oriented (one-sided surface)",
            ));
        }
        if self.non_manifold_edges > 0 {
            out.push(count(
                self.non_manifold_edges,
                "edge shared by more than two triangles",
                "edges shared by more than two triangles",
            ));
        }
        if self.parts > 1 {
            out.push(format!(
                "{} ({} closed)",
                count(self.parts, "part", "parts"),
                self.closed_parts
            ));
        }
        out
    }
}

/// Thinnest surface accepted, against its largest extent: below this every vertex lies in one
/// plane up to the rounding of f32 exports, and no voxel grid finds a volume in it.
const FLAT_RATIO: f64 = 1e-5;

/// Longest boundary loop closed (in edges): a small hole has few edges, and the fan that
/// closes it costs one triangle per edge.
const MAX_HOLE_EDGES: usize = 1024;

/// Largest amount of winding-number work spent on finding cavities (triangle evaluations): a
/// mesh with thousands of closed parts nested in each other's bounding boxes is not worth more.
const MAX_NESTING_WORK: u64 = 20_000_000;

impl TriangleMesh {
    /// Repairs the mesh in place as the module docs describe, labelled `name` in errors, with
    /// the tolerances of `options`. The mesh must have passed the basic checks (triangles,
    /// indices in range, finite coordinates).
    pub fn repair(&mut self, name: &str, options: &LoadOptions) -> Result<RepairReport, MeshError> {
        let mut report = RepairReport {
            repaired: true,
            ..RepairReport::default()
        };
        let diagonal = self.aabb().extents().norm();
        let tolerance = options.weld_tolerance.max(0.0) * diagonal;

        // 1. Weld and drop, then compact the vertices (only when something changed, so that a
        // clean mesh keeps its exact vertex list).
        let (remap, welded) = weld(&self.vertices, tolerance);
        report.welded_vertices = welded;
        let mut kept = Vec::with_capacity(self.triangles.len());
        let mut seen: HashSet<[u32; 3]> = HashSet::with_capacity(self.triangles.len());
        for t in &self.triangles {
            let t = t.map(|i| remap[i as usize]);
            if self.is_degenerate(&t) {
                report.dropped_degenerate += 1;
                continue;
            }
            let mut key = t;
            key.sort_unstable();
            if !seen.insert(key) {
                report.dropped_duplicate += 1;
                continue;
            }
            kept.push(t);
        }
        drop(seen);
        if kept.is_empty() {
            return Err(MeshError::Empty {
                file: name.to_owned(),
            });
        }
        self.triangles = kept;
        let used = compact(self);
        report.unused_vertices = used.saturating_sub(welded);

        // 2. Orientation within parts.
        let mut reversed = vec![false; self.triangles.len()];
        let analysis = orient(&self.triangles);
        for (t, &f) in analysis.flip.iter().enumerate() {
            if f {
                self.triangles[t].swap(1, 2);
                reversed[t] = !reversed[t];
            }
        }

        // 3. Holes.
        let shape = survey(&self.triangles, &analysis.part, analysis.parts);
        let loops = boundary_loops(&shape.boundary);
        report.holes = loops.len();
        if options.max_hole_fraction > 0.0 {
            let part_diagonals = part_diagonals(self, &analysis.part, analysis.parts);
            for hole in &loops {
                let Some(first) = hole.first() else { continue };
                let limit = options.max_hole_fraction * part_diagonals[first.part as usize];
                if hole.len() < 3 || hole.len() > MAX_HOLE_EDGES || !hole_closed(hole) {
                    continue;
                }
                let perimeter: f64 = hole
                    .iter()
                    .map(|e| (self.vertices[e.b as usize] - self.vertices[e.a as usize]).norm())
                    .sum();
                if perimeter <= limit {
                    let added = fill_hole(self, hole);
                    if added > 0 {
                        report.filled_holes += 1;
                        report.added_triangles += added;
                    }
                }
            }
        }

        // 4. Parts again (fills join the parts they close), then outward per closed part.
        let analysis = if report.added_triangles > 0 {
            let again = orient(&self.triangles);
            reversed.resize(self.triangles.len(), false);
            for (t, &f) in again.flip.iter().enumerate() {
                if f {
                    self.triangles[t].swap(1, 2);
                    reversed[t] = !reversed[t];
                }
            }
            again
        } else {
            analysis
        };
        let shape = survey(&self.triangles, &analysis.part, analysis.parts);
        report.orientation_conflicts = analysis.conflicts;
        for part in outward_flips(self, &analysis.part, analysis.parts, &shape.closed) {
            for (t, &p) in analysis.part.iter().enumerate() {
                if p == part {
                    self.triangles[t].swap(1, 2);
                    reversed[t] = !reversed[t];
                }
            }
        }
        // Added triangles were never the input's, so they do not count as flipped.
        let original = self.triangles.len() - report.added_triangles;
        report.flipped = reversed[..original].iter().filter(|&&r| r).count();

        let shape = survey(&self.triangles, &analysis.part, analysis.parts);
        report.boundary_edges = shape.boundary.len();
        report.non_manifold_edges = shape.non_manifold;
        report.parts = analysis.parts;
        report.closed_parts = shape.closed.iter().filter(|&&c| c).count();
        report.watertight = self.topology().is_watertight();
        check_volume(self, name)?;
        Ok(report)
    }

    /// The report of a mesh that is only checked, not repaired ([`LoadOptions::repair`] off).
    pub fn inspect(&self) -> RepairReport {
        let analysis = orient(&self.triangles);
        // Inspection must not change the mesh: survey it as it is, so that misoriented
        // neighbours show as open parts.
        let unflipped = vec![false; self.triangles.len()];
        let shape = survey_oriented(&self.triangles, &analysis.part, analysis.parts, &unflipped);
        RepairReport {
            repaired: false,
            holes: boundary_loops(&shape.boundary).len(),
            boundary_edges: shape.boundary.len(),
            non_manifold_edges: shape.non_manifold,
            parts: analysis.parts,
            closed_parts: shape.closed.iter().filter(|&&c| c).count(),
            watertight: self.topology().is_watertight(),
            ..RepairReport::default()
        }
    }
}

/// Maps every vertex to the first earlier vertex within `tolerance` (itself when there is
/// none), and counts the merged ones. A tolerance of 0 merges only identical positions.
fn weld(vertices: &[Point3<f64>], tolerance: f64) -> (Vec<u32>, usize) {
    let mut remap: Vec<u32> = (0..vertices.len() as u32).collect();
    let mut welded = 0;
    if tolerance > 0.0 && tolerance.is_finite() {
        let cell = |p: &Point3<f64>| p.coords.map(|c| (c / tolerance).floor() as i64);
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::with_capacity(vertices.len());
        let t2 = tolerance * tolerance;
        for (i, p) in vertices.iter().enumerate() {
            let c = cell(p);
            let mut best: Option<u32> = None;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let key = [c.x + dx, c.y + dy, c.z + dz];
                        let Some(list) = grid.get(&key) else { continue };
                        // Representatives are stored in index order: the first match in a
                        // cell is its earliest.
                        if let Some(&j) = list
                            .iter()
                            .find(|&&j| (vertices[j as usize] - p).norm_squared() <= t2)
                        {
                            best = Some(best.map_or(j, |b| b.min(j)));
                        }
                    }
                }
            }
            match best {
                Some(j) => {
                    remap[i] = j;
                    welded += 1;
                }
                None => grid.entry([c.x, c.y, c.z]).or_default().push(i as u32),
            }
        }
    } else {
        let mut first: HashMap<[u64; 3], u32> = HashMap::with_capacity(vertices.len());
        for (i, p) in vertices.iter().enumerate() {
            // -0 and +0 are one position.
            let key = [p.x, p.y, p.z].map(|c| (c + 0.0).to_bits());
            let j = *first.entry(key).or_insert(i as u32);
            if j != i as u32 {
                remap[i] = j;
                welded += 1;
            }
        }
    }
    (remap, welded)
}

/// Drops the vertices no triangle uses (keeping the order of the others) and returns how many
/// were dropped; the vertex list is left untouched when every vertex is used.
fn compact(mesh: &mut TriangleMesh) -> usize {
    let mut used = vec![false; mesh.vertices.len()];
    for t in &mesh.triangles {
        for &i in t {
            used[i as usize] = true;
        }
    }
    let unused = used.iter().filter(|&&u| !u).count();
    if unused == 0 {
        return 0;
    }
    let mut new_index = vec![u32::MAX; mesh.vertices.len()];
    let mut vertices = Vec::with_capacity(mesh.vertices.len() - unused);
    for (i, p) in mesh.vertices.iter().enumerate() {
        if used[i] {
            new_index[i] = vertices.len() as u32;
            vertices.push(*p);
        }
    }
    mesh.vertices = vertices;
    for t in &mut mesh.triangles {
        *t = t.map(|i| new_index[i as usize]);
    }
    unused
}

/// One use of an edge: the triangle, the corner the edge starts at, and whether the triangle
/// traverses it from the lower to the higher vertex index.
#[derive(Clone, Copy)]
struct EdgeUse {
    key: u64,
    triangle: u32,
    forward: bool,
}

/// Every edge use, sorted so that the uses of one edge are adjacent.
fn edge_uses(triangles: &[[u32; 3]]) -> Vec<EdgeUse> {
    let mut uses = Vec::with_capacity(triangles.len() * 3);
    for (ti, t) in triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            uses.push(EdgeUse {
                key: (u64::from(lo) << 32) | u64::from(hi),
                triangle: ti as u32,
                forward: a < b,
            });
        }
    }
    uses.sort_unstable_by_key(|u| (u.key, u.triangle));
    uses
}

/// Runs of uses of the same edge.
fn groups(uses: &[EdgeUse]) -> impl Iterator<Item = &[EdgeUse]> {
    uses.chunk_by(|a, b| a.key == b.key)
}

/// Parts and the flips that make each part consistently oriented.
struct Orientation {
    /// Part of each triangle.
    part: Vec<u32>,
    /// Number of parts.
    parts: usize,
    /// Triangles to flip.
    flip: Vec<bool>,
    /// Manifold edges whose triangles disagree after the flips.
    conflicts: usize,
}

/// Splits the triangles into parts across manifold edges and orients each part breadth first
/// from its first triangle; a part where that flips more than half of the triangles is
/// flipped back as a whole (the same consistency, fewer changes to the input).
fn orient(triangles: &[[u32; 3]]) -> Orientation {
    let n = triangles.len();
    let uses = edge_uses(triangles);
    // Neighbour across each manifold edge (at most one per edge, so three per triangle), and
    // whether both traverse the edge the same way.
    const NONE: (u32, bool) = (u32::MAX, false);
    let mut neighbours: Vec<[(u32, bool); 3]> = vec![[NONE; 3]; n];
    let mut link = |t: u32, u: u32, same: bool| {
        if let Some(slot) = neighbours[t as usize].iter_mut().find(|s| s.0 == u32::MAX) {
            *slot = (u, same);
        }
    };
    for g in groups(&uses) {
        if let [a, b] = g {
            if a.triangle != b.triangle {
                let same = a.forward == b.forward;
                link(a.triangle, b.triangle, same);
                link(b.triangle, a.triangle, same);
            }
        }
    }
    drop(uses);
    let mut part = vec![u32::MAX; n];
    let mut flip = vec![false; n];
    let mut parts = 0u32;
    let mut conflicts2 = 0usize;
    let mut queue = VecDeque::new();
    let mut members = Vec::new();
    for seed in 0..n {
        if part[seed] != u32::MAX {
            continue;
        }
        members.clear();
        part[seed] = parts;
        queue.push_back(seed);
        while let Some(t) = queue.pop_front() {
            members.push(t);
            for &(u, same) in neighbours[t].iter().filter(|s| s.0 != u32::MAX) {
                let u = u as usize;
                let want = flip[t] ^ same;
                if part[u] == u32::MAX {
                    part[u] = parts;
                    flip[u] = want;
                    queue.push_back(u);
                } else if flip[u] != want {
                    conflicts2 += 1;
                }
            }
        }
        let flipped = members.iter().filter(|&&t| flip[t]).count();
        if 2 * flipped > members.len() {
            for &t in &members {
                flip[t] = !flip[t];
            }
        }
        parts += 1;
    }
    Orientation {
        part,
        parts: parts as usize,
        flip,
        // Each disagreeing edge is seen from both of its triangles.
        conflicts: conflicts2 / 2,
    }
}

/// A boundary edge as its triangle traverses it, and the triangle's part.
#[derive(Clone, Copy, Debug)]
struct HalfEdge {
    a: u32,
    b: u32,
    part: u32,
}

/// Which parts are closed, the boundary edges and the count of non-manifold edges.
struct Shape {
    closed: Vec<bool>,
    boundary: Vec<HalfEdge>,
    non_manifold: usize,
}

/// [`Shape`] of triangles that are already oriented as they should be.
fn survey(triangles: &[[u32; 3]], part: &[u32], parts: usize) -> Shape {
    let none = vec![false; triangles.len()];
    survey_oriented(triangles, part, parts, &none)
}

/// [`Shape`] of the triangles as if those marked in `flip` were reversed.
///
/// A part is closed when every edge it uses is used by exactly two of its triangles, in
/// opposite directions; its other edges make it open. Edges with more than two triangles are
/// judged per part, so a part that meets others along such an edge can still be closed.
fn survey_oriented(triangles: &[[u32; 3]], part: &[u32], parts: usize, flip: &[bool]) -> Shape {
    let uses = edge_uses(triangles);
    let mut closed = vec![true; parts];
    let mut boundary = Vec::new();
    let mut non_manifold = 0;
    let forward = |u: &EdgeUse| u.forward ^ flip[u.triangle as usize];
    let mut per_part: Vec<(u32, u32, u32)> = Vec::new();
    for g in groups(&uses) {
        match g {
            [u] => {
                let p = part[u.triangle as usize];
                closed[p as usize] = false;
                // The edge as this triangle traverses it.
                let (lo, hi) = ((u.key >> 32) as u32, u.key as u32);
                let (a, b) = if forward(u) { (lo, hi) } else { (hi, lo) };
                boundary.push(HalfEdge { a, b, part: p });
            }
            [u, v] => {
                if forward(u) == forward(v) {
                    closed[part[u.triangle as usize] as usize] = false;
                }
            }
            _ => {
                non_manifold += 1;
                // (part, forward uses, backward uses) for the parts meeting here.
                per_part.clear();
                for u in g {
                    let p = part[u.triangle as usize];
                    let entry = match per_part.iter_mut().find(|e| e.0 == p) {
                        Some(e) => e,
                        None => {
                            per_part.push((p, 0, 0));
                            per_part.last_mut().expect("just pushed")
                        }
                    };
                    if forward(u) {
                        entry.1 += 1;
                    } else {
                        entry.2 += 1;
                    }
                }
                for &(p, f, b) in &per_part {
                    if (f, b) != (1, 1) {
                        closed[p as usize] = false;
                    }
                }
            }
        }
    }
    Shape {
        closed,
        boundary,
        non_manifold,
    }
}

/// Traces the boundary edges into loops (each in the direction its triangles traverse it).
/// A trace that cannot return to its start (at a vertex with no unused outgoing boundary
/// edge) ends as an open chain, reported as a hole that is never filled.
fn boundary_loops(boundary: &[HalfEdge]) -> Vec<Vec<HalfEdge>> {
    let mut outgoing: HashMap<u32, Vec<usize>> = HashMap::with_capacity(boundary.len());
    for (i, e) in boundary.iter().enumerate() {
        outgoing.entry(e.a).or_default().push(i);
    }
    let mut used = vec![false; boundary.len()];
    let mut loops = Vec::new();
    for start in 0..boundary.len() {
        if used[start] {
            continue;
        }
        let mut hole = Vec::new();
        let mut cur = start;
        loop {
            used[cur] = true;
            hole.push(boundary[cur]);
            let next_vertex = boundary[cur].b;
            if next_vertex == boundary[start].a {
                break;
            }
            let next = outgoing
                .get(&next_vertex)
                .and_then(|list| list.iter().copied().find(|&i| !used[i]));
            match next {
                Some(i) => cur = i,
                None => break,
            }
        }
        loops.push(hole);
    }
    loops
}

/// Whether a traced loop returns to its start.
fn hole_closed(hole: &[HalfEdge]) -> bool {
    match (hole.first(), hole.last()) {
        (Some(f), Some(l)) => l.b == f.a,
        _ => false,
    }
}

/// Bounding-box diagonal of each part.
fn part_diagonals(mesh: &TriangleMesh, part: &[u32], parts: usize) -> Vec<f64> {
    let mut lo = vec![Vector3::repeat(f64::INFINITY); parts];
    let mut hi = vec![Vector3::repeat(f64::NEG_INFINITY); parts];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let p = part[t] as usize;
        for &i in tri {
            let v = mesh.vertices[i as usize].coords;
            lo[p] = lo[p].inf(&v);
            hi[p] = hi[p].sup(&v);
        }
    }
    lo.iter().zip(&hi).map(|(l, h)| (h - l).norm()).collect()
}

/// Closes a boundary loop: one triangle for three edges, else a fan around the loop's
/// centroid (a new vertex). The new triangles traverse the loop's edges the other way, so
/// they agree with the triangles around the hole. Returns the triangles added (0 when a fan
/// triangle would be degenerate: the loop is then left open).
fn fill_hole(mesh: &mut TriangleMesh, hole: &[HalfEdge]) -> usize {
    if hole.len() == 3 {
        let t = [hole[0].a, hole[2].a, hole[1].a];
        if mesh.is_degenerate(&t) {
            return 0;
        }
        mesh.triangles.push(t);
        return 1;
    }
    let centroid = hole.iter().fold(Vector3::zeros(), |s, e| {
        s + mesh.vertices[e.a as usize].coords
    }) / hole.len() as f64;
    let c = mesh.vertices.len() as u32;
    mesh.vertices.push(Point3::from(centroid));
    let fan: Vec<[u32; 3]> = hole.iter().map(|e| [c, e.b, e.a]).collect();
    if fan.iter().any(|t| mesh.is_degenerate(t)) {
        mesh.vertices.pop();
        return 0;
    }
    let added = fan.len();
    mesh.triangles.extend(fan);
    added
}

/// Signed volume of one part's triangles, about `origin`.
fn part_volume(mesh: &TriangleMesh, triangles: &[usize], origin: Point3<f64>) -> f64 {
    triangles
        .iter()
        .map(|&t| {
            let [a, b, c] = mesh.triangles[t].map(|i| mesh.vertices[i as usize] - origin);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        / 6.0
}

/// Generalised winding number of `p` against the triangles (1 inside an outward closed
/// surface, -1 inside an inward one, 0 outside).
fn winding_number(mesh: &TriangleMesh, triangles: &[usize], p: Point3<f64>) -> f64 {
    let mut omega = 0.0;
    for &t in triangles {
        let [a, b, c] = mesh.triangles[t].map(|i| mesh.vertices[i as usize] - p);
        let (la, lb, lc) = (a.norm(), b.norm(), c.norm());
        let num = a.dot(&b.cross(&c));
        let den = la * lb * lc + a.dot(&b) * lc + a.dot(&c) * lb + b.dot(&c) * la;
        omega += 2.0 * num.atan2(den);
    }
    omega / (4.0 * std::f64::consts::PI)
}

/// The closed parts to flip so that each faces outward, or inward where it lies inside an odd
/// number of other closed parts (a cavity).
fn outward_flips(mesh: &TriangleMesh, part: &[u32], parts: usize, closed: &[bool]) -> Vec<u32> {
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); parts];
    for (t, &p) in part.iter().enumerate() {
        members[p as usize].push(t);
    }
    let closed_parts: Vec<usize> = (0..parts)
        .filter(|&p| closed[p] && !members[p].is_empty())
        .collect();
    let bounds: Vec<(Vector3<f64>, Vector3<f64>)> = closed_parts
        .iter()
        .map(|&p| {
            let mut lo = Vector3::repeat(f64::INFINITY);
            let mut hi = Vector3::repeat(f64::NEG_INFINITY);
            for &t in &members[p] {
                for &i in &mesh.triangles[t] {
                    let v = mesh.vertices[i as usize].coords;
                    lo = lo.inf(&v);
                    hi = hi.sup(&v);
                }
            }
            (lo, hi)
        })
        .collect();
    // Pairs to test (inner, outer): the outer's box holds the inner's.
    let mut work = 0u64;
    let mut candidates = Vec::new();
    'pairs: for (i, a) in bounds.iter().enumerate() {
        for (j, b) in bounds.iter().enumerate() {
            let holds = i != j
                && b.0.iter().zip(a.0.iter()).all(|(bl, al)| bl <= al)
                && b.1.iter().zip(a.1.iter()).all(|(bh, ah)| bh >= ah);
            if holds {
                work += members[closed_parts[j]].len() as u64;
                if work > MAX_NESTING_WORK {
                    candidates.clear();
                    break 'pairs;
                }
                candidates.push((i, j));
            }
        }
    }
    let mut depth = vec![0usize; closed_parts.len()];
    for (i, j) in candidates {
        let inner = &members[closed_parts[i]];
        let [a, b, c] = mesh.triangles[inner[0]].map(|k| mesh.vertices[k as usize].coords);
        let probe = Point3::from((a + b + c) / 3.0);
        if winding_number(mesh, &members[closed_parts[j]], probe).abs() > 0.5 {
            depth[i] += 1;
        }
    }
    let mut flips = Vec::new();
    for (k, &p) in closed_parts.iter().enumerate() {
        let first = mesh.triangles[members[p][0]][0];
        let volume = part_volume(mesh, &members[p], mesh.vertices[first as usize]);
        let want_positive = depth[k].is_multiple_of(2);
        if volume != 0.0 && (volume > 0.0) != want_positive {
            flips.push(p as u32);
        }
    }
    flips
}

/// Refuses a surface whose vertices all lie in one plane: it encloses no volume, and a
/// voxel grid finds none in it either.
fn check_volume(mesh: &TriangleMesh, name: &str) -> Result<(), MeshError> {
    let n = mesh.vertices.len() as f64;
    let centroid = mesh
        .vertices
        .iter()
        .fold(Vector3::zeros(), |s, p| s + p.coords)
        / n;
    let mut cov = Matrix3::zeros();
    for p in &mesh.vertices {
        let d = p.coords - centroid;
        cov += d * d.transpose();
    }
    let eigen = cov.symmetric_eigen();
    let (k, _) = eigen
        .eigenvalues
        .iter()
        .enumerate()
        .fold(
            (0, f64::INFINITY),
            |best, (i, &v)| {
                if v < best.1 {
                    (i, v)
                } else {
                    best
                }
            },
        );
    let normal = eigen.eigenvectors.column(k).into_owned();
    let (lo, hi) = mesh
        .vertices
        .iter()
        .map(|p| (p.coords - centroid).dot(&normal))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), d| {
            (l.min(d), h.max(d))
        });
    let thickness = hi - lo;
    let extent = mesh.aabb().extents().max();
    if thickness <= FLAT_RATIO * extent {
        return Err(MeshError::Flat {
            file: name.to_owned(),
            thickness,
            extent,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repaired(mut m: TriangleMesh) -> (TriangleMesh, RepairReport) {
        let r = m.repair("t", &LoadOptions::default()).unwrap();
        (m, r)
    }

    #[test]
    fn a_clean_box_is_left_bit_for_bit() {
        let m = TriangleMesh::cuboid(Vector3::new(0.1, 0.2, 0.3));
        let (back, r) = repaired(m.clone());
        assert_eq!(back, m);
        assert!(r.is_unchanged() && r.watertight, "{r:?}");
        assert_eq!((r.parts, r.closed_parts, r.holes), (1, 1, 0));
        assert!(r.describe().is_empty());
    }

    #[test]
    fn welding_is_relative_to_the_mesh_size() {
        let mut m = TriangleMesh::cuboid(Vector3::new(0.1, 0.1, 0.1));
        // A copy of vertex 0, 1e-9 m away, used by two of the triangles.
        let mut p = m.vertices[0];
        p.x += 1e-9;
        m.vertices.push(p);
        m.triangles[0][0] = 8;
        m.triangles[4][0] = 8;
        let (back, r) = repaired(m);
        assert_eq!(r.welded_vertices, 1);
        assert_eq!(back.vertices.len(), 8);
        assert!(r.watertight, "{r:?}");
    }

    #[test]
    fn a_one_sided_strip_counts_its_conflict() {
        // A Moebius-like band of 6 quads: no orientation makes every neighbour agree.
        let n = 6;
        let mut vertices = Vec::new();
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            let twist = a / 2.0;
            let (c, s) = (a.cos(), a.sin());
            for w in [-0.01, 0.01] {
                let r = 0.05 + w * twist.cos();
                vertices.push(Point3::new(r * c, r * s, w * twist.sin()));
            }
        }
        let mut triangles = Vec::new();
        for k in 0..n as u32 {
            let (i0, i1) = (2 * k, 2 * k + 1);
            let (j0, j1) = if k + 1 == n as u32 {
                (1, 0) // the half twist swaps the sides
            } else {
                (2 * k + 2, 2 * k + 3)
            };
            triangles.push([i0, j0, i1]);
            triangles.push([i1, j0, j1]);
        }
        let (_, r) = repaired(TriangleMesh {
            vertices,
            triangles,
        });
        assert_eq!(r.orientation_conflicts, 1, "{r:?}");
        assert_eq!(r.closed_parts, 0);
    }
}
