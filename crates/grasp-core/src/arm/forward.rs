use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use super::error::{ensure_finite, KinematicsError};
use super::model::{ArmModel, Joints, JOINT_COUNT};
use super::trig;

/// Rotation part of one DH transform, `Rz(q) Rx(alpha)`, given `(sin q, cos q)` and
/// `(sin alpha, cos alpha)`.
#[inline]
pub(crate) fn dh_rotation_sc((sq, cq): (f64, f64), (sa, ca): (f64, f64)) -> Matrix3<f64> {
    Matrix3::new(cq, -sq * ca, sq * sa, sq, cq * ca, -cq * sa, 0.0, sa, ca)
}

/// `R_0^3` for joints 1 to 3 given as (sin, cos), written out for the chain's twists
/// alpha1..alpha3 = (-pi/2, pi/2, pi/2).
///
/// Why written out: the IK builds it on every solve, and the product of three
/// [`dh_rotation_sc`] multiplies by the twists' sines and cosines (+-1 and 0) 54 times, which
/// the compiler cannot drop. The two agree to rounding (a test holds them to 1e-15).
#[inline(always)]
pub(crate) fn shoulder_rotation_sc(
    (s1, c1): (f64, f64),
    (s2, c2): (f64, f64),
    (s3, c3): (f64, f64),
) -> Matrix3<f64> {
    let (c1c2, s1c2) = (c1 * c2, s1 * c2);
    Matrix3::new(
        c1c2 * c3 - s1 * s3,
        c1 * s2,
        c1c2 * s3 + s1 * c3,
        s1c2 * c3 + c1 * s3,
        s1 * s2,
        s1c2 * s3 - c1 * c3,
        -s2 * c3,
        c2,
        -s2 * s3,
    )
}

/// The elbow's z axis in frame 3, column 2 of `R_3^4` for alpha4 = -pi/2: `(-sin q4, cos q4,
/// 0)`. Columns 0 and 1 are `(cos q4, sin q4, 0)` and `(0, 0, -1)`.
#[inline(always)]
pub(crate) fn elbow_axis_sc((s4, c4): (f64, f64)) -> Vector3<f64> {
    Vector3::new(-s4, c4, 0.0)
}

/// Every frame of the chain for one joint vector, in the base frame.
///
/// `origins[i]` and `rotations[i]` are frame `i + 1` of the DH table (frame 7 is the flange),
/// so `rotations[i].column(2)` is the axis of joint `i + 2` and the axis of joint 1 is base Z.
#[derive(Debug, Clone)]
pub struct JointFrames {
    /// Frame origins 1..7.
    pub origins: [Vector3<f64>; JOINT_COUNT],
    /// Frame orientations 1..7.
    pub rotations: [Matrix3<f64>; JOINT_COUNT],
}

impl JointFrames {
    /// Axis of joint `joint` (0-based) in the base frame.
    pub fn axis(&self, joint: usize) -> Vector3<f64> {
        if joint == 0 {
            Vector3::z()
        } else {
            self.rotations[joint - 1].column(2).into_owned()
        }
    }

    /// Point on the axis of joint `joint` (0-based).
    pub fn axis_point(&self, joint: usize) -> Vector3<f64> {
        if joint == 0 {
            Vector3::zeros()
        } else {
            self.origins[joint - 1]
        }
    }

    /// Flange pose.
    pub fn flange(&self) -> Isometry3<f64> {
        isometry(&self.rotations[6], &self.origins[6])
    }
}

pub(crate) fn isometry(r: &Matrix3<f64>, p: &Vector3<f64>) -> Isometry3<f64> {
    let rotation =
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*r));
    Isometry3::from_parts(Translation3::from(*p), rotation)
}

impl ArmModel {
    /// All DH frames for `q` (no limit check: any finite angles are accepted).
    pub fn joint_frames(&self, q: &Joints) -> Result<JointFrames, KinematicsError> {
        ensure_finite("joints", q)?;
        Ok(self.joint_frames_unchecked(q))
    }

    pub(crate) fn joint_frames_unchecked(&self, q: &Joints) -> JointFrames {
        let d = self.dh_offsets();
        let mut origins = [Vector3::zeros(); JOINT_COUNT];
        let mut rotations = [Matrix3::identity(); JOINT_COUNT];
        let mut r = Matrix3::identity();
        let mut p = Vector3::zeros();
        for i in 0..JOINT_COUNT {
            // T_i = Rz(q) Tz(d) Rx(alpha): the offset is along the z axis before the twist.
            p += r.column(2) * d[i];
            r *= dh_rotation_sc(trig::sin_cos(q[i]), self.twist_trig(i));
            origins[i] = p;
            rotations[i] = r;
        }
        JointFrames { origins, rotations }
    }

    /// Flange rotation and position for `q`, without validation (hot paths).
    pub(crate) fn flange_unchecked(&self, q: &Joints) -> (Matrix3<f64>, Vector3<f64>) {
        let frames = self.joint_frames_unchecked(q);
        (frames.rotations[6], frames.origins[6])
    }

    /// Flange pose in the base frame (thesis eqs. 4.3.3 and 4.3.4).
    pub fn flange_pose(&self, q: &Joints) -> Result<Isometry3<f64>, KinematicsError> {
        Ok(self.joint_frames(q)?.flange())
    }

    /// Tool pose in the base frame: the flange pose composed with the tool transform.
    pub fn tool_pose(&self, q: &Joints) -> Result<Isometry3<f64>, KinematicsError> {
        Ok(self.flange_pose(q)? * self.tool())
    }

    /// Shoulder centre (intersection of axes 1 and 2) in the base frame.
    pub fn shoulder_position(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.parameters().base_to_shoulder)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_out_rotations_equal_the_dh_products() {
        use rand::{RngExt, SeedableRng};
        let arm = ArmModel::iiwa14();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..10_000 {
            let q: [f64; 4] = std::array::from_fn(|_| rng.random_range(-4.0..4.0));
            let t = q.map(f64::sin_cos);
            let generic = dh_rotation_sc(t[0], arm.twist_trig(0))
                * dh_rotation_sc(t[1], arm.twist_trig(1))
                * dh_rotation_sc(t[2], arm.twist_trig(2));
            let written = shoulder_rotation_sc(t[0], t[1], t[2]);
            assert!((generic - written).amax() < 1e-15, "{q:?}");
            let r34 = dh_rotation_sc(t[3], arm.twist_trig(3));
            assert!((r34.column(2) - elbow_axis_sc(t[3])).amax() < 1e-15);
            let (s4, c4) = t[3];
            assert!((r34.column(0) - Vector3::new(c4, s4, 0.0)).amax() < 1e-15);
            assert!((r34.column(1) - Vector3::new(0.0, 0.0, -1.0)).amax() < 1e-15);
        }
    }

    #[test]
    fn zero_configuration_is_straight_up() {
        let arm = ArmModel::iiwa14();
        let flange = arm.flange_pose(&[0.0; 7]).unwrap();
        let expected = 0.360 + 0.420 + 0.400 + 0.126;
        assert!((flange.translation.vector - Vector3::new(0.0, 0.0, expected)).norm() < 1e-15);
        let tool = arm.tool_pose(&[0.0; 7]).unwrap();
        assert!((tool.translation.z - expected - 0.150).abs() < 1e-15);
    }

    #[test]
    fn rejects_non_finite_joints() {
        let arm = ArmModel::iiwa14();
        let mut q = [0.0; 7];
        q[4] = f64::INFINITY;
        let err = arm.flange_pose(&q).unwrap_err().to_string();
        assert!(err.contains("joints[4]"), "{err}");
    }
}
