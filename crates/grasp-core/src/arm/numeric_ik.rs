//! Generic numerical inverse kinematics: Levenberg-Marquardt on the geometric Jacobian.
//!
//! This solver knows nothing about the S-R-S structure of the arm; it treats the chain as seven
//! revolute joints and iterates on the 6-D pose error. It is the baseline the analytic
//! arm-angle solver ([`ArmModel::solve`]) is benchmarked against (see
//! `grasp_tools::benchmark::ik`), and a fallback for tools or chains without a closed form.
//!
//! One iteration:
//!
//! 1. forward kinematics of the current joints, tool pose `(R, p)`;
//! 2. error `e = [p_target - p; log(R_target R^T)]` (position in metres, rotation as the
//!    axis-angle vector in radians, both in the base frame);
//! 3. geometric Jacobian `J = [z_j x (p - p_j); z_j]` for every joint `j`;
//! 4. damped step `dq = J^T (J J^T + lambda I)^-1 e` (the 6x6 form of
//!    `(J^T J + lambda I)^-1 J^T e`), clamped into the joint limits;
//! 5. Nielsen's damping update: accept the step when the error drops and shrink `lambda` by the
//!    gain ratio, otherwise reject it and grow `lambda` geometrically.
//!
//! It stops when both error norms are at most [`LmOptions::tolerance`], when the iteration
//! budget is spent, or when the damping blows up (no step within the limits reduces the error).

use nalgebra::{Isometry3, Matrix3, Matrix6, SMatrix, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use super::error::{ensure_finite, KinematicsError};
use super::forward::JointFrames;
use super::model::{ArmModel, Joints, JOINT_COUNT};
use super::trig;

/// 6 x 7 geometric Jacobian (rows: linear velocity, then angular velocity).
type Jacobian = SMatrix<f64, 6, JOINT_COUNT>;

/// Damping above which the solver gives up: no step inside the limits lowers the error.
const MAX_DAMPING: f64 = 1e16;

/// Options of the Levenberg-Marquardt solver ([`ArmModel::ik_numeric`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LmOptions {
    /// Convergence threshold applied to both the position error norm (metres) and the rotation
    /// error angle (radians). Default 1e-10; allowed range [1e-15, 1].
    pub tolerance: f64,
    /// Largest number of iterations (accepted plus rejected steps). Default 200; allowed range
    /// 1..=1_000_000.
    pub max_iterations: usize,
    /// Damping `lambda` of the first step, in squared error units (m^2 or rad^2). Default 1e-3;
    /// allowed range [1e-12, 1e6].
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            tolerance: 1e-10,
            max_iterations: 200,
            initial_damping: 1e-3,
        }
    }
}

impl LmOptions {
    /// Checks every field, naming the first one out of range.
    pub fn validate(&self) -> Result<(), KinematicsError> {
        let invalid = |field: &str, value: String, expected: &str| KinematicsError::InvalidInput {
            field: format!("lm_options.{field}"),
            value,
            expected: expected.into(),
        };
        if !(self.tolerance.is_finite() && (1e-15..=1.0).contains(&self.tolerance)) {
            return Err(invalid(
                "tolerance",
                format!("{}", self.tolerance),
                "a tolerance in [1e-15, 1] (m and rad)",
            ));
        }
        if !(1..=1_000_000).contains(&self.max_iterations) {
            return Err(invalid(
                "max_iterations",
                self.max_iterations.to_string(),
                "an iteration count in 1..=1000000",
            ));
        }
        if !(self.initial_damping.is_finite() && (1e-12..=1e6).contains(&self.initial_damping)) {
            return Err(invalid(
                "initial_damping",
                format!("{}", self.initial_damping),
                "a damping in [1e-12, 1e6]",
            ));
        }
        Ok(())
    }
}

/// Outcome of one numerical IK run ([`ArmModel::ik_numeric`]).
///
/// A run that does not converge is not an error: the result holds the best joints found and
/// their errors, with `converged == false`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LmResult {
    /// Best joints found; always inside the joint limits.
    pub joints: Joints,
    /// Iterations used (accepted plus rejected steps).
    pub iterations: usize,
    /// Norm of the position error at `joints`, metres.
    pub position_error: f64,
    /// Angle of the rotation error at `joints`, radians.
    pub rotation_error: f64,
    /// Whether both errors are at most the tolerance.
    pub converged: bool,
}

/// Rotation vector (axis times angle, angle in [0, pi]) of a rotation matrix: the SO(3) log map.
///
/// Accurate to rounding both near the identity (where it reads the skew part directly) and near
/// a half turn (where it reads the axis from the symmetric part).
pub fn rotation_log(r: &Matrix3<f64>) -> Vector3<f64> {
    // Skew part: sin(theta) * axis; trace: 1 + 2 cos(theta).
    let s = 0.5
        * Vector3::new(
            r[(2, 1)] - r[(1, 2)],
            r[(0, 2)] - r[(2, 0)],
            r[(1, 0)] - r[(0, 1)],
        );
    let cos = (0.5 * (r.trace() - 1.0)).clamp(-1.0, 1.0);
    let sin = s.norm();
    let theta = trig::atan2(sin, cos);
    if cos > -0.9 {
        // theta < ~2.69 rad: sin(theta) is not small unless theta is, and then theta/sin -> 1.
        if sin < 1e-300 {
            return Vector3::zeros();
        }
        return s * (theta / sin);
    }
    // Near a half turn: (R + R^T)/2 - cos I = (1 - cos) a a^T; take its largest column.
    let b = 0.5 * (r + r.transpose()) - Matrix3::identity() * cos;
    let k = (0..3)
        .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
        .unwrap_or(0);
    let column = b.column(k).into_owned();
    let norm = column.norm();
    if norm < 1e-300 {
        return Vector3::zeros();
    }
    let mut axis = column / norm;
    if axis.dot(&s) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

/// Position error norm (metres) and rotation error angle (radians) between two poses.
pub fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let position = (a.translation.vector - b.translation.vector).norm();
    let rotation = a.rotation.angle_to(&b.rotation);
    (position, rotation)
}

/// Tool rotation and position from the chain's frames.
///
/// `#[inline]` here and on [`error_vector`]: both run on every iteration, and whether LLVM
/// inlined them on its own changed with unrelated edits elsewhere in the crate (2.4 % more
/// instructions and 7 % more time per solve when it did not), which moved the benchmark's
/// reference figure.
#[inline]
fn tool_from_frames(
    frames: &JointFrames,
    tool_rotation: &Matrix3<f64>,
    tool_offset: &Vector3<f64>,
) -> (Matrix3<f64>, Vector3<f64>) {
    let flange_rotation = frames.rotations[JOINT_COUNT - 1];
    (
        flange_rotation * tool_rotation,
        frames.origins[JOINT_COUNT - 1] + flange_rotation * tool_offset,
    )
}

/// 6x7 geometric Jacobian of the tool point `position` for the chain's frames: column `j` is
/// `[z_j x (position - p_j); z_j]`.
fn geometric_jacobian(frames: &JointFrames, position: &Vector3<f64>) -> Jacobian {
    let mut jacobian = Jacobian::zeros();
    for j in 0..JOINT_COUNT {
        let z = frames.axis(j);
        let v = z.cross(&(position - frames.axis_point(j)));
        jacobian.fixed_view_mut::<3, 1>(0, j).copy_from(&v);
        jacobian.fixed_view_mut::<3, 1>(3, j).copy_from(&z);
    }
    jacobian
}

/// 6-D error `[p_target - p; log(R_target R^T)]`.
#[inline]
fn error_vector(
    target_rotation: &Matrix3<f64>,
    target_position: &Vector3<f64>,
    rotation: &Matrix3<f64>,
    position: &Vector3<f64>,
) -> Vector6<f64> {
    let dp = target_position - position;
    let dr = rotation_log(&(target_rotation * rotation.transpose()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

fn split_norms(e: &Vector6<f64>) -> (f64, f64) {
    (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm())
}

impl ArmModel {
    /// Position error norm (metres) and rotation error angle (radians, from the SO(3) log map)
    /// of the tool at joints `q` relative to `target`.
    ///
    /// Errors: [`KinematicsError::InvalidInput`] for non-finite joints or target.
    pub fn tool_pose_error(
        &self,
        q: &Joints,
        target: &Isometry3<f64>,
    ) -> Result<(f64, f64), KinematicsError> {
        ensure_finite("joints", q)?;
        let target_rotation = target.rotation.to_rotation_matrix().into_inner();
        let target_position = target.translation.vector;
        ensure_finite("target.translation", target_position.as_slice())?;
        ensure_finite("target.rotation", target_rotation.as_slice())?;
        let (flange_rotation, flange_position) = self.flange_unchecked(q);
        let tool = self.tool();
        let rotation = flange_rotation * tool.rotation.to_rotation_matrix().into_inner();
        let position = flange_position + flange_rotation * tool.translation.vector;
        Ok(split_norms(&error_vector(
            &target_rotation,
            &target_position,
            &rotation,
            &position,
        )))
    }

    /// Numerical IK: joints that put the TOOL at `target`, by Levenberg-Marquardt from
    /// `initial` (see the [module documentation](crate::arm::numeric_ik)).
    ///
    /// `initial` must be finite; it is clamped into the joint limits before the first step, and
    /// every step is clamped into them too, so the returned joints are always inside the
    /// limits. Errors: [`KinematicsError::InvalidInput`] for invalid options or a non-finite
    /// target or initial guess. Non-convergence is reported in [`LmResult::converged`].
    pub fn ik_numeric(
        &self,
        target: &Isometry3<f64>,
        initial: &Joints,
        options: &LmOptions,
    ) -> Result<LmResult, KinematicsError> {
        options.validate()?;
        ensure_finite("initial", initial)?;
        let target_rotation = target.rotation.to_rotation_matrix().into_inner();
        let target_position = target.translation.vector;
        ensure_finite("target.translation", target_position.as_slice())?;
        ensure_finite("target.rotation", target_rotation.as_slice())?;
        let tool_rotation = self.tool().rotation.to_rotation_matrix().into_inner();
        let tool_offset = self.tool().translation.vector;
        let limits = self.joint_limits();
        let clamp = |q: &mut Joints| {
            for (v, r) in q.iter_mut().zip(limits) {
                *v = v.clamp(r.lower, r.upper);
            }
        };

        let mut q = *initial;
        clamp(&mut q);
        let frames = self.joint_frames_unchecked(&q);
        let (rotation, position) = tool_from_frames(&frames, &tool_rotation, &tool_offset);
        let mut error = error_vector(&target_rotation, &target_position, &rotation, &position);
        let mut cost = 0.5 * error.norm_squared();
        let mut jacobian = geometric_jacobian(&frames, &position);
        let mut lambda = options.initial_damping;
        let mut nu = 2.0;
        let mut iterations = 0;
        let converged = |e: &Vector6<f64>| {
            let (p, r) = split_norms(e);
            p <= options.tolerance && r <= options.tolerance
        };

        while !converged(&error) && iterations < options.max_iterations && lambda < MAX_DAMPING {
            iterations += 1;
            // (J J^T + lambda I) y = e, dq = J^T y.
            let mut system: Matrix6<f64> = jacobian * jacobian.transpose();
            for i in 0..6 {
                system[(i, i)] += lambda;
            }
            let Some(cholesky) = system.cholesky() else {
                lambda *= nu;
                nu *= 2.0;
                continue;
            };
            let y: Vector6<f64> = cholesky.solve(&error);
            let step = jacobian.transpose() * y;
            let mut candidate = q;
            for (c, s) in candidate.iter_mut().zip(step.iter()) {
                *c += s;
            }
            clamp(&mut candidate);
            let actual_step: SMatrix<f64, JOINT_COUNT, 1> =
                SMatrix::from_fn(|i, _| candidate[i] - q[i]);
            let new_frames = self.joint_frames_unchecked(&candidate);
            let (new_rotation, new_position) =
                tool_from_frames(&new_frames, &tool_rotation, &tool_offset);
            let new_error = error_vector(
                &target_rotation,
                &target_position,
                &new_rotation,
                &new_position,
            );
            let new_cost = 0.5 * new_error.norm_squared();
            // Decrease the linear model predicts for the step actually taken (after clamping).
            let predicted_residual = error - jacobian * actual_step;
            let predicted = cost - 0.5 * predicted_residual.norm_squared();
            if new_cost < cost && new_cost.is_finite() {
                let rho = if predicted > 0.0 {
                    (cost - new_cost) / predicted
                } else {
                    1.0
                };
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                lambda = lambda.max(1e-15);
                nu = 2.0;
                q = candidate;
                error = new_error;
                cost = new_cost;
                if !converged(&error) {
                    jacobian = geometric_jacobian(&new_frames, &new_position);
                }
            } else {
                lambda *= nu;
                nu *= 2.0;
            }
        }
        let (position_error, rotation_error) = split_norms(&error);
        Ok(LmResult {
            joints: q,
            iterations,
            position_error,
            rotation_error,
            converged: converged(&error),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, UnitQuaternion};

    fn poses() -> Vec<Joints> {
        vec![
            [0.3, 0.7, -0.4, -1.2, 0.5, 0.9, -0.6],
            [-1.0, 1.1, 0.8, 1.5, -0.7, -1.3, 2.0],
            [2.2, -0.4, 1.6, -0.6, 2.4, 0.5, -2.5],
            [0.0, 0.5, 0.0, -1.4, 0.0, 1.2, 0.0],
        ]
    }

    #[test]
    fn converges_from_a_nearby_start() {
        let arm = ArmModel::iiwa14();
        for q in poses() {
            let target = arm.tool_pose(&q).unwrap();
            let start = q.map(|v| v + 0.1);
            let result = arm
                .ik_numeric(&target, &start, &LmOptions::default())
                .unwrap();
            assert!(result.converged, "{q:?}: {result:?}");
            assert!(
                result.iterations > 0 && result.iterations < 200,
                "{result:?}"
            );
            let (p, r) = arm.tool_pose_error(&result.joints, &target).unwrap();
            assert!(
                (p - result.position_error).abs() <= 1e-15
                    && (r - result.rotation_error).abs() <= 1e-15
            );
            assert!(p <= 1e-10 && r <= 1e-10, "{q:?}: errors {p:e} m, {r:e} rad");
            arm.check_joints(&result.joints, 0.0).unwrap();
        }
    }

    #[test]
    fn already_at_the_target_takes_no_step() {
        let arm = ArmModel::iiwa14();
        let q = poses()[0];
        let target = arm.tool_pose(&q).unwrap();
        let result = arm.ik_numeric(&target, &q, &LmOptions::default()).unwrap();
        assert!(result.converged);
        assert_eq!(result.iterations, 0);
        assert_eq!(result.joints, q);
    }

    #[test]
    fn unreachable_target_does_not_converge_and_stays_in_limits() {
        let arm = ArmModel::iiwa14();
        let target = crate::arm::tool_down_pose(Vector3::new(2.5, 0.0, 0.3), 0.0);
        let options = LmOptions {
            max_iterations: 50,
            ..LmOptions::default()
        };
        let result = arm.ik_numeric(&target, &[0.0; 7], &options).unwrap();
        assert!(!result.converged);
        assert!(result.iterations <= 50);
        assert!(result.position_error > 0.1);
        arm.check_joints(&result.joints, 0.0).unwrap();
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let arm = ArmModel::iiwa14();
        let q = poses()[1];
        let tr = arm.tool().rotation.to_rotation_matrix().into_inner();
        let to = arm.tool().translation.vector;
        let frames = arm.joint_frames_unchecked(&q);
        let (r0, p0) = tool_from_frames(&frames, &tr, &to);
        let jacobian = geometric_jacobian(&frames, &p0);
        let h = 1e-7;
        for j in 0..JOINT_COUNT {
            let mut qh = q;
            qh[j] += h;
            let (r1, p1) = tool_from_frames(&arm.joint_frames_unchecked(&qh), &tr, &to);
            let v = (p1 - p0) / h;
            let w = rotation_log(&(r1 * r0.transpose())) / h;
            assert!(
                (v - jacobian.fixed_view::<3, 1>(0, j)).norm() < 1e-6,
                "joint {j}"
            );
            assert!(
                (w - jacobian.fixed_view::<3, 1>(3, j)).norm() < 1e-6,
                "joint {j}"
            );
        }
    }

    #[test]
    fn rotation_log_is_accurate_near_zero_and_pi() {
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        for angle in [
            0.0,
            1e-12,
            1e-6,
            0.5,
            2.0,
            2.8,
            3.1,
            std::f64::consts::PI - 1e-9,
        ] {
            let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let log = rotation_log(r.matrix());
            assert!(
                (log - axis * angle).norm() < 1e-12,
                "angle {angle}: {log:?}"
            );
        }
        let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let log = rotation_log(q.to_rotation_matrix().matrix());
        assert!((log.norm() - std::f64::consts::PI).abs() < 1e-12);
        assert!((log.normalize().x.abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn invalid_options_are_refused_by_name() {
        let arm = ArmModel::iiwa14();
        let target = arm.tool_pose(&poses()[0]).unwrap();
        let cases = [
            (
                LmOptions {
                    tolerance: 0.0,
                    ..LmOptions::default()
                },
                "lm_options.tolerance",
            ),
            (
                LmOptions {
                    tolerance: f64::NAN,
                    ..LmOptions::default()
                },
                "lm_options.tolerance",
            ),
            (
                LmOptions {
                    max_iterations: 0,
                    ..LmOptions::default()
                },
                "lm_options.max_iterations",
            ),
            (
                LmOptions {
                    initial_damping: -1.0,
                    ..LmOptions::default()
                },
                "lm_options.initial_damping",
            ),
            (
                LmOptions {
                    initial_damping: f64::INFINITY,
                    ..LmOptions::default()
                },
                "lm_options.initial_damping",
            ),
        ];
        for (options, field) in cases {
            let err = arm.ik_numeric(&target, &[0.0; 7], &options).unwrap_err();
            assert!(
                matches!(&err, KinematicsError::InvalidInput { field: f, .. } if f == field),
                "{err}"
            );
            assert!(err.to_string().contains("expected"), "{err}");
        }
        assert!(LmOptions::default().validate().is_ok());
    }

    #[test]
    fn non_finite_inputs_are_refused() {
        let arm = ArmModel::iiwa14();
        let target = arm.tool_pose(&poses()[0]).unwrap();
        let mut start = [0.0; 7];
        start[2] = f64::NAN;
        let err = arm
            .ik_numeric(&target, &start, &LmOptions::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("initial[2]"), "{err}");
        let mut bad = target;
        bad.translation.vector.y = f64::INFINITY;
        let err = arm
            .ik_numeric(&bad, &[0.0; 7], &LmOptions::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("target.translation[1]"), "{err}");
    }
}
