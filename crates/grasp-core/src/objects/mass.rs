//! Rigid-body mass properties and their combination.

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// Mass, centre of mass and inertia tensor of a rigid body.
///
/// The inertia tensor is taken about the centre of mass, in the axes of the frame the centre of
/// mass is expressed in (not the principal axes), in kg m^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Mass in kg.
    pub mass: f64,
    /// Centre of mass in the body frame, in m.
    pub center_of_mass: Point3<f64>,
    /// Inertia tensor about the centre of mass, body-frame axes, in kg m^2.
    pub inertia: Matrix3<f64>,
}

impl MassProperties {
    /// A body without mass, the neutral element of [`MassProperties::combine`].
    pub fn zero() -> Self {
        Self {
            mass: 0.0,
            center_of_mass: Point3::origin(),
            inertia: Matrix3::zeros(),
        }
    }

    /// The same body with every mass (and so every inertia) multiplied by `factor`.
    ///
    /// Used to turn unit-density figures into real ones: the geometry functions return the
    /// properties for a density of 1 kg/m^3, whose mass equals the volume.
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            mass: self.mass * factor,
            center_of_mass: self.center_of_mass,
            inertia: self.inertia * factor,
        }
    }

    /// The same body seen from a frame in which the body frame has the pose `pose`.
    ///
    /// The centre of mass is moved, the tensor rotated (`R I R^T`); the mass is unchanged.
    pub fn transformed(&self, pose: &Isometry3<f64>) -> Self {
        let r = pose.rotation.to_rotation_matrix();
        let r = r.matrix();
        Self {
            mass: self.mass,
            center_of_mass: pose * self.center_of_mass,
            inertia: r * self.inertia * r.transpose(),
        }
    }

    /// The inertia tensor about an arbitrary point (parallel-axis theorem).
    pub fn inertia_about(&self, point: &Point3<f64>) -> Matrix3<f64> {
        let d: Vector3<f64> = self.center_of_mass - point;
        self.inertia + parallel_axis(self.mass, &d)
    }

    /// Combines two bodies rigidly attached in the same frame.
    pub fn combine(&self, other: &Self) -> Self {
        let mass = self.mass + other.mass;
        if mass <= 0.0 {
            return Self::zero();
        }
        let com = Point3::from(
            (self.center_of_mass.coords * self.mass + other.center_of_mass.coords * other.mass)
                / mass,
        );
        Self {
            mass,
            center_of_mass: com,
            inertia: self.inertia_about(&com) + other.inertia_about(&com),
        }
    }

    /// Combines any number of bodies expressed in the same frame.
    pub fn sum<'a>(parts: impl IntoIterator<Item = &'a MassProperties>) -> Self {
        parts
            .into_iter()
            .fold(Self::zero(), |acc, part| acc.combine(part))
    }

    /// Principal moments of inertia (kg m^2), in ascending order.
    pub fn principal_moments(&self) -> [f64; 3] {
        let eig = self.inertia.symmetric_eigenvalues();
        let mut m = [eig[0], eig[1], eig[2]];
        m.sort_by(f64::total_cmp);
        m
    }

    /// Whether the body is physically meaningful: positive finite mass, finite centre of mass
    /// and a symmetric positive semi-definite tensor obeying the triangle inequality of the
    /// principal moments (within a relative tolerance for round-off).
    pub fn is_physical(&self) -> bool {
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return false;
        }
        if !self.center_of_mass.coords.iter().all(|v| v.is_finite())
            || !self.inertia.iter().all(|v| v.is_finite())
        {
            return false;
        }
        let scale = self.inertia.abs().max().max(f64::MIN_POSITIVE);
        if (self.inertia - self.inertia.transpose()).abs().max() > 1e-9 * scale {
            return false;
        }
        let [a, b, c] = self.principal_moments();
        let tol = 1e-9 * scale;
        a >= -tol && a + b + tol >= c
    }
}

/// The parallel-axis term `m (|d|^2 E - d d^T)` that moves a tensor from the centre of mass to
/// a point at offset `-d`.
pub(crate) fn parallel_axis(mass: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
}

/// Accumulates unit-density mass properties of a closed, outward-oriented triangle surface by
/// the divergence theorem: each triangle spans a signed tetrahedron with a reference point.
///
/// Signed contributions cancel exactly for any closed surface, so the reference point only
/// affects round-off; the centroid of the vertices keeps the terms small.
pub(crate) fn surface_mass_properties(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
) -> MassProperties {
    if vertices.is_empty() {
        return MassProperties::zero();
    }
    let reference = Point3::from(
        vertices
            .iter()
            .fold(Vector3::zeros(), |acc, v| acc + v.coords)
            / vertices.len() as f64,
    );
    let mut volume = 0.0;
    let mut first = Vector3::zeros();
    // Second moment of volume about the reference point: integral of x x^T dV.
    let mut second = Matrix3::zeros();
    for t in triangles {
        let fetch = |i: u32| vertices.get(i as usize).map(|p| p - reference);
        let (Some(a), Some(b), Some(c)) = (fetch(t[0]), fetch(t[1]), fetch(t[2])) else {
            continue;
        };
        let v = a.dot(&b.cross(&c)) / 6.0;
        volume += v;
        let s = a + b + c;
        first += s * (v / 4.0);
        // Closed form for the tetrahedron (0, a, b, c):
        // integral x x^T dV = V/20 (a a^T + b b^T + c c^T + s s^T).
        second += (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose())
            * (v / 20.0);
    }
    if volume == 0.0 {
        return MassProperties {
            mass: 0.0,
            center_of_mass: reference,
            inertia: Matrix3::zeros(),
        };
    }
    let c = first / volume;
    // Second moment about the centre of mass, then the inertia tensor tr(C) E - C.
    let second_com = second - c * c.transpose() * volume;
    let inertia = Matrix3::identity() * second_com.trace() - second_com;
    MassProperties {
        mass: volume,
        center_of_mass: reference + c,
        inertia,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, UnitQuaternion};

    fn approx(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + b.abs())
    }

    #[test]
    fn combining_two_point_like_masses_gives_the_dumbbell_tensor() {
        let point = MassProperties {
            mass: 2.0,
            center_of_mass: Point3::new(1.0, 0.0, 0.0),
            inertia: Matrix3::zeros(),
        };
        let other = MassProperties {
            center_of_mass: Point3::new(-1.0, 0.0, 0.0),
            ..point
        };
        let both = point.combine(&other);
        assert!(approx(both.mass, 4.0, 1e-15));
        assert!(both.center_of_mass.coords.norm() < 1e-15);
        // Two 2 kg masses at distance 1 m from the y and z axes.
        assert!(approx(both.inertia[(1, 1)], 4.0, 1e-15));
        assert!(approx(both.inertia[(2, 2)], 4.0, 1e-15));
        assert!(both.inertia[(0, 0)].abs() < 1e-15);
    }

    #[test]
    fn transforming_rotates_the_tensor_and_moves_the_centre() {
        let body = MassProperties {
            mass: 1.0,
            center_of_mass: Point3::new(0.1, 0.0, 0.0),
            inertia: Matrix3::from_diagonal(&Vector3::new(1.0, 2.0, 3.0)),
        };
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
        );
        let moved = body.transformed(&pose);
        assert!((moved.center_of_mass - Point3::new(0.0, 0.1, 1.0)).norm() < 1e-15);
        assert!(approx(moved.inertia[(0, 0)], 2.0, 1e-14));
        assert!(approx(moved.inertia[(1, 1)], 1.0, 1e-14));
        assert!(approx(moved.inertia[(2, 2)], 3.0, 1e-14));
        assert!(moved.is_physical());
    }

    #[test]
    fn a_negative_tensor_is_not_physical() {
        let body = MassProperties {
            mass: 1.0,
            center_of_mass: Point3::origin(),
            inertia: Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0)),
        };
        assert!(!body.is_physical(), "violates the triangle inequality");
        assert!(!MassProperties::zero().is_physical());
    }
}
