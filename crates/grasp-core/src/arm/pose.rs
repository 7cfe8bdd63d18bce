use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};

use super::error::KinematicsError;

/// Largest deviation from orthonormality accepted in a rotation matrix given by a user.
pub const ORTHONORMALITY_TOLERANCE: f64 = 1e-6;

/// Converts a homogeneous 4x4 matrix into a pose, checking that it is one.
///
/// The rotation block must be orthonormal with determinant +1 (to
/// `ORTHONORMALITY_TOLERANCE`), the bottom row must be `[0, 0, 0, 1]` and every element finite.
/// The rotation is re-orthonormalised, so rounding in the input does not leak into the result.
pub fn pose_from_matrix(m: &Matrix4<f64>) -> Result<Isometry3<f64>, KinematicsError> {
    if let Some(i) = m.iter().position(|v| !v.is_finite()) {
        // nalgebra stores column-major: element i is at row i % 4, column i / 4.
        return Err(KinematicsError::not_finite(
            format!("pose[{}, {}]", i % 4, i / 4),
            m[i],
        ));
    }
    let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)]];
    if bottom != [0.0, 0.0, 0.0, 1.0] {
        return Err(KinematicsError::InvalidInput {
            field: "pose[3, :]".into(),
            value: format!("{bottom:?}"),
            expected: "[0, 0, 0, 1]".into(),
        });
    }
    let r: Matrix3<f64> = m.fixed_view::<3, 3>(0, 0).into_owned();
    let deviation = (r.transpose() * r - Matrix3::identity()).abs().max();
    if deviation > ORTHONORMALITY_TOLERANCE {
        return Err(KinematicsError::InvalidInput {
            field: "pose rotation".into(),
            value: format!("max |R^T R - I| = {deviation:.3e}"),
            expected: format!(
                "an orthonormal matrix (deviation <= {ORTHONORMALITY_TOLERANCE:.0e})"
            ),
        });
    }
    let det = r.determinant();
    if det < 0.0 {
        return Err(KinematicsError::InvalidInput {
            field: "pose rotation".into(),
            value: format!("determinant {det:.6}"),
            expected: "a proper rotation (determinant +1), not a reflection".into(),
        });
    }
    let rotation = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    Ok(Isometry3::from_parts(
        Translation3::new(m[(0, 3)], m[(1, 3)], m[(2, 3)]),
        rotation,
    ))
}

/// The homogeneous 4x4 matrix of a pose.
pub fn pose_to_matrix(pose: &Isometry3<f64>) -> Matrix4<f64> {
    pose.to_homogeneous()
}

/// Roll, pitch and yaw (XYZ fixed-axis angles, `R = Rz(yaw) Ry(pitch) Rx(roll)`), radians.
pub fn roll_pitch_yaw(pose: &Isometry3<f64>) -> [f64; 3] {
    let (roll, pitch, yaw) = pose.rotation.euler_angles();
    [roll, pitch, yaw]
}

/// A tool pose pointing straight down (tool Z along world -Z), turned by `yaw` about world Z.
///
/// This is the only orientation the grasping task uses: the gripper always looks at the table.
/// Yaw 0 is the orientation the arm reaches in its own vertical plane with q1 = q3 = q5 =
/// q7 = 0 (the down-pointing tool turned half a turn about base Y), so that yaw 0 keeps joint
/// 7 in the middle of its range.
pub fn tool_down_pose(position: Vector3<f64>, yaw: f64) -> Isometry3<f64> {
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI);
    let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
    Isometry3::from_parts(Translation3::from(position), spin * down)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matrix_round_trip() {
        let pose = tool_down_pose(Vector3::new(0.5, -0.1, 0.3), 0.7);
        let back = pose_from_matrix(&pose_to_matrix(&pose)).unwrap();
        assert!((back.to_homogeneous() - pose.to_homogeneous()).abs().max() < 1e-15);
    }

    #[test]
    fn rejects_bad_matrices() {
        let mut m = Matrix4::identity();
        m[(0, 1)] = 0.1;
        assert!(matches!(
            pose_from_matrix(&m),
            Err(KinematicsError::InvalidInput { .. })
        ));
        let mut m = Matrix4::identity();
        m[(0, 0)] = -1.0;
        let err = pose_from_matrix(&m).unwrap_err().to_string();
        assert!(err.contains("reflection"), "{err}");
        let mut m = Matrix4::identity();
        m[(1, 3)] = f64::NAN;
        let err = pose_from_matrix(&m).unwrap_err().to_string();
        assert!(err.contains("pose[1, 3]"), "{err}");
        let mut m = Matrix4::identity();
        m[(3, 0)] = 1.0;
        assert!(pose_from_matrix(&m).is_err());
    }

    #[test]
    fn tool_down_points_down() {
        let pose = tool_down_pose(Vector3::zeros(), 0.3);
        let z = pose.rotation * Vector3::z();
        assert!((z + Vector3::z()).norm() < 1e-15);
    }
}
