//! The ray-casting renderer.
//!
//! One ray per pixel centre, cast in each collider's local frame with parry's exact
//! `cast_local_ray`, but only against the colliders whose image footprint covers the pixel:
//! each collider's world box and oriented box are clipped just in front of the camera and
//! projected into the image once per frame ([`footprint`]), and the pixels of a row cast
//! against a collider are the scanline through both convex footprints. A box that reaches
//! around the camera centre is cast everywhere; [`Culling::None`] casts every collider at
//! every pixel, the reference that `tests/rust/camera.rs` checks the culled frames against
//! bit for bit. Rays are scaled so that their camera-frame z component is 1, so the time of
//! impact *is* the depth, and the best hit so far is the cast's upper bound, which lets a
//! collider behind a nearer one reject the ray early; a pixel's depth is then the least hit
//! whichever colliders are skipped, as long as none that it meets is. Rows are independent
//! and spread over rayon.
//!
//! Measured on the project's 2-core machine (`cargo bench -p grasp-tools --bench camera`; the
//! figures are in `grasp_tools::benchmark::camera` and the README): before the footprints were
//! clipped, a box reaching past the camera's plane (four links of the arm at its home joints)
//! fell back to the whole image, 262,144 of the grasp frame's 274,000 rays, for 4.4 ms a frame
//! on one thread; clipped, those links leave the image and the frame casts 12,300 rays in
//! 0.36 ms.

use rapier3d::math::{Pose, Rotation, Vector};
use rapier3d::parry::query::Ray;
use rapier3d::parry::shape::Shape;
use rapier3d::prelude::{ColliderSet, Group, RigidBodySet};
use rayon::prelude::*;

use super::{DepthCamera, DepthImage, Threads};
use crate::sim::convert::{pose_to_rapier, vector_to_rapier};
use crate::sim::groups;

/// An RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadedImage {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Row-major RGB bytes.
    pub rgb: Vec<u8>,
}

/// How rays meet a collider. parry casts rays against cylinders and convex polyhedra by GJK
/// on their support maps, which in f32 misplaced a cylinder's top by 0.8 mm and its
/// silhouette by up to 5 mm (measured while writing `tests/rust/camera.rs`); both have exact
/// closed forms, used here. Everything else goes to parry's exact casts (cuboid, ball,
/// capsule, ...).
enum Kind<'a> {
    /// A box centred on the origin with these half extents: the table and the gripper
    /// links, cast inline rather than through the trait object (measured in
    /// `benches/camera.rs`).
    Cuboid(Vector),
    /// parry's cylinder: axis y, `|y| <= half_height`, radius.
    Cylinder {
        half_height: f32,
        radius: f32,
    },
    /// Intersection of half-spaces `n . x <= d`.
    Planes(Vec<(Vector, f32)>),
    Parry(&'a dyn Shape),
}

impl Kind<'_> {
    fn of(shape: &dyn Shape) -> Kind<'_> {
        if let Some(c) = shape.as_cuboid() {
            return Kind::Cuboid(c.half_extents);
        }
        if let Some(c) = shape.as_cylinder() {
            return Kind::Cylinder {
                half_height: c.half_height,
                radius: c.radius,
            };
        }
        if let Some(p) = shape.as_convex_polyhedron() {
            let (points, adj) = (p.points(), p.vertices_adj_to_face());
            let planes: Option<Vec<(Vector, f32)>> = p
                .faces()
                .iter()
                .map(|f| {
                    let i = *adj.get(f.first_vertex_or_edge as usize)? as usize;
                    Some((f.normal, f.normal.dot(*points.get(i)?)))
                })
                .collect();
            if let Some(planes) = planes {
                return Kind::Planes(planes);
            }
        }
        Kind::Parry(shape)
    }

    /// Entry time (clamped to 0 for a ray starting inside) and local normal of the first hit
    /// no later than `max`.
    fn cast(&self, ray: &Ray, max: f32) -> Option<(f32, Vector)> {
        let (o, d) = (ray.origin, ray.dir);
        let (t_in, t_out, n) = match self {
            Kind::Parry(shape) => {
                return shape
                    .cast_local_ray_and_get_normal(ray, max, true)
                    .map(|h| (h.time_of_impact, h.normal));
            }
            Kind::Cuboid(half) => {
                let (mut t_in, mut t_out, mut n) = (f32::NEG_INFINITY, f32::INFINITY, Vector::Z);
                for k in 0..3 {
                    let (ok, dk, hk) = (o[k], d[k], half[k]);
                    if dk == 0.0 {
                        if ok.abs() > hk {
                            return None;
                        }
                        continue;
                    }
                    let (a, b) = ((-hk - ok) / dk, (hk - ok) / dk);
                    let (a, b) = if a < b { (a, b) } else { (b, a) };
                    if a > t_in {
                        t_in = a;
                        n = Vector::ZERO;
                        n[k] = -dk.signum();
                    }
                    t_out = t_out.min(b);
                }
                (t_in, t_out, n)
            }
            Kind::Cylinder {
                half_height,
                radius,
            } => {
                // Slab |y| <= h, then the infinite cylinder x^2 + z^2 <= r^2.
                let (mut t_in, mut t_out, mut n) = (f32::NEG_INFINITY, f32::INFINITY, Vector::Y);
                if d.y.abs() > 0.0 {
                    let (a, b) = ((-half_height - o.y) / d.y, (half_height - o.y) / d.y);
                    let (a, b) = if a < b { (a, b) } else { (b, a) };
                    t_in = a;
                    t_out = b;
                    n = Vector::new(0.0, -d.y.signum(), 0.0);
                } else if o.y.abs() > *half_height {
                    return None;
                }
                let qa = d.x * d.x + d.z * d.z;
                let qb = o.x * d.x + o.z * d.z;
                let qc = o.x * o.x + o.z * o.z - radius * radius;
                if qa > 0.0 {
                    let disc = qb * qb - qa * qc;
                    if disc < 0.0 {
                        return None;
                    }
                    let root = disc.sqrt();
                    let (a, b) = ((-qb - root) / qa, (-qb + root) / qa);
                    if a > t_in {
                        t_in = a;
                        let p = o + d * a;
                        n = Vector::new(p.x, 0.0, p.z).normalize_or_zero();
                    }
                    t_out = t_out.min(b);
                } else if qc > 0.0 {
                    return None;
                }
                (t_in, t_out, n)
            }
            Kind::Planes(planes) => {
                let (mut t_in, mut t_out, mut n) = (f32::NEG_INFINITY, f32::INFINITY, Vector::Z);
                for &(normal, dist) in planes {
                    let (num, den) = (dist - normal.dot(o), normal.dot(d));
                    if den == 0.0 {
                        if num < 0.0 {
                            return None;
                        }
                    } else if den < 0.0 {
                        let t = num / den;
                        if t > t_in {
                            t_in = t;
                            n = normal;
                        }
                    } else {
                        t_out = t_out.min(num / den);
                    }
                }
                (t_in, t_out, n)
            }
        };
        if t_in > t_out || t_out < 0.0 {
            return None;
        }
        let t = t_in.max(0.0);
        (t <= max).then_some((t, n))
    }
}

/// One collider prepared for a frame.
struct Target<'a> {
    shape: Kind<'a>,
    /// The camera centre in the collider frame.
    origin: Vector,
    /// Columns of the camera-to-collider rotation: the local ray of normalised image point
    /// (x, y) is `m0 * x + m1 * y + m2`.
    m0: Vector,
    m1: Vector,
    m2: Vector,
    /// Collider-to-world rotation, for shading normals.
    rotation: Rotation,
    /// Pixel rectangle (inclusive) that holds every pixel whose ray can meet the collider.
    u0: usize,
    u1: usize,
    v0: usize,
    v1: usize,
    colour: [f32; 3],
    /// Convex image polygons that each hold every pixel centre whose ray can meet the
    /// collider (the footprints of its world box and of its oriented box); none when both
    /// reach around the camera centre and only the rectangle bounds the rays.
    hulls: Vec<Vec<[f64; 2]>>,
    /// On a fixed body (or none): part of the cached static background.
    fixed: bool,
}

/// Which pixels' rays are cast against a collider.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Culling {
    /// Only the pixels of its footprint in the image (and the static background is cached).
    Footprint,
    /// Every pixel, no cache: the brute-force reference the culled renderer is tested
    /// against, bit for bit.
    None,
}

/// The depth of the fixed colliders alone (best hits, `far` where none), kept between frames
/// while they, the camera and the filter stay the same: the table costs a ray per pixel,
/// and it never moves.
#[derive(Debug, Default)]
pub(super) struct Background {
    key: Vec<u32>,
    depth: Vec<f32>,
}

/// Depth of the plane the footprint of a box is clipped at, m (see [`footprint`]).
const CLIP_DEPTH: f64 = 1e-3;

/// Where in the image a box can be seen.
enum Footprint {
    /// No pixel-centre ray meets it.
    Hidden,
    /// It reaches around the camera centre: any pixel's ray may meet it.
    Everywhere,
    /// Every pixel centre whose ray meets it lies in this convex polygon (image coordinates,
    /// vertices in order; a point or a segment for a flat box seen edge-on).
    Hull(Vec<[f64; 2]>),
}

/// The footprint of the box with camera-frame corners `c` (corner `i` takes the maximum
/// along x, y, z where bit 0, 1, 2 of `i` is set).
///
/// A ray is `t (x, y, 1)`, `t >= 0` its depth, so a box wholly behind the camera or beyond
/// `far` is hidden. Otherwise it is clipped at depth [`CLIP_DEPTH`] and the clipped part
/// projected: that part is convex and in front of the camera, so its image is the convex
/// hull of its projected vertices. The part nearer than the clipping plane needs no image:
/// pixel-centre rays spend depths below it inside a small pyramid at the camera centre, and a
/// box that may reach into that pyramid (its camera-frame bounding box overlaps the
/// pyramid's) can be seen anywhere. This is what keeps a link reaching past the camera's
/// plane (the arm at its home joints) from being cast at every pixel.
fn footprint(
    c: &[nalgebra::Point3<f64>; 8],
    k: &super::Intrinsics,
    w: usize,
    h: usize,
    far: f64,
) -> Footprint {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in c {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    // The margins only make the footprint more conservative: f32 casts round.
    if hi[2] < 0.0 || lo[2] > far * (1.0 + 1e-6) {
        return Footprint::Hidden;
    }
    // Pixel centres lie within (w/2 - 0.5) pixels of the principal point: |x| < ax.
    let ax = (k.cx.abs().max((w as f64 - k.cx).abs()) + 2.0) / k.fx;
    let ay = (k.cy.abs().max((h as f64 - k.cy).abs()) + 2.0) / k.fy;
    let (rx, ry) = (ax * CLIP_DEPTH, ay * CLIP_DEPTH);
    if lo[2] < CLIP_DEPTH && lo[0] <= rx && hi[0] >= -rx && lo[1] <= ry && hi[1] >= -ry {
        return Footprint::Everywhere;
    }
    let project = |x: f64, y: f64, z: f64| [k.fx * x / z + k.cx, k.fy * y / z + k.cy];
    let mut points = Vec::with_capacity(20);
    for (i, p) in c.iter().enumerate() {
        if p.z >= CLIP_DEPTH {
            points.push(project(p.x, p.y, p.z));
        }
        for bit in [1usize, 2, 4] {
            if i & bit != 0 {
                continue;
            }
            let q = &c[i | bit];
            if (p.z - CLIP_DEPTH) * (q.z - CLIP_DEPTH) < 0.0 {
                let t = (CLIP_DEPTH - p.z) / (q.z - p.z);
                let (x, y) = (p.x + t * (q.x - p.x), p.y + t * (q.y - p.y));
                points.push(project(x, y, CLIP_DEPTH));
            }
        }
    }
    if points.is_empty() {
        // Wholly nearer than the clipping plane and outside the pyramid.
        return Footprint::Hidden;
    }
    Footprint::Hull(convex_hull(points))
}

/// Andrew's monotone chain: the convex hull of `points`, vertices in order, collinear points
/// dropped; one or two points for degenerate input.
fn convex_hull(mut points: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    points.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    points.dedup();
    if points.len() < 3 {
        return points;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(points.len() + 1);
    for pass in 0..2 {
        let start = hull.len();
        let chain = |p: [f64; 2], hull: &mut Vec<[f64; 2]>| {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        };
        if pass == 0 {
            points.iter().for_each(|&p| chain(p, &mut hull));
        } else {
            points.iter().rev().for_each(|&p| chain(p, &mut hull));
        }
        // The last point of each chain is the first of the next.
        hull.pop();
    }
    hull
}

/// Columns `[lo, hi]` of the convex polygon `hull` within image rows `y0..=y1`
/// (continuous coordinates); `None` where it misses them.
fn band_extent(hull: &[[f64; 2]], y0: f64, y1: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let n = hull.len();
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        if a[1].max(b[1]) < y0 || a[1].min(b[1]) > y1 {
            continue;
        }
        if a[1] == b[1] {
            lo = lo.min(a[0].min(b[0]));
            hi = hi.max(a[0].max(b[0]));
            continue;
        }
        // The part of the edge inside the band: its extreme columns are at its ends.
        for y in [y0, y1] {
            let t = ((y - a[1]) / (b[1] - a[1])).clamp(0.0, 1.0);
            let x = a[0] + t * (b[0] - a[0]);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

impl Target<'_> {
    /// Columns of row `v` whose pixel-centre rays can meet the collider: the scanline through
    /// each footprint polygon (tighter than the rectangle for a slanted arm link).
    fn span(&self, v: usize) -> Option<(usize, usize)> {
        if !(self.v0..=self.v1).contains(&v) {
            return None;
        }
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for hull in &self.hulls {
            // Row v's rays pass through v + 0.5; the band is half a pixel wider each way,
            // for rounding.
            let (a, b) = band_extent(hull, v as f64, v as f64 + 1.0)?;
            lo = lo.max(a);
            hi = hi.min(b);
        }
        if self.hulls.is_empty() {
            return Some((self.u0, self.u1));
        }
        if lo > hi {
            return None;
        }
        // Pixel u's ray passes through u + 0.5; one pixel of slack for rounding.
        let u0 = ((lo - 1.5).floor().max(0.0) as usize).max(self.u0);
        let u1 = ((hi + 0.5).ceil().max(0.0) as usize).min(self.u1);
        (u0 <= u1).then_some((u0, u1))
    }
}

fn colour_of(memberships: Group) -> [f32; 3] {
    if memberships.intersects(groups::OBJECT.memberships) {
        [0.90, 0.50, 0.15]
    } else if memberships.intersects(groups::GRIPPER.memberships) {
        [0.30, 0.45, 0.85]
    } else if memberships.intersects(groups::ROBOT.memberships) {
        [0.85, 0.85, 0.88]
    } else if memberships.intersects(groups::TABLE.memberships) {
        [0.70, 0.65, 0.55]
    } else {
        [0.6, 0.6, 0.6]
    }
}

/// The eight corners of the box `mins..maxs`, in the order [`footprint`] expects, through
/// `to_camera`.
fn box_corners(
    mins: Vector,
    maxs: Vector,
    to_camera: impl Fn(Vector) -> nalgebra::Point3<f64>,
) -> [nalgebra::Point3<f64>; 8] {
    std::array::from_fn(|i| {
        to_camera(Vector::new(
            if i & 1 == 0 { mins.x } else { maxs.x },
            if i & 2 == 0 { mins.y } else { maxs.y },
            if i & 4 == 0 { mins.z } else { maxs.z },
        ))
    })
}

/// The colliders the camera can see, with their footprints.
fn targets<'a>(
    camera: &DepthCamera,
    colliders: &'a ColliderSet,
    bodies: Option<&RigidBodySet>,
    culling: Culling,
    key: &mut Vec<u32>,
) -> Vec<Target<'a>> {
    let config = camera.config();
    let k = camera.intrinsics();
    let (w, h) = (config.width as usize, config.height as usize);
    let cam: Pose = pose_to_rapier(&config.pose);
    let axes = [
        cam.rotation * Vector::X,
        cam.rotation * Vector::Y,
        cam.rotation * Vector::Z,
    ];
    let inverse = config.pose.inverse();
    let world_to_camera =
        |p: Vector| inverse * nalgebra::Point3::new(f64::from(p.x), f64::from(p.y), f64::from(p.z));
    let mut out = Vec::new();
    for (handle, collider) in colliders.iter() {
        let memberships = collider.collision_groups().memberships;
        if !collider.is_enabled() || collider.is_sensor() || !memberships.intersects(config.visible)
        {
            continue;
        }
        let pose = collider.position();
        let local = collider.shape().compute_local_aabb();
        let (mut u0, mut v0, mut u1, mut v1) = (0, 0, w - 1, h - 1);
        let mut hulls = Vec::new();
        if culling == Culling::Footprint {
            // The world box and the oriented box both bound the shape; neither holds the
            // other (a rotated cylinder), so the pixels must lie in both footprints.
            let aabb = collider.compute_aabb();
            let world = box_corners(aabb.mins, aabb.maxs, world_to_camera);
            let oriented = box_corners(local.mins, local.maxs, |c| {
                world_to_camera(pose.transform_point(c))
            });
            let mut hidden = false;
            for corners in [&world, &oriented] {
                match footprint(corners, k, w, h, config.far_m) {
                    Footprint::Hidden => hidden = true,
                    Footprint::Everywhere => {}
                    Footprint::Hull(hull) => {
                        let (mut x0, mut y0, mut x1, mut y1) = (
                            f64::INFINITY,
                            f64::INFINITY,
                            f64::NEG_INFINITY,
                            f64::NEG_INFINITY,
                        );
                        for p in &hull {
                            (x0, y0, x1, y1) =
                                (x0.min(p[0]), y0.min(p[1]), x1.max(p[0]), y1.max(p[1]));
                        }
                        // Pixel u is hit by the ray through u + 0.5; one pixel of slack for
                        // rounding.
                        let (x0, y0) = ((x0 - 1.5).floor(), (y0 - 1.5).floor());
                        let (x1, y1) = ((x1 + 0.5).ceil(), (y1 + 0.5).ceil());
                        if x0 >= w as f64 || y0 >= h as f64 || x1 < 0.0 || y1 < 0.0 {
                            hidden = true;
                            continue;
                        }
                        u0 = u0.max(x0.max(0.0) as usize);
                        v0 = v0.max(y0.max(0.0) as usize);
                        u1 = u1.min(x1 as usize);
                        v1 = v1.min(y1 as usize);
                        hulls.push(hull);
                    }
                }
            }
            if hidden || u0 > u1 || v0 > v1 {
                continue;
            }
        }
        let fixed = culling == Culling::Footprint
            && match (bodies, collider.parent()) {
                (Some(bodies), Some(parent)) => bodies.get(parent).is_some_and(|b| b.is_fixed()),
                (Some(_), None) => true,
                (None, _) => false,
            };
        let inv = pose.rotation.inverse();
        out.push(Target {
            shape: Kind::of(collider.shape()),
            origin: pose.inverse_transform_point(cam.translation),
            m0: inv * axes[0],
            m1: inv * axes[1],
            m2: inv * axes[2],
            rotation: pose.rotation,
            u0,
            u1,
            v0,
            v1,
            colour: colour_of(memberships),
            hulls,
            fixed,
        });
        if fixed {
            let (index, generation) = handle.into_raw_parts();
            key.extend([index, generation, memberships.bits()]);
            key.extend(pose.translation.to_array().map(f32::to_bits));
            key.extend(pose.rotation.to_array().map(f32::to_bits));
            key.extend(local.mins.to_array().map(f32::to_bits));
            key.extend(local.maxs.to_array().map(f32::to_bits));
        }
    }
    out
}

fn for_rows<T: Send>(
    data: &mut [T],
    width: usize,
    threads: Threads,
    f: impl Fn(usize, &mut [T]) + Sync,
) {
    match threads {
        Threads::All => data
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| f(v, row)),
        Threads::One => data
            .chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| f(v, row)),
    }
}

fn cast_rows(camera: &DepthCamera, targets: &[&Target<'_>], data: &mut [f32], threads: Threads) {
    let w = camera.config().width as usize;
    for_rows(data, w, threads, |v, row| {
        let y = camera.yn[v];
        for t in targets {
            let Some((u0, u1)) = t.span(v) else {
                continue;
            };
            let base = t.m1 * y + t.m2;
            for (u, best) in row.iter_mut().enumerate().take(u1 + 1).skip(u0) {
                let ray = Ray::new(t.origin, t.m0 * camera.xn[u] + base);
                if let Some((toi, _)) = t.shape.cast(&ray, *best) {
                    *best = toi;
                }
            }
        }
    });
}

pub(super) fn render_depth(
    camera: &DepthCamera,
    colliders: &ColliderSet,
    bodies: Option<&RigidBodySet>,
    culling: Culling,
    threads: Threads,
) -> DepthImage {
    let config = camera.config();
    let (w, h) = (config.width as usize, config.height as usize);
    let mut key = Vec::new();
    let targets = targets(camera, colliders, bodies, culling, &mut key);
    let (near, far) = (config.near_m as f32, config.far_m as f32);
    let (fixed, moving): (Vec<&Target<'_>>, Vec<&Target<'_>>) =
        targets.iter().partition(|t| t.fixed);
    // Every cast is bounded by far (beyond it reads as missing) and then by the best hit so
    // far; the buffer holds the best hits until they become depths.
    // The reference renders without the cache (its targets are never fixed).
    let cached = match culling {
        Culling::Footprint => {
            let guard = camera.background.lock().ok();
            guard.and_then(|b| (b.key == key && !b.depth.is_empty()).then(|| b.depth.clone()))
        }
        Culling::None => None,
    };
    let mut data = match cached {
        Some(depth) => depth,
        None => {
            let mut depth = vec![far; w * h];
            cast_rows(camera, &fixed, &mut depth, threads);
            if culling == Culling::None {
                depth
            } else if let Ok(mut b) = camera.background.lock() {
                b.key = key;
                b.depth = depth.clone();
                depth
            } else {
                depth
            }
        }
    };
    cast_rows(camera, &moving, &mut data, threads);
    for d in data.iter_mut() {
        if !(*d >= near && *d < far) {
            *d = f32::NAN;
        }
    }
    // The buffer was sized from width and height, so the length check cannot fail.
    DepthImage {
        width: config.width,
        height: config.height,
        data,
    }
}

pub(super) fn render_shaded(
    camera: &DepthCamera,
    colliders: &ColliderSet,
    threads: Threads,
) -> ShadedImage {
    let config = camera.config();
    let (w, h) = (config.width as usize, config.height as usize);
    let targets = targets(camera, colliders, None, Culling::Footprint, &mut Vec::new());
    let cam_rot = pose_to_rapier(&config.pose).rotation;
    let far = config.far_m as f32;
    let background = [0.12f32, 0.12, 0.14];
    let mut rgb = vec![0u8; w * h * 3];
    for_rows(&mut rgb, w * 3, threads, |v, row| {
        let y = camera.yn[v];
        let spans: Vec<Option<(usize, usize)>> = targets.iter().map(|t| t.span(v)).collect();
        for u in 0..w {
            let mut best = far;
            let mut shade = background;
            for (t, _) in targets
                .iter()
                .zip(&spans)
                .filter(|(_, s)| s.is_some_and(|(u0, u1)| (u0..=u1).contains(&u)))
            {
                let ray = Ray::new(t.origin, t.m0 * camera.xn[u] + t.m1 * y + t.m2);
                if let Some((toi, normal)) = t.shape.cast(&ray, best) {
                    best = toi;
                    let n = t.rotation * normal;
                    let view = (cam_rot
                        * vector_to_rapier(
                            &camera.intrinsics().ray(u as f64 + 0.5, v as f64 + 0.5),
                        ))
                    .normalize();
                    let lambert = n.dot(view).abs();
                    let i = 0.25 + 0.75 * lambert;
                    shade = t.colour.map(|c| c * i);
                }
            }
            for (c, s) in row[3 * u..3 * u + 3].iter_mut().zip(shade) {
                *c = (s.clamp(0.0, 1.0) * 255.0).round() as u8;
            }
        }
    });
    ShadedImage {
        width: config.width,
        height: config.height,
        rgb,
    }
}
