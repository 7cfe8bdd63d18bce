//! Two objects touching each other make a single blob. This module decides whether one blob
//! is two objects, from the blob's top view: every pixel of the blob's *support* (the blob
//! grown over the pixels above the noise floor, so that a low neighbour cut off by Otsu's
//! threshold is included) back-projected to table x-y with its height, on a grid of one pixel
//! footprint. Side walls land on the footprints' borders, so the grid holds the true
//! footprints rather than the perspective images, which overlap where tall objects stand side
//! by side. Two tests, either of which flags the blob:
//!
//! - **neck**: flooding the footprint's distance transform (imageproc's exact Euclidean one)
//!   from its most inward cells down, every place where two separately grown parts first
//!   meet is a saddle (a watershed of the inverted transform; the elder rule of persistence
//!   keeps the part with the higher peak). Two touching convex footprints give two parts, each
//!   peak at least [`MIN_PART_RADIUS_M`], meeting at a saddle below [`NECK_RATIO`] of the
//!   lower peak, with their thickest places no farther apart than [`NECK_SEPARATION`] times
//!   the sum of the peaks (a dumbbell's ends are joined by a bar, which puts them farther
//!   apart);
//! - **step**: cells joined where their heights differ by less than [`STEP_M`] (five times the
//!   default sensor noise) split the footprint into regions. Exactly two regions with an
//!   inscribed radius of at least [`MIN_PART_RADIUS_M`], adjacent, each nearly convex
//!   ([`MIN_SOLIDITY`]), in a footprint with a concavity at least [`MIN_CONCAVITY_M`] deep, are
//!   two objects of different heights side by side. The concavity is what tells them from an
//!   L-shaped block, whose two heights make one rectangle.
//!
//! Two equal boxes pressed together face to face, aligned, look like one box from above and
//! are not flagged. `tests/rust/camera.rs` measures the tests on random touching pairs and on
//! every built-in and procedural object alone, noise off and on; the constants below come
//! from that measurement (the margins are given with each).

use image::{GrayImage, Luma};
use imageproc::distance_transform::euclidean_squared_distance_transform;
use imageproc::point::Point;

/// Least inscribed radius of each of two touching parts, m. The mug's handle (6-8 mm) and a
/// banana's curved halves stay below; the smallest objects meant to be seen (30 mm boxes,
/// 15 mm radius cylinders) are above.
pub(super) const MIN_PART_RADIUS_M: f64 = 0.010;

/// A neck's saddle is below this share of the lower peak. Single objects alone measured 0.83
/// and above (the mug); touching pairs reach 0.1-0.7, a point contact being rounded into a
/// waist by the default camera's 2.9 mm cells.
pub(super) const NECK_RATIO: f64 = 0.7;

/// Largest distance between the two parts' thickest places (the centroids of their cells
/// within 10 % of their peaks), in sums of the peaks (1 for two discs touching). Touching
/// pairs with a neck measured 0.86-1.9 (median 1.12, nine in ten below 1.46); the procedural
/// dumbbells, whose bar holds the ends apart, 1.66 and above.
pub(super) const NECK_SEPARATION: f64 = 1.4;

/// Height step between regions, m: five times the default noise (1.8 mm at 1 m), far below
/// the steps between objects of different heights.
pub(super) const STEP_M: f32 = 0.010;

/// Least solidity (share of the convex hull filled) of each of the two regions: a bottle's
/// cap and the ring of shoulder around it (0.74) are not two objects side by side.
pub(super) const MIN_SOLIDITY: f64 = 0.9;

/// Least depth of the footprint's deepest concavity, m. L-shaped blocks, whose footprint is
/// one rectangle, measured at most 2.6 mm; touching pairs of different heights mostly
/// 10-60 mm.
pub(super) const MIN_CONCAVITY_M: f64 = 0.008;

/// The blob seen from straight above.
struct TopView {
    w: usize,
    h: usize,
    /// Occupied cells, row-major, x along world x, holes filled.
    occupied: Vec<bool>,
    /// Highest point of each cell, m above the table; NaN where nothing was seen.
    height: Vec<f32>,
}

/// Marks each point `[x, y, height]` in a grid of `cell`-metre squares and closes the
/// occupancy by one cell (sampling leaves pin holes where a pixel footprint is smaller than
/// a cell; a closed-in cell takes the highest of its neighbours). Then the cells hidden behind
/// the points (on the ray from `camera`, `[x, y, height]`, through a point down to the
/// table) are added, height unknown, except where the table was seen (`table`, x-y of the
/// table pixels around the blob, closed like the points): a tall part hides the table or a
/// low part behind it, and counting that shadow as empty would cut an L-shaped block's visible
/// plate from its upright by a false gap, while a notch between two objects stays empty
/// where it can be seen. Last, holes are filled (a mug seen from above is a disc, not a ring).
fn top_view(points: &[[f64; 3]], table: &[[f64; 2]], camera: [f64; 3], cell: f64) -> TopView {
    // Where the ray from the camera through p meets the table: the far end of p's shadow.
    let shadow_end = |p: &[f64; 3]| {
        let left = camera[2] - p[2];
        (p[2] > 0.0 && left > 0.0).then(|| {
            let reach = camera[2] / left;
            [
                camera[0] + (p[0] - camera[0]) * reach,
                camera[1] + (p[1] - camera[1]) * reach,
            ]
        })
    };
    // The grid holds the points and their shadows.
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for q in [Some([p[0], p[1]]), shadow_end(p)].into_iter().flatten() {
            for a in 0..2 {
                lo[a] = lo[a].min(q[a]);
                hi[a] = hi[a].max(q[a]);
            }
        }
    }
    // Two cells of margin: neither the closing nor the flood fill may reach the edge. The
    // cap keeps a pathological cell size from allocating without bound.
    let size = |a: usize| (((hi[a] - lo[a]) / cell).floor() as usize + 5).min(2048);
    let (w, h) = if points.is_empty() || cell.is_nan() || cell <= 0.0 {
        (1, 1)
    } else {
        (size(0), size(1))
    };
    let mut grid = vec![false; w * h];
    let mut height = vec![f32::NAN; w * h];
    for p in points {
        let (x, y) = (
            ((p[0] - lo[0]) / cell) as usize + 2,
            ((p[1] - lo[1]) / cell) as usize + 2,
        );
        if x + 2 < w && y + 2 < h {
            grid[y * w + x] = true;
            let z = &mut height[y * w + x];
            // The highest point wins; NaN (nothing yet) gives way.
            *z = z.max(p[2] as f32);
        }
    }
    let occupied = close3(&grid, w, h);
    let closed_in: Vec<(usize, f32)> = (0..w * h)
        .filter(|&i| occupied[i] && height[i].is_nan())
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let mut z = f32::NAN;
            for ny in y.saturating_sub(1)..(y + 2).min(h) {
                for nx in x.saturating_sub(1)..(x + 2).min(w) {
                    z = z.max(height[ny * w + nx]);
                }
            }
            (i, z)
        })
        .collect();
    for (i, z) in closed_in {
        height[i] = z;
    }
    let cell_of = |x: f64, y: f64| {
        let (cx, cy) = ((x - lo[0]) / cell + 2.0, (y - lo[1]) / cell + 2.0);
        (cx >= 1.0 && cy >= 1.0 && cx < (w - 1) as f64 && cy < (h - 1) as f64)
            .then(|| cy as usize * w + cx as usize)
    };
    let mut seen_table = vec![false; w * h];
    for p in table {
        if let Some(i) = cell_of(p[0], p[1]) {
            seen_table[i] = true;
        }
    }
    let mut free = close3(&seen_table, w, h);
    for (f, &o) in free.iter_mut().zip(&occupied) {
        *f &= !o;
    }
    let mut shadows = occupied;
    for p in points {
        let Some([gx, gy]) = shadow_end(p) else {
            continue;
        };
        // In cell units, half-cell steps from p to the shadow's end; the end is at most a few
        // centimetres away for objects in view (and capped for safety).
        let (ax, ay) = ((p[0] - lo[0]) / cell + 2.0, (p[1] - lo[1]) / cell + 2.0);
        let (dx, dy) = ((gx - p[0]) / cell, (gy - p[1]) / cell);
        let steps = ((2.0 * (dx * dx + dy * dy).sqrt()).ceil() as usize).min(4 * w.max(h));
        for k in 1..=steps {
            let t = k as f64 / steps as f64;
            let (cx, cy) = (ax + t * dx, ay + t * dy);
            if cx >= 1.0 && cy >= 1.0 && cx < (w - 1) as f64 && cy < (h - 1) as f64 {
                let i = cy as usize * w + cx as usize;
                shadows[i] |= !free[i];
            }
        }
    }
    let mut occupied = close3(&shadows, w, h);
    for (o, &f) in occupied.iter_mut().zip(&free) {
        *o &= !f;
    }
    // The outside: empty cells 4-connected to the frame.
    let mut outside = vec![false; w * h];
    let mut stack = vec![0usize];
    outside[0] = !occupied[0];
    while let Some(i) = stack.pop() {
        let (x, y) = (i % w, i / w);
        for (nx, ny) in [
            (x.wrapping_sub(1), y),
            (x + 1, y),
            (x, y.wrapping_sub(1)),
            (x, y + 1),
        ] {
            if nx < w && ny < h && !outside[ny * w + nx] && !occupied[ny * w + nx] {
                outside[ny * w + nx] = true;
                stack.push(ny * w + nx);
            }
        }
    }
    for (o, out) in occupied.iter_mut().zip(&outside) {
        *o = !out;
    }
    TopView {
        w,
        h,
        occupied,
        height,
    }
}

/// Morphological closing of `mask` by the 3 x 3 square (imageproc's, L-infinity norm,
/// k = 1). A hand-written closing on rows packed into words was faster, but not by enough to
/// be worth its code at three closings a frame (`docs/benchmarks.md`).
fn close3(mask: &[bool], w: usize, h: usize) -> Vec<bool> {
    let image = GrayImage::from_fn(w as u32, h as u32, |x, y| {
        Luma([if mask[y as usize * w + x as usize] {
            255
        } else {
            0
        }])
    });
    imageproc::morphology::close(&image, imageproc::distance_transform::Norm::LInf, 1)
        .as_raw()
        .iter()
        .map(|&m| m > 0)
        .collect()
}

/// Euclidean distance of each cell of `inside` to the nearest cell outside it, cells.
fn distance_to_outside(inside: &[bool], w: usize, h: usize) -> Vec<f64> {
    // imageproc measures the distance to the nearest non-zero pixel.
    let outside = GrayImage::from_fn(w as u32, h as u32, |x, y| {
        Luma([if inside[y as usize * w + x as usize] {
            0
        } else {
            255
        }])
    });
    euclidean_squared_distance_transform(&outside)
        .as_raw()
        .iter()
        .map(|d| d.sqrt())
        .collect()
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let up = parent[parent[i as usize] as usize];
        parent[i as usize] = up;
        i = up;
    }
    i
}

/// Whether the footprint has a neck (see the module documentation); `min_peak` in cells.
fn has_neck(view: &TopView, min_peak: f64) -> bool {
    let (w, h) = (view.w, view.h);
    let dt = distance_to_outside(&view.occupied, w, h);
    let mut order: Vec<u32> = (0..(w * h) as u32)
        .filter(|&i| view.occupied[i as usize])
        .collect();
    // Most inward first; ties by index, so that the result never depends on the sort.
    let key = |i: u32| (std::cmp::Reverse(dt[i as usize].to_bits()), i);
    order.sort_unstable_by_key(|&i| key(i));
    const NONE: u32 = u32::MAX;
    let mut parent = vec![NONE; w * h];
    // For each part's root: its peak cell.
    let mut peak_at = vec![NONE; w * h];
    for (done, &p) in order.iter().enumerate() {
        let (x, y) = (p as usize % w, p as usize / w);
        let mut part = NONE;
        for ny in y.saturating_sub(1)..(y + 2).min(h) {
            for nx in x.saturating_sub(1)..(x + 2).min(w) {
                let q = ny * w + nx;
                if q == p as usize || parent[q] == NONE {
                    continue;
                }
                let r = find(&mut parent, q as u32);
                if part == NONE {
                    part = r;
                    parent[p as usize] = r;
                    continue;
                }
                let a = find(&mut parent, part);
                if a == r {
                    continue;
                }
                // Two parts meet at p; the one whose peak came later joins the other.
                let (high, low) = if key(peak_at[a as usize]) <= key(peak_at[r as usize]) {
                    (a, r)
                } else {
                    (r, a)
                };
                let (ph, pl) = (
                    peak_at[high as usize] as usize,
                    peak_at[low as usize] as usize,
                );
                let (peak_high, peak_low) = (dt[ph], dt[pl]);
                if peak_low >= min_peak && dt[p as usize] < NECK_RATIO * peak_low {
                    // Where each part is thickest: the centroid of its cells within 10 % of
                    // its peak. A single peak cell would do for a disc, but an elongated part
                    // (a box and its shadow) has a ridge of near-equal cells, and which of them
                    // came first says nothing.
                    let mut sums = [[0.0f64; 3]; 2];
                    for &c in &order[..done] {
                        let root = find(&mut parent, c);
                        let k = if root == low {
                            0
                        } else if root == high {
                            1
                        } else {
                            continue;
                        };
                        if dt[c as usize] >= 0.9 * [peak_low, peak_high][k] {
                            let (cx, cy) = ((c as usize % w) as f64, (c as usize / w) as f64);
                            sums[k] = [sums[k][0] + cx, sums[k][1] + cy, sums[k][2] + 1.0];
                        }
                    }
                    let [l, r] = sums.map(|[sx, sy, n]| [sx / n, sy / n]);
                    let apart = ((l[0] - r[0]).powi(2) + (l[1] - r[1]).powi(2)).sqrt();
                    if apart <= NECK_SEPARATION * (peak_low + peak_high) {
                        return true;
                    }
                }
                parent[low as usize] = high;
                part = high;
            }
        }
        if part == NONE {
            parent[p as usize] = p;
            peak_at[p as usize] = p;
        }
    }
    false
}

/// The convex hull of the cells `cells` (lattice points) of a grid `w` wide: the hull of
/// each row's two end cells, which is the same polygon from at most two points a row (the
/// hull's sort then costs little).
fn hull_of(cells: &[usize], w: usize) -> Vec<Point<i64>> {
    let mut ends: std::collections::BTreeMap<usize, (usize, usize)> = Default::default();
    for &i in cells {
        let (x, y) = (i % w, i / w);
        let e = ends.entry(y).or_insert((x, x));
        *e = (e.0.min(x), e.1.max(x));
    }
    let points: Vec<Point<i64>> = ends
        .into_iter()
        .flat_map(|(y, (a, b))| {
            [
                Point::new(a as i64, y as i64),
                Point::new(b as i64, y as i64),
            ]
        })
        .collect();
    imageproc::geometry::convex_hull(points)
}

/// Share of the lattice points in the convex hull of `cells` that are cells (about 1 for a
/// convex region): a convex lattice polygon holds about area + perimeter / 2 + 1 of them
/// (Pick's theorem), which counts the cell centres on the hull itself.
fn solidity(cells: &[usize], w: usize) -> f64 {
    let hull = hull_of(cells, w);
    let n = hull.len();
    let (mut a2, mut perimeter) = (0i64, 0.0f64);
    for i in 0..n {
        let (p, q) = (hull[i], hull[(i + 1) % n]);
        a2 += p.x * q.y - q.x * p.y;
        perimeter += ((q.x - p.x) as f64).hypot((q.y - p.y) as f64);
    }
    let lattice = a2.abs() as f64 / 2.0 + perimeter / 2.0 + 1.0;
    (cells.len() as f64 / lattice).min(1.0)
}

/// The deepest concavity of the occupied cells: the largest distance from an empty cell inside
/// their convex hull to the hull's border, cells.
fn concavity(view: &TopView) -> f64 {
    let cells: Vec<usize> = (0..view.w * view.h).filter(|&i| view.occupied[i]).collect();
    let hull = hull_of(&cells, view.w);
    let n = hull.len();
    if n < 3 {
        return 0.0;
    }
    let mut a2 = 0i64;
    for i in 0..n {
        let (p, q) = (hull[i], hull[(i + 1) % n]);
        a2 += p.x * q.y - q.x * p.y;
    }
    // Inside is on the positive side of every edge whichever way the hull turns.
    let sign = if a2 >= 0 { 1.0 } else { -1.0 };
    let edges: Vec<(f64, f64, f64, f64, f64)> = (0..n)
        .map(|k| {
            let (p, q) = (hull[k], hull[(k + 1) % n]);
            let (ex, ey) = ((q.x - p.x) as f64, (q.y - p.y) as f64);
            (p.x as f64, p.y as f64, ex, ey, sign / ex.hypot(ey))
        })
        .collect();
    let mut deepest = 0.0f64;
    for i in (0..view.w * view.h).filter(|&i| !view.occupied[i]) {
        let (x, y) = ((i % view.w) as f64, (i / view.w) as f64);
        // The cell's depth is its least distance to an edge; it only matters if it beats the
        // deepest so far, so the first edge that is nearer than that settles it.
        if edges
            .iter()
            .all(|&(px, py, ex, ey, s)| s * (ex * (y - py) - ey * (x - px)) > deepest)
        {
            deepest = edges
                .iter()
                .map(|&(px, py, ex, ey, s)| s * (ex * (y - py) - ey * (x - px)))
                .fold(f64::INFINITY, f64::min);
        }
    }
    deepest
}

/// Whether the footprint splits at a height step into two objects (see the module
/// documentation); `min_radius` and `min_concavity` in cells.
fn has_step(view: &TopView, min_radius: f64, min_concavity: f64) -> bool {
    // The cheap condition first: most single objects are convex from above.
    if concavity(view) < min_concavity {
        return false;
    }
    let (w, h) = (view.w, view.h);
    const NONE: u32 = u32::MAX;
    let mut label = vec![NONE; w * h];
    let mut regions: Vec<Vec<usize>> = Vec::new();
    for s in 0..w * h {
        // Cells of unknown height (shadows, holes) belong to no region.
        if !view.occupied[s] || label[s] != NONE || view.height[s].is_nan() {
            continue;
        }
        let id = regions.len() as u32;
        label[s] = id;
        let mut cells = vec![s];
        let mut k = 0;
        while k < cells.len() {
            let i = cells[k];
            k += 1;
            let (x, y) = (i % w, i / w);
            for (nx, ny) in [
                (x.wrapping_sub(1), y),
                (x + 1, y),
                (x, y.wrapping_sub(1)),
                (x, y + 1),
            ] {
                let j = ny * w + nx;
                // Unknown heights (NaN) join nothing.
                if nx < w
                    && ny < h
                    && view.occupied[j]
                    && label[j] == NONE
                    && (view.height[i] - view.height[j]).abs() < STEP_M
                {
                    label[j] = id;
                    cells.push(j);
                }
            }
        }
        regions.push(cells);
    }
    // A region holding a disc of radius r has at least about pi r^2 cells: only those are
    // measured.
    let least = (std::f64::consts::PI * (min_radius - 1.0).max(0.0).powi(2)) as usize;
    let mut thick: Vec<usize> = Vec::new();
    for (id, cells) in regions.iter().enumerate() {
        if cells.len() < least.max(4) {
            continue;
        }
        // Within the region's box and one cell around it: the ring around the box is outside
        // the region, and for a cell inside the box no cell beyond the ring is nearer than
        // the ring, so the distances are those of the whole grid.
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        for &i in cells {
            (x0, y0, x1, y1) = (x0.min(i % w), y0.min(i / w), x1.max(i % w), y1.max(i / w));
        }
        let (x0, y0) = (x0.saturating_sub(1), y0.saturating_sub(1));
        let (bw, bh) = ((x1 + 2).min(w) - x0, (y1 + 2).min(h) - y0);
        let mine: Vec<bool> = (0..bw * bh)
            .map(|k| label[(y0 + k / bw) * w + x0 + k % bw] == id as u32)
            .collect();
        let dt = distance_to_outside(&mine, bw, bh);
        if dt.iter().any(|&d| d >= min_radius) {
            thick.push(id);
            if thick.len() > 2 {
                return false;
            }
        }
    }
    let [a, b] = thick[..] else {
        return false;
    };
    let adjacent = regions[a].iter().any(|&i| {
        let (x, y) = (i % w, i / w);
        (y.saturating_sub(1)..(y + 2).min(h)).any(|ny| {
            (x.saturating_sub(1)..(x + 2).min(w)).any(|nx| label[ny * w + nx] == b as u32)
        })
    });
    adjacent && solidity(&regions[a], w) >= MIN_SOLIDITY && solidity(&regions[b], w) >= MIN_SOLIDITY
}

/// Whether the support points `[x, y, height above the table]` (m), seen from `camera`
/// (`[x, y, height above the table]`) with the table seen at `table` (x-y, m), are two
/// objects touching, on a grid of `cell` m (one pixel footprint at the support's farthest
/// depth).
pub(super) fn objects_touching(
    points: &[[f64; 3]],
    table: &[[f64; 2]],
    camera: [f64; 3],
    cell: f64,
) -> bool {
    if points.is_empty() || cell.is_nan() || cell <= 0.0 {
        return false;
    }
    let view = top_view(points, table, camera, cell);
    let radius = MIN_PART_RADIUS_M / cell;
    has_neck(&view, radius) || has_step(&view, radius, MIN_CONCAVITY_M / cell)
}
