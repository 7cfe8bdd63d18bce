//! The ray-casting renderer.
//!
//! One ray per pixel centre, cast in each collider's local frame with parry's exact
//! `cast_local_ray`, but only against the colliders whose projected bounding box covers the
//! pixel: a collider's world AABB is projected into the image once per frame and the
//! resulting pixel rectangle bounds the rays it can intercept. Rays are scaled so that their
//! camera-frame z component is 1, so the time of impact *is* the depth, and the best hit so
//! far is the cast's upper bound, which lets a collider behind a nearer one reject the ray
//! early. Rows are independent and spread over rayon.
//!
//! Measured on the project's 2-core machine (`cargo bench -p grasp-core --bench camera`; the
//! figures are in [`super::benchmark`]): the per-collider rectangles make a frame cost about
//! what its covered pixels cost, where a query-pipeline BVH cast per pixel pays the tree walk
//! on all 65,536 rays.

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
    u0: usize,
    u1: usize,
    v0: usize,
    v1: usize,
    colour: [f32; 3],
    /// The collider's oriented box projected into the image: its 12 edges, image
    /// coordinates; empty when the box reaches behind the camera.
    edges: Vec<[[f64; 2]; 2]>,
    /// On a fixed body (or none): part of the cached static background.
    fixed: bool,
}

/// The depth of the fixed colliders alone (best hits, `far` where none), kept between frames
/// while they, the camera and the filter stay the same: the table costs a ray per pixel,
/// and it never moves.
#[derive(Debug, Default)]
pub(super) struct Background {
    key: Vec<u32>,
    depth: Vec<f32>,
}

impl Target<'_> {
    /// Columns of row `v` whose pixel-centre rays can meet the collider: the scanline through
    /// the projected oriented box (tighter than the AABB rectangle for a slanted arm link).
    fn span(&self, v: usize) -> Option<(usize, usize)> {
        if !(self.v0..=self.v1).contains(&v) {
            return None;
        }
        if self.edges.is_empty() {
            return Some((self.u0, self.u1));
        }
        let y = v as f64 + 0.5;
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for [a, b] in &self.edges {
            let (ya, yb) = (a[1].min(b[1]), a[1].max(b[1]));
            if y < ya || y > yb {
                continue;
            }
            let x = if yb > ya {
                a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0])
            } else {
                lo = lo.min(a[0].min(b[0]));
                a[0].max(b[0])
            };
            lo = lo.min(x);
            hi = hi.max(x);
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

/// The colliders the camera can see, with their pixel rectangles.
fn targets<'a>(
    camera: &DepthCamera,
    colliders: &'a ColliderSet,
    bodies: Option<&RigidBodySet>,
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
    let mut out = Vec::new();
    for (handle, collider) in colliders.iter() {
        let memberships = collider.collision_groups().memberships;
        if !collider.is_enabled() || collider.is_sensor() || !memberships.intersects(config.visible)
        {
            continue;
        }
        let aabb = collider.compute_aabb();
        // Project the box corners; a box reaching behind the near plane may cover any pixel.
        let mut rect = Some((
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ));
        let mut nearest = f64::INFINITY;
        for corner in aabb.vertices() {
            let p = inverse
                * nalgebra::Point3::new(
                    f64::from(corner.x),
                    f64::from(corner.y),
                    f64::from(corner.z),
                );
            nearest = nearest.min(p.z);
            if p.z <= 1e-6 {
                rect = None;
                continue;
            }
            if let Some(r) = rect.as_mut() {
                let (x, y) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
                *r = (r.0.min(x), r.1.min(y), r.2.max(x), r.3.max(y));
            }
        }
        if nearest > config.far_m {
            continue;
        }
        let (u0, v0, u1, v1) = match rect {
            None => (0, 0, w - 1, h - 1),
            Some((x0, y0, x1, y1)) => {
                // Pixel u is hit by the ray through u + 0.5; one pixel of slack for rounding.
                let lo = |v: f64| (v - 1.5).floor().max(0.0);
                let (x0, y0) = (lo(x0), lo(y0));
                let (x1, y1) = ((x1 + 0.5).ceil(), (y1 + 0.5).ceil());
                if x0 >= w as f64 || y0 >= h as f64 || x1 < 0.0 || y1 < 0.0 {
                    continue;
                }
                (
                    x0 as usize,
                    y0 as usize,
                    (x1 as usize).min(w - 1),
                    (y1 as usize).min(h - 1),
                )
            }
        };
        let pose = collider.position();
        let fixed = match (bodies, collider.parent()) {
            (Some(bodies), Some(parent)) => bodies.get(parent).is_some_and(|b| b.is_fixed()),
            (Some(_), None) => true,
            (None, _) => false,
        };
        let inv = pose.rotation.inverse();
        let local = collider.shape().compute_local_aabb();
        let mut corners = Vec::with_capacity(8);
        for i in 0..8 {
            let c = Vector::new(
                if i & 1 == 0 {
                    local.mins.x
                } else {
                    local.maxs.x
                },
                if i & 2 == 0 {
                    local.mins.y
                } else {
                    local.maxs.y
                },
                if i & 4 == 0 {
                    local.mins.z
                } else {
                    local.maxs.z
                },
            );
            let w = pose.transform_point(c);
            let p = inverse * nalgebra::Point3::new(f64::from(w.x), f64::from(w.y), f64::from(w.z));
            if p.z <= 1e-6 {
                corners.clear();
                break;
            }
            corners.push([k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy]);
        }
        let mut edges = Vec::with_capacity(12);
        if corners.len() == 8 {
            for i in 0..8usize {
                for bit in [1usize, 2, 4] {
                    if i & bit == 0 {
                        edges.push([corners[i], corners[i | bit]]);
                    }
                }
            }
        }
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
            edges,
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
    threads: Threads,
) -> DepthImage {
    let config = camera.config();
    let (w, h) = (config.width as usize, config.height as usize);
    let mut key = Vec::new();
    let targets = targets(camera, colliders, bodies, &mut key);
    let (near, far) = (config.near_m as f32, config.far_m as f32);
    let (fixed, moving): (Vec<&Target<'_>>, Vec<&Target<'_>>) =
        targets.iter().partition(|t| t.fixed);
    // Every cast is bounded by far (beyond it reads as missing) and then by the best hit so
    // far; the buffer holds the best hits until they become depths.
    let cached = {
        let guard = camera.background.lock().ok();
        guard.and_then(|b| (b.key == key && !b.depth.is_empty()).then(|| b.depth.clone()))
    };
    let mut data = match cached {
        Some(depth) => depth,
        None => {
            let mut depth = vec![far; w * h];
            cast_rows(camera, &fixed, &mut depth, threads);
            if let Ok(mut b) = camera.background.lock() {
                b.key = key;
                b.depth = depth.clone();
            }
            depth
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
    let targets = targets(camera, colliders, None, &mut Vec::new());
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
