//! Conversions between the f64 nalgebra types of the kinematics and Rapier's f32 glam types.
//!
//! Kinematics and planning stay in f64; only the physics runs in f32, so every crossing goes
//! through these functions and nowhere else.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::math::{Pose, Rotation, Vector};

/// nalgebra f64 vector to a Rapier vector.
pub fn vector_to_rapier(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// Rapier vector to a nalgebra f64 vector.
pub fn vector_from_rapier(v: Vector) -> Vector3<f64> {
    Vector3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

/// nalgebra f64 rotation to a Rapier rotation (renormalised after the f32 rounding, because
/// Rapier assumes unit quaternions).
pub fn rotation_to_rapier(q: &UnitQuaternion<f64>) -> Rotation {
    let c = q.quaternion().coords;
    Rotation::from_xyzw(c.x as f32, c.y as f32, c.z as f32, c.w as f32).normalize()
}

/// Rapier rotation to a nalgebra f64 rotation.
pub fn rotation_from_rapier(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        f64::from(q.w),
        f64::from(q.x),
        f64::from(q.y),
        f64::from(q.z),
    ))
}

/// nalgebra f64 isometry to a Rapier pose.
pub fn pose_to_rapier(p: &Isometry3<f64>) -> Pose {
    Pose::from_parts(
        vector_to_rapier(&p.translation.vector),
        rotation_to_rapier(&p.rotation),
    )
}

/// Rapier pose to a nalgebra f64 isometry.
pub fn pose_from_rapier(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vector_from_rapier(p.translation)),
        rotation_from_rapier(p.rotation),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_f32_accurate() {
        let p = Isometry3::new(Vector3::new(0.6, -0.1, 0.3), Vector3::new(0.3, -1.2, 2.0));
        let back = pose_from_rapier(&pose_to_rapier(&p));
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-7);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-6);
    }
}
