//! The object's outline seen from above, from its geometry (the ground-truth source of the
//! observation's perimeter points): the convex hull of the projected surface points,
//! resampled uniformly by arc length.

use nalgebra::{Isometry3, Point2, Point3};

use crate::objects::{ConvexShape, ObjectModel, Primitive};

/// Points on a round primitive's rim per full turn.
const RIM_POINTS: usize = 48;

/// Surface points of every piece of `model` in the object frame whose convex hull is the
/// object's convex hull (exact for boxes and hulls, rims of 48 points for round shapes).
pub fn surface_points(model: &ObjectModel) -> Vec<Point3<f64>> {
    let mut out = Vec::new();
    let ring = |out: &mut Vec<Point3<f64>>, pose: &Isometry3<f64>, r: f64, z: f64| {
        for k in 0..RIM_POINTS {
            let a = std::f64::consts::TAU * k as f64 / RIM_POINTS as f64;
            out.push(pose * Point3::new(r * a.cos(), r * a.sin(), z));
        }
    };
    for piece in &model.pieces {
        let pose = &piece.pose;
        match &piece.shape {
            ConvexShape::Primitive(p) => match *p {
                Primitive::Cuboid { half_extents: h } => {
                    for i in 0..8 {
                        let s = |bit: usize| if i & bit == 0 { -1.0 } else { 1.0 };
                        out.push(pose * Point3::new(s(1) * h.x, s(2) * h.y, s(4) * h.z));
                    }
                }
                Primitive::Cylinder {
                    radius,
                    half_height,
                } => {
                    ring(&mut out, pose, radius, -half_height);
                    ring(&mut out, pose, radius, half_height);
                }
                Primitive::Sphere { radius } => {
                    ring(&mut out, pose, radius, 0.0);
                    out.push(pose * Point3::new(0.0, 0.0, radius));
                    out.push(pose * Point3::new(0.0, 0.0, -radius));
                }
                Primitive::Capsule {
                    radius,
                    half_height,
                } => {
                    ring(&mut out, pose, radius, -half_height);
                    ring(&mut out, pose, radius, half_height);
                    out.push(pose * Point3::new(0.0, 0.0, half_height + radius));
                    out.push(pose * Point3::new(0.0, 0.0, -half_height - radius));
                }
            },
            ConvexShape::Hull(h) => out.extend(h.vertices.iter().map(|v| pose * v)),
        }
    }
    out
}

fn cross(o: &Point2<f64>, a: &Point2<f64>, b: &Point2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Counter-clockwise convex hull of 2-D points (Andrew's monotone chain); collinear points are
/// dropped. Fewer than three distinct points come back as they are (deduplicated).
pub fn convex_hull_2d(points: &[Point2<f64>]) -> Vec<Point2<f64>> {
    let mut p: Vec<Point2<f64>> = points
        .iter()
        .copied()
        .filter(|q| q.x.is_finite() && q.y.is_finite())
        .collect();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup_by(|a, b| (a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12);
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<Point2<f64>> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Point2<f64>>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2
                && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

/// `n` points spaced evenly by arc length along the closed polygon `polygon`, starting at its
/// vertex of largest x (smallest y among ties) and running counter-clockwise. A polygon of
/// fewer than two vertices repeats its point (or the origin) `n` times.
pub fn resample_closed(polygon: &[Point2<f64>], n: usize) -> Vec<Point2<f64>> {
    if n == 0 {
        return Vec::new();
    }
    if polygon.len() < 2 {
        let p = polygon.first().copied().unwrap_or_else(Point2::origin);
        return vec![p; n];
    }
    let start = polygon
        .iter()
        .enumerate()
        .max_by(|(_, a), (_, b)| a.x.total_cmp(&b.x).then(b.y.total_cmp(&a.y)))
        .map(|(i, _)| i)
        .unwrap_or(0);
    let m = polygon.len();
    let vertex = |i: usize| polygon[(start + i) % m];
    let lengths: Vec<f64> = (0..m).map(|i| (vertex(i + 1) - vertex(i)).norm()).collect();
    let total: f64 = lengths.iter().sum();
    if total <= 0.0 {
        return vec![vertex(0); n];
    }
    let mut out = Vec::with_capacity(n);
    let (mut edge, mut walked) = (0usize, 0.0);
    for k in 0..n {
        let s = total * k as f64 / n as f64;
        while edge + 1 < m && walked + lengths[edge] < s {
            walked += lengths[edge];
            edge += 1;
        }
        let t = if lengths[edge] > 0.0 {
            ((s - walked) / lengths[edge]).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (vertex(edge), vertex(edge + 1));
        out.push(a + (b - a) * t);
    }
    out
}

/// The outline of an object whose surface points (object frame) are `points`, posed at
/// `pose`: `n` points in world x, y.
pub fn outline(points: &[Point3<f64>], pose: &Isometry3<f64>, n: usize) -> Vec<Point2<f64>> {
    let projected: Vec<Point2<f64>> = points
        .iter()
        .map(|p| {
            let w = pose * p;
            Point2::new(w.x, w.y)
        })
        .collect();
    resample_closed(&convex_hull_2d(&projected), n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_outline_is_evenly_spaced_on_the_edges() {
        let pts: Vec<Point2<f64>> = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.5, 0.5)]
            .iter()
            .map(|&(x, y)| Point2::new(x, y))
            .collect();
        let hull = convex_hull_2d(&pts);
        assert_eq!(hull.len(), 4);
        let r = resample_closed(&hull, 8);
        assert_eq!(r.len(), 8);
        for w in r.windows(2) {
            assert!(((w[1] - w[0]).norm() - 0.5).abs() < 1e-12, "{w:?}");
        }
        for p in &r {
            let on_edge = p.x.abs() < 1e-12
                || (p.x - 1.0).abs() < 1e-12
                || p.y.abs() < 1e-12
                || (p.y - 1.0).abs() < 1e-12;
            assert!(on_edge, "{p}");
        }
        // Counter-clockwise: positive signed area.
        let area: f64 = (0..r.len())
            .map(|i| {
                let (a, b) = (r[i], r[(i + 1) % r.len()]);
                a.x * b.y - b.x * a.y
            })
            .sum();
        assert!(area > 0.0);
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        assert_eq!(resample_closed(&[], 3).len(), 3);
        assert_eq!(
            resample_closed(&[Point2::new(1.0, 2.0)], 2)[1],
            Point2::new(1.0, 2.0)
        );
        assert!(resample_closed(&[Point2::new(1.0, 2.0)], 0).is_empty());
        let line = [
            Point2::new(0.0, 0.0),
            Point2::new(1.0, 0.0),
            Point2::new(2.0, 0.0),
        ];
        assert_eq!(convex_hull_2d(&line).len(), 2);
    }
}
