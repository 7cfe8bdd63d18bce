//! Grasp quality from real contact points: the thesis's centroid score (Algorithm 6) and the
//! Ferrari-Canny epsilon (L1) with linearised friction cones.

use nalgebra::{SVector, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// One contact of the hand on the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspContact {
    /// Contact point, world frame, m.
    pub point: Vector3<f64>,
    /// Unit normal pointing into the object (the direction the finger pushes), world frame.
    pub normal: Vector3<f64>,
    /// Normal force, N.
    pub force: f64,
}

/// Algorithm 6: with `d` the distance between the contact centroid and the object's centre
/// of mass and `h` the object height, `1 - 2 d / h` if `d < h / 2`, else 0; 0 without
/// contacts or for a non-positive height.
pub fn centroid_score(contacts: &[GraspContact], center_of_mass: &Vector3<f64>, h: f64) -> f64 {
    if contacts.is_empty() || h.is_nan() || h <= 0.0 {
        return 0.0;
    }
    let centroid = contacts.iter().map(|c| c.point).sum::<Vector3<f64>>() / contacts.len() as f64;
    let d = (centroid - center_of_mass).norm();
    if d < h / 2.0 {
        1.0 - 2.0 * d / h
    } else {
        0.0
    }
}

type Wrench = SVector<f64, 6>;

/// Edges of each linearised friction cone.
pub const CONE_EDGES: usize = 8;
/// Directions sampled on the unit 6-sphere before the local refinement.
const DIRECTIONS: usize = 2048;
/// Best sampled directions refined by projected subgradient descent.
const REFINED: usize = 8;

/// The Ferrari-Canny epsilon quality (L1 metric: the grasp wrench space is the convex hull
/// of the primitive wrenches of unit normal force): the radius of the largest origin-centred
/// ball inside it, 0 when the origin is outside (not force closure).
///
/// Each friction cone (coefficient `friction`) is linearised with [`CONE_EDGES`] edges;
/// torques are divided by `torque_radius` (m; usually the largest distance from the centre of
/// mass to the object surface) so forces and torques compare. The radius is
/// `min over unit u of max_i u . w_i` (0 when the wrenches span fewer than six dimensions);
/// it is found by sampling 2048 fixed pseudo-random
/// directions and refining the best eight by projected subgradient descent. The sampled
/// minimum is an upper bound that the refinement tightens towards the true value.
pub fn ferrari_canny_l1(
    contacts: &[GraspContact],
    center_of_mass: &Vector3<f64>,
    friction: f64,
    torque_radius: f64,
) -> f64 {
    let valid = torque_radius > 0.0 && friction >= 0.0;
    if contacts.len() < 2 || !valid {
        return 0.0;
    }
    let mut wrenches: Vec<Wrench> = Vec::with_capacity(contacts.len() * CONE_EDGES);
    for c in contacts {
        let n = c.normal.normalize();
        if !n.iter().all(|v| v.is_finite()) {
            continue;
        }
        let helper = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let t1 = n.cross(&helper).normalize();
        let t2 = n.cross(&t1);
        let r = c.point - center_of_mass;
        for k in 0..CONE_EDGES {
            let a = std::f64::consts::TAU * k as f64 / CONE_EDGES as f64;
            let f = n + friction * (a.cos() * t1 + a.sin() * t2);
            let tau = r.cross(&f) / torque_radius;
            wrenches.push(Wrench::from_column_slice(&[
                f.x, f.y, f.z, tau.x, tau.y, tau.z,
            ]));
        }
    }
    if wrenches.is_empty() {
        return 0.0;
    }
    // A wrench set that spans fewer than six dimensions (e.g. frictionless contacts, which
    // resist no torque about their common axes) has a flat hull: no ball fits, epsilon 0.
    // Direction sampling alone would only approach that from above.
    let gram = wrenches
        .iter()
        .fold(nalgebra::SMatrix::<f64, 6, 6>::zeros(), |g, w| {
            g + w * w.transpose()
        });
    let eigen = gram.symmetric_eigen().eigenvalues;
    let largest = eigen.iter().fold(0.0f64, |a, &b| a.max(b.abs()));
    if eigen.iter().any(|&v| v <= 1e-10 * largest) {
        return 0.0;
    }
    let support = |u: &Wrench| -> (f64, usize) {
        let mut best = (f64::NEG_INFINITY, 0);
        for (i, w) in wrenches.iter().enumerate() {
            let v = u.dot(w);
            if v > best.0 {
                best = (v, i);
            }
        }
        best
    };
    // A fixed seed: the same contacts always give the same epsilon.
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed);
    let mut candidates: Vec<(f64, Wrench)> = (0..DIRECTIONS)
        .filter_map(|_| {
            let u = Wrench::from_fn(|_, _| gaussian(&mut rng));
            let norm = u.norm();
            (norm > 1e-9).then(|| {
                let u = u / norm;
                (support(&u).0, u)
            })
        })
        .collect();
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best = candidates.first().map(|c| c.0).unwrap_or(0.0);
    for (value, start) in candidates.into_iter().take(REFINED) {
        let mut u = start;
        let mut current = value;
        let mut step = 0.1;
        for _ in 0..200 {
            let (_, i) = support(&u);
            let g = wrenches[i] - u * u.dot(&wrenches[i]);
            let gn = g.norm();
            if gn < 1e-12 {
                break;
            }
            let trial = (u - g * (step / gn)).normalize();
            let v = support(&trial).0;
            if v < current {
                u = trial;
                current = v;
            } else {
                step *= 0.5;
                if step < 1e-6 {
                    break;
                }
            }
        }
        best = best.min(current);
    }
    best.max(0.0)
}

/// A standard normal sample (Box-Muller), enough for direction sampling.
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact(p: [f64; 3], n: [f64; 3]) -> GraspContact {
        GraspContact {
            point: Vector3::from(p),
            normal: Vector3::from(n),
            force: 1.0,
        }
    }

    /// One contact at the centre of each face of a 60 mm cube, pushing inwards.
    fn face_contacts() -> Vec<GraspContact> {
        (0..3)
            .flat_map(|axis| {
                [1.0, -1.0].map(|s| {
                    let mut p = [0.0; 3];
                    p[axis] = 0.03 * s;
                    let mut n = [0.0; 3];
                    n[axis] = -s;
                    contact(p, n)
                })
            })
            .collect()
    }

    #[test]
    fn centroid_score_follows_algorithm_6() {
        let com = Vector3::new(0.0, 0.0, 0.05);
        let pinch = [
            contact([0.03, 0.0, 0.05], [-1.0, 0.0, 0.0]),
            contact([-0.03, 0.0, 0.05], [1.0, 0.0, 0.0]),
        ];
        assert!((centroid_score(&pinch, &com, 0.1) - 1.0).abs() < 1e-12);
        let high = [contact([0.0, 0.0, 0.075], [0.0, 0.0, -1.0])];
        assert!((centroid_score(&high, &com, 0.1) - 0.5).abs() < 1e-12);
        let far = [contact([0.0, 0.0, 0.2], [0.0, 0.0, -1.0])];
        assert_eq!(centroid_score(&far, &com, 0.1), 0.0);
        assert_eq!(centroid_score(&[], &com, 0.1), 0.0);
    }

    #[test]
    fn epsilon_is_zero_without_force_closure_and_positive_with_it() {
        let com = Vector3::zeros();
        // Two frictionless opposite contacts: no closure (no resistance along y).
        let two = [
            contact([0.03, 0.0, 0.0], [-1.0, 0.0, 0.0]),
            contact([-0.03, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ];
        assert!(ferrari_canny_l1(&two, &com, 0.0, 0.03) < 1e-9);
        // One-sided pushes never close.
        let one_side = [
            contact([0.03, 0.01, 0.0], [-1.0, 0.0, 0.0]),
            contact([0.03, -0.01, 0.0], [-1.0, 0.0, 0.0]),
        ];
        assert!(ferrari_canny_l1(&one_side, &com, 0.5, 0.03) < 1e-9);
        // Six faces of a cube with friction: closure.
        let cube = face_contacts();
        let e = ferrari_canny_l1(&cube, &com, 0.5, 0.03);
        assert!(e > 0.05, "{e}");
        // More friction can only help.
        assert!(ferrari_canny_l1(&cube, &com, 1.0, 0.03) >= e - 1e-6);
    }

    /// Six frictionless face-centre contacts of a cube: the force part of the wrench space
    /// is the octahedron of the six unit normals but the torques are all zero, so the hull is
    /// flat in torque space and epsilon is 0; a frictionless three-axis grasp never resists a
    /// pure torque.
    #[test]
    fn epsilon_needs_torque_resistance() {
        let com = Vector3::zeros();
        let cube = face_contacts();
        assert!(ferrari_canny_l1(&cube, &com, 0.0, 0.03) < 1e-9);
    }
}
