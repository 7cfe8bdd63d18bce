//! Analytic inverse kinematics of the S-R-S arm parametrised by the arm angle psi
//! (Shimizu et al. 2008; thesis eqs. 4.3.5 to 4.3.32).
//!
//! For a fixed flange pose and configuration set, the shoulder rotation is
//! `R_0^3(psi) = A_s sin psi + B_s cos psi + C_s` and the wrist rotation is
//! `R_4^7(psi) = A_w sin psi + B_w cos psi + C_w`, so every joint is either an atan2 ("pivot")
//! or an acos ("hinge") of sinusoids in psi. [`PsiParametrisation`] holds those coefficients;
//! the IK at a given psi and the feasible-psi analysis both read them.

use nalgebra::{Isometry3, Matrix3, Vector3};

use super::config_set::ConfigurationSet;
use super::error::{ensure_finite, KinematicsError};
use super::forward::{elbow_axis_sc, shoulder_rotation_sc};
use super::model::{ArmModel, Joints};
use super::trig;
use crate::float_text::Compact;

/// Below this |sin q2| (or |sin q6|) joints 1 and 3 (5 and 7) are treated as aligned.
///
/// The pivot joints come from atan2 of elements of size |sin q2| (|sin q6|), so their error
/// grows like 1e-16 / |sin q2|: at the former 1e-12 an answer could miss its pose by 1e-4 rad
/// (found by the `fuzz_ik` target). At 1e-8 every answer is within 1e-7 rad of its pose;
/// the band below is refused as singular.
pub const SINGULARITY_TOLERANCE: f64 = 1e-8;

/// Largest deviation from 1 accepted in the norm of a pose's rotation quaternion.
const UNIT_QUATERNION_TOLERANCE: f64 = 1e-6;

/// Below this product of the squared distances of the actual and the reference upper arm from
/// the shoulder-wrist axis (both are sin^2 of the elbow triangle's angle at the shoulder), the
/// arm angle read from the upper arm ([`psi_from_upper_arm`]) is too small to trust, and the
/// angle is read from the whole shoulder rotation instead. It is about 6e-9 at the singularity
/// margin of one degree on q4, and the error of the angle grows like 1e-16 / sqrt of it.
const ELBOW_OFF_AXIS_MIN: f64 = 1e-10;

/// Below this horizontal distance of the wrist from joint 1's axis, m, the arm angle of a joint
/// vector is read in the arm's own frame rather than with q1 = 0 (see
/// `ArmModel::arm_angle_unit`). A thousand times the 1e-12 m below which the reference plane is
/// pinned, so rounding in the turned frame cannot put a pose on the other side of that.
const WRIST_ABOVE_SHOULDER_BAND: f64 = 1e-9;

/// Relative slack on the reach check, so that a pose computed from a stretched arm by forward
/// kinematics is not refused for rounding.
const REACH_TOLERANCE: f64 = 1e-12;

/// `a sin psi + b cos psi + c`: how one rotation-matrix element depends on the arm angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid {
    /// Coefficient of sin psi.
    pub a: f64,
    /// Coefficient of cos psi.
    pub b: f64,
    /// Constant term.
    pub c: f64,
}

impl Sinusoid {
    /// Value at `psi` given its sine and cosine.
    #[inline]
    pub fn at(&self, sin: f64, cos: f64) -> f64 {
        self.a * sin + self.b * cos + self.c
    }

    /// Scaled copy.
    #[inline]
    pub fn scaled(&self, k: f64) -> Sinusoid {
        Sinusoid {
            a: k * self.a,
            b: k * self.b,
            c: k * self.c,
        }
    }

    /// Amplitude of the oscillating part.
    #[inline]
    pub fn amplitude(&self) -> f64 {
        // The coefficients are rotation-matrix entries (|.| <= 1): no overflow to guard
        // against, so plain sqrt instead of the much slower hypot.
        (self.a * self.a + self.b * self.b).sqrt()
    }

    /// Arm angle at which the oscillating part is largest, `a sin + b cos = amplitude`.
    #[inline]
    pub fn argmax(&self) -> f64 {
        trig::atan2(self.a, self.b)
    }

    /// Where `value(psi) = level`, as points `(sin psi, cos psi)` on the unit circle: the
    /// circle cut by the line `a s + b c + (c - level) = 0`, with no trigonometry. Also gives
    /// `(a^2 + b^2 - (c - level)^2) / (a^2 + b^2)`, which is 0 at a tangency and 1 when the
    /// line passes through the centre. `None` when the level is never reached.
    #[inline]
    pub fn unit_roots(&self, level: f64) -> Option<([(f64, f64); 2], f64)> {
        let r2 = self.a * self.a + self.b * self.b;
        if r2 < 1e-300 {
            return None;
        }
        let k = self.c - level;
        let discriminant = r2 - k * k;
        if discriminant < 0.0 {
            return None;
        }
        // Divisions dominate the feasible-psi hot loop: one reciprocal instead of three.
        let inverse = 1.0 / r2;
        let along = discriminant.sqrt() * inverse;
        let (s0, c0) = (-k * self.a * inverse, -k * self.b * inverse);
        Some((
            [
                (s0 + along * self.b, c0 - along * self.a),
                (s0 - along * self.b, c0 + along * self.a),
            ],
            discriminant * inverse,
        ))
    }
}

/// An arm angle with its sine and cosine, so that the analyses and the IK at that angle need
/// no trigonometric call to get from one to the other.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ArmAngle {
    pub(crate) psi: f64,
    pub(crate) sin: f64,
    pub(crate) cos: f64,
}

impl ArmAngle {
    /// The angle `psi`, with its sine and cosine computed.
    pub(crate) fn new(psi: f64) -> Self {
        let (sin, cos) = trig::sin_cos(psi);
        ArmAngle { psi, sin, cos }
    }

    /// The angle whose sine and cosine are `sin` and `cos` times the same positive factor.
    #[inline(always)]
    pub(crate) fn from_scaled(sin: f64, cos: f64) -> Self {
        let inverse_norm = 1.0 / (sin * sin + cos * cos).sqrt();
        ArmAngle {
            psi: trig::atan2(sin, cos),
            sin: sin * inverse_norm,
            cos: cos * inverse_norm,
        }
    }
}

/// Wraps an angle into [-pi, pi).
#[inline]
pub fn wrap_angle(angle: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    // Most callers pass a difference of two wrapped angles: one turn fixes those without the
    // fmod, which cost more than the rest of a fast IK solve's bookkeeping.
    if (-3.0 * PI..3.0 * PI).contains(&angle) {
        let a = if angle >= PI {
            angle - TAU
        } else if angle < -PI {
            angle + TAU
        } else {
            angle
        };
        if (-PI..PI).contains(&a) {
            return a;
        }
    }
    let mut a = angle % TAU;
    if a >= PI {
        a -= TAU;
    } else if a < -PI {
        a += TAU;
    }
    a
}

/// The five elements of the shoulder rotation `R_0^3(psi)` that the joints are read from
/// (row, column): joints 1 and 2 from column 1, joint 3 from (2, 0) and (2, 2).
#[derive(Debug, Clone, Copy)]
struct ShoulderElements {
    e01: Sinusoid,
    e11: Sinusoid,
    e21: Sinusoid,
    e20: Sinusoid,
    e22: Sinusoid,
}

/// The five elements of the wrist rotation `R_4^7(psi)` that the joints are read from:
/// joints 5 and 6 from column 2, joint 7 from (2, 0) and (2, 1).
#[derive(Debug, Clone, Copy)]
struct WristElements {
    e02: Sinusoid,
    e12: Sinusoid,
    e22: Sinusoid,
    e20: Sinusoid,
    e21: Sinusoid,
}

/// How one joint angle depends on the arm angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointFunction {
    /// `q = atan2(numerator(psi), denominator(psi))` (joints 1, 3, 5, 7).
    Pivot {
        /// Sine-like part.
        numerator: Sinusoid,
        /// Cosine-like part.
        denominator: Sinusoid,
    },
    /// `q = sign * acos(cosine(psi))` (joints 2 and 6).
    Hinge {
        /// cos q as a function of psi.
        cosine: Sinusoid,
        /// Sign of the joint fixed by the configuration set.
        sign: f64,
    },
}

impl JointFunction {
    /// Joint angle at `psi`.
    pub fn angle(&self, psi: f64) -> f64 {
        let (s, c) = trig::sin_cos(psi);
        match self {
            JointFunction::Pivot {
                numerator,
                denominator,
            } => trig::atan2(numerator.at(s, c), denominator.at(s, c)),
            JointFunction::Hinge { cosine, sign } => {
                sign * trig::acos(cosine.at(s, c).clamp(-1.0, 1.0))
            }
        }
    }
}

/// The arm-angle parametrisation of the IK for one flange pose and one configuration set.
#[derive(Debug, Clone)]
pub struct PsiParametrisation {
    cs: ConfigurationSet,
    q4: f64,
    shoulder: ShoulderElements,
    wrist: WristElements,
}

/// (sin, cos) of q1 and q2 of the reference plane (q3 = 0) that places the wrist at `x_sw`
/// from the shoulder with elbow angle q4 given as `(sin q4, cos q4)`; `inverse_distance` is
/// `1 / |x_sw|`.
///
/// Built from normalised vectors instead of angles: no trigonometric call on this hot path.
fn reference_shoulder_trig(
    arm: &ArmModel,
    x_sw: &Vector3<f64>,
    inverse_distance: f64,
    (s4, c4): (f64, f64),
) -> ((f64, f64), (f64, f64)) {
    let p = arm.parameters();
    // In frame 3 the wrist is at (a, b, 0) with a = -d_ew sin q4, b = d_se + d_ew cos q4.
    let a = -p.elbow_to_wrist * s4;
    let b = p.shoulder_to_elbow + p.elbow_to_wrist * c4;
    let horizontal = (x_sw.x * x_sw.x + x_sw.y * x_sw.y).sqrt();
    // With the wrist straight above the shoulder the reference plane is not unique; q1 = 0
    // picks one, and arm_angle() makes the same choice, so psi stays well defined. `r` is the
    // wrist's distance along the plane from joint 1's axis.
    let (s1, c1, r) = if horizontal > 1e-12 {
        let inverse = 1.0 / horizontal;
        (x_sw.y * inverse, x_sw.x * inverse, horizontal)
    } else {
        (0.0, 1.0, x_sw.x)
    };
    // q2 = atan2(r, z) - atan2(a, b), by the angle-difference identities on the unnormalised
    // directions. Both have the shoulder-wrist distance as their length ((a, b) is the wrist
    // in frame 3, and cos q4 comes from that distance by the law of cosines), so one product
    // with 1 / |x_sw|^2 normalises them: no square root or division of its own.
    let z = x_sw.z;
    let inverse_squared = inverse_distance * inverse_distance;
    let s2 = (r * b - z * a) * inverse_squared;
    let c2 = (z * b + r * a) * inverse_squared;
    ((s1, c1), (s2, c2))
}

/// The arm angle read straight off the upper arm `upper_arm` (a unit vector) and the
/// shoulder-wrist vector `x_sw`, whose squared horizontal part is `horizontal_squared`;
/// `elbow_side` is `-d_ew sin q4`, whose sign says on which side of the shoulder-wrist line the
/// reference elbow lies. `None` near the stretched elbow, where the upper arm no longer shows
/// the angle.
///
/// Why no reference plane is built: it contains joint 1's axis z and the wrist, and its upper
/// arm is the unit shoulder-wrist direction u turned by the elbow triangle's angle towards z
/// (for `elbow_side` > 0) or away from it. So its part normal to u points along
/// `sign(elbow_side) (z - u_z u)`, and psi, the turn about u that carries it onto the actual
/// upper arm e, has `sin psi ~ e . (u x z)` and `cos psi ~ e . (z - u_z u)`, both scaled by the
/// same positive factor. Written over the unnormalised `x_sw`, the angle with its unit sine and
/// cosine takes two square roots and one division, where building the reference plane takes
/// four of each.
#[inline(always)]
fn psi_from_upper_arm(
    upper_arm: &Vector3<f64>,
    x_sw: &Vector3<f64>,
    horizontal_squared: f64,
    elbow_side: f64,
) -> Option<ArmAngle> {
    let (e, w) = (upper_arm, x_sw);
    let norm_squared = horizontal_squared + w.z * w.z;
    let side = 1.0f64.copysign(elbow_side);
    // e . (u x z) |w|^2 and e . (z - u_z u) |w|^2, with u = w / |w|.
    let sin = side * (e.x * w.y - e.y * w.x) * norm_squared.sqrt();
    let cos = side * (e.z * norm_squared - w.z * e.dot(w));
    // sin^2 + cos^2 = |w|^2 h^2 sin^2(theta), theta the angle between e and u, h the horizontal
    // distance; the test is `ELBOW_OFF_AXIS_MIN`'s on sin^4(theta), the product of the squared
    // distances of both upper arms from the axis.
    let squared = sin * sin + cos * cos;
    let scale = norm_squared * horizontal_squared;
    (squared * squared > ELBOW_OFF_AXIS_MIN * scale * scale)
        .then(|| ArmAngle::from_scaled(sin, cos))
}

/// Shoulder rotation `R_0^3` of the reference plane (see [`reference_shoulder_trig`]).
fn reference_shoulder(
    arm: &ArmModel,
    x_sw: &Vector3<f64>,
    inverse_distance: f64,
    q4_trig: (f64, f64),
) -> Matrix3<f64> {
    let (q1_trig, q2_trig) = reference_shoulder_trig(arm, x_sw, inverse_distance, q4_trig);
    shoulder_rotation_sc(q1_trig, q2_trig, (0.0, 1.0))
}

/// Shoulder-wrist vector, its length and cos q4 for a flange pose.
fn shoulder_wrist(
    arm: &ArmModel,
    flange_rotation: &Matrix3<f64>,
    flange_position: &Vector3<f64>,
) -> Result<(Vector3<f64>, f64, f64), KinematicsError> {
    let p = arm.parameters();
    let wrist = flange_position - flange_rotation.column(2) * p.wrist_to_flange;
    let x_sw = wrist - arm.shoulder_position();
    let distance = x_sw.norm();
    let min = (p.shoulder_to_elbow - p.elbow_to_wrist).abs();
    let max = p.shoulder_to_elbow + p.elbow_to_wrist;
    if distance > max * (1.0 + REACH_TOLERANCE) || distance < min * (1.0 - REACH_TOLERANCE) {
        return Err(KinematicsError::OutOfReach { distance, min, max });
    }
    Ok((x_sw, distance, arm.elbow_cosine(distance).clamp(-1.0, 1.0)))
}

impl PsiParametrisation {
    /// Coefficients for a flange pose (not the tool pose) and a configuration set.
    pub fn new(
        arm: &ArmModel,
        flange_pose: &Isometry3<f64>,
        cs: ConfigurationSet,
    ) -> Result<Self, KinematicsError> {
        let rotation = flange_pose.rotation.to_rotation_matrix().into_inner();
        let position = flange_pose.translation.vector;
        ensure_finite("pose.translation", position.as_slice())?;
        ensure_finite("pose.rotation", rotation.as_slice())?;
        // `UnitQuaternion` does not guarantee a unit norm: `new_unchecked` takes anything and
        // normalising a quaternion whose norm overflows gives zero (found by `fuzz_ik`). A
        // scaled rotation matrix would give joints for some other pose.
        // Compared squared (the square root only for the message); written so that a NaN or
        // overflowing norm is refused too.
        let norm_squared = flange_pose.rotation.quaternion().norm_squared();
        let unit = (norm_squared >= (1.0 - UNIT_QUATERNION_TOLERANCE).powi(2))
            & (norm_squared <= (1.0 + UNIT_QUATERNION_TOLERANCE).powi(2));
        if !unit {
            let norm = norm_squared.sqrt();
            return Err(KinematicsError::InvalidInput {
                field: "pose.rotation".into(),
                value: format!("a quaternion of norm {}", Compact(norm)),
                expected: format!(
                    "a unit quaternion (norm 1 within {UNIT_QUATERNION_TOLERANCE:.0e})"
                ),
            });
        }
        Self::from_flange(arm, &rotation, &position, cs)
    }

    pub(crate) fn from_flange(
        arm: &ArmModel,
        rotation: &Matrix3<f64>,
        position: &Vector3<f64>,
        cs: ConfigurationSet,
    ) -> Result<Self, KinematicsError> {
        let (x_sw, distance, c4) = shoulder_wrist(arm, rotation, position)?;
        let q4 = cs.elbow() * trig::acos(c4);
        let s4 = cs.elbow() * (1.0 - c4 * c4).max(0.0).sqrt();
        let inverse_distance = 1.0 / distance;
        let reference = reference_shoulder(arm, &x_sw, inverse_distance, (s4, c4));
        let u = x_sw * inverse_distance;
        // Rodrigues: R_0^3(psi) = Rot(u, psi) Ref with Rot(u, psi) = u u^T + sin psi [u]x
        // - cos psi [u]x^2, and [u]x^2 = u u^T - I. So with v = Ref^T u:
        //   sin part      [u]x Ref       (column j is u x Ref_j),
        //   constant part u v^T,
        //   cos part      Ref - u v^T.
        // Only the ten elements the joints are read from are formed.
        let column = |j: usize| -> Vector3<f64> { reference.column(j).into_owned() };
        let (ref0, ref1, ref2) = (column(0), column(1), column(2));
        let v = Vector3::new(u.dot(&ref0), u.dot(&ref1), u.dot(&ref2));
        let sin1 = u.cross(&ref1);
        let sin0z = u.x * ref0.y - u.y * ref0.x;
        let sin2z = u.x * ref2.y - u.y * ref2.x;
        let shoulder_element = |row: usize, col: usize, sin: f64| {
            let constant = u[row] * v[col];
            Sinusoid {
                a: sin,
                b: reference[(row, col)] - constant,
                c: constant,
            }
        };
        let shoulder = ShoulderElements {
            e01: shoulder_element(0, 1, sin1.x),
            e11: shoulder_element(1, 1, sin1.y),
            e21: shoulder_element(2, 1, sin1.z),
            e20: shoulder_element(2, 0, sin0z),
            e22: shoulder_element(2, 2, sin2z),
        };
        // R_4^7(psi) = R_3^4^T R_0^3(psi)^T R. With M = R_3^4^T Ref^T (row i is Ref r_i for the
        // columns r_i of R_3^4), a = R_3^4^T v and b = R^T u:
        //   sin part      -M [u]x R     (column j of [u]x R is u x R_j),
        //   constant part a b^T,
        //   cos part      M R - a b^T.
        // R_3^4's columns are (c4, s4, 0), (0, 0, -1) and (-s4, c4, 0) (alpha4 = -pi/2), so
        // M's rows and a are written out.
        let m = [
            ref0 * c4 + ref1 * s4,
            -ref2,
            reference * elbow_axis_sc((s4, c4)),
        ];
        let a = Vector3::new(v.x * c4 + v.y * s4, -v.z, v.y * c4 - v.x * s4);
        let b = rotation.transpose() * u;
        let flange_column = |j: usize| -> Vector3<f64> { rotation.column(j).into_owned() };
        let wrist_element = |row: usize, col: usize| {
            let r = flange_column(col);
            let constant = a[row] * b[col];
            Sinusoid {
                a: -m[row].dot(&u.cross(&r)),
                b: m[row].dot(&r) - constant,
                c: constant,
            }
        };
        let wrist = WristElements {
            e02: wrist_element(0, 2),
            e12: wrist_element(1, 2),
            e22: wrist_element(2, 2),
            e20: wrist_element(2, 0),
            e21: wrist_element(2, 1),
        };
        Ok(PsiParametrisation {
            cs,
            q4,
            shoulder,
            wrist,
        })
    }

    /// The same pose under another configuration set with the same elbow sign. The shoulder
    /// and wrist signs only pick the branch of the joints, not the coefficients, so the four
    /// sets of one elbow sign share them. `None` for a set with the other elbow sign.
    pub fn with_configuration_set(&self, cs: ConfigurationSet) -> Option<Self> {
        (cs.elbow() == self.cs.elbow()).then(|| PsiParametrisation { cs, ..self.clone() })
    }

    /// Configuration set of this parametrisation.
    pub fn configuration_set(&self) -> ConfigurationSet {
        self.cs
    }

    /// The elbow angle, which does not depend on psi.
    pub fn elbow(&self) -> f64 {
        self.q4
    }

    /// All seven joints at arm angle `psi`, without any limit check.
    pub fn joints_at(&self, psi: f64) -> Result<Joints, KinematicsError> {
        if !psi.is_finite() {
            return Err(KinematicsError::not_finite("psi", psi));
        }
        let (s, c) = trig::sin_cos(psi);
        self.joints_at_unit(psi, s, c)
    }

    /// [`PsiParametrisation::joints_at`] with the sine and cosine of `psi` already known.
    pub(crate) fn joints_at_unit(
        &self,
        psi: f64,
        s: f64,
        c: f64,
    ) -> Result<Joints, KinematicsError> {
        let (sh, wr) = (&self.shoulder, &self.wrist);
        let (r01, r11, r21) = (sh.e01.at(s, c), sh.e11.at(s, c), sh.e21.at(s, c));
        let (r20, r22) = (sh.e20.at(s, c), sh.e22.at(s, c));
        let (w02, w12, w22) = (wr.e02.at(s, c), wr.e12.at(s, c), wr.e22.at(s, c));
        let (w20, w21) = (wr.e20.at(s, c), wr.e21.at(s, c));
        let gc2 = self.cs.shoulder();
        let gc6 = self.cs.wrist();
        // sin q2 from the two other elements of the column keeps q2 accurate near 0 and pi.
        let s2 = (r01 * r01 + r11 * r11).sqrt();
        if s2 < SINGULARITY_TOLERANCE {
            return Err(KinematicsError::ShoulderSingularity {
                psi,
                joint2: trig::atan2(s2, r21),
                tolerance: SINGULARITY_TOLERANCE,
            });
        }
        let s6 = (w02 * w02 + w12 * w12).sqrt();
        if s6 < SINGULARITY_TOLERANCE {
            return Err(KinematicsError::WristSingularity {
                psi,
                joint6: trig::atan2(s6, w22),
                tolerance: SINGULARITY_TOLERANCE,
            });
        }
        let [q1, q2, q3, q5, q6, q7] = trig::atan2_lanes(
            [gc2 * r11, s2, -gc2 * r22, gc6 * w12, s6, gc6 * w21],
            [gc2 * r01, r21, -gc2 * r20, gc6 * w02, w22, -gc6 * w20],
        );
        Ok([q1, gc2 * q2, q3, self.q4, q5, gc6 * q6, q7])
    }

    /// cos q2 and cos q6 as functions of psi: the hinges whose +-1 crossings are the shoulder
    /// and wrist singularities.
    pub fn hinge_cosines(&self) -> (Sinusoid, Sinusoid) {
        let [(shoulder, _), (wrist, _)] = self.hinge_functions();
        (shoulder, wrist)
    }

    /// Each psi-dependent joint as a function of psi: indices 0, 1, 2, 4, 5, 6 of the joint
    /// vector (joint 4 is constant, see [`PsiParametrisation::elbow`]).
    pub fn joint_functions(&self) -> [(usize, JointFunction); 6] {
        let pivot = |(numerator, denominator): (Sinusoid, Sinusoid)| JointFunction::Pivot {
            numerator,
            denominator,
        };
        let hinge = |(cosine, sign): (Sinusoid, f64)| JointFunction::Hinge { cosine, sign };
        let [p1, p3, p5, p7] = self.pivot_functions();
        let [h2, h6] = self.hinge_functions();
        [
            (0, pivot(p1)),
            (1, hinge(h2)),
            (2, pivot(p3)),
            (4, pivot(p5)),
            (5, hinge(h6)),
            (6, pivot(p7)),
        ]
    }

    /// Joints 1, 3, 5 and 7 as `atan2(numerator, denominator)` of psi, as
    /// `(numerator, denominator)`.
    pub(crate) fn pivot_functions(&self) -> [(Sinusoid, Sinusoid); 4] {
        let gc2 = self.cs.shoulder();
        let gc6 = self.cs.wrist();
        let s = &self.shoulder;
        let w = &self.wrist;
        [
            (s.e11.scaled(gc2), s.e01.scaled(gc2)),
            (s.e22.scaled(-gc2), s.e20.scaled(-gc2)),
            (w.e12.scaled(gc6), w.e02.scaled(gc6)),
            (w.e21.scaled(gc6), w.e20.scaled(-gc6)),
        ]
    }

    /// Joints 2 and 6 as `sign * acos(cosine)` of psi, as `(cosine, sign)`.
    pub(crate) fn hinge_functions(&self) -> [(Sinusoid, f64); 2] {
        [
            (self.shoulder.e21, self.cs.shoulder()),
            (self.wrist.e22, self.cs.wrist()),
        ]
    }
}

impl ArmModel {
    /// Configuration set and arm angle psi of a joint vector (thesis eqs. 4.3.5 to 4.3.13).
    pub fn arm_angle(&self, q: &Joints) -> Result<(ConfigurationSet, f64), KinematicsError> {
        let (cs, angle) = self.arm_angle_unit(q)?;
        Ok((cs, angle.psi))
    }

    /// [`ArmModel::arm_angle`] with the sine and cosine of psi, read off the rotation about the
    /// shoulder-wrist axis instead of recomputed from the angle.
    pub(crate) fn arm_angle_unit(
        &self,
        q: &Joints,
    ) -> Result<(ConfigurationSet, ArmAngle), KinematicsError> {
        ensure_finite("joints", q)?;
        // Only the upper arm and the wrist position matter: the first four joints. And psi
        // does not depend on q1: joint 1 turns the whole arm about the base z axis, and the
        // reference plane (through that axis and the wrist) turns with it. So the angle is
        // read with q1 = 0, one sin_cos fewer, unless the wrist is nearly above the shoulder.
        // There the reference plane is pinned at q1 = 0 (see `reference_shoulder_trig`) and
        // does not turn with the arm; the band is far wider than the one that pins it, so both
        // frames agree on which side of it a pose lies.
        let trig_2_to_4 = [1, 2, 3].map(|i| trig::sin_cos(q[i]));
        let q4_trig = trig_2_to_4[2];
        let (_, upper_arm, x_sw) = self.upper_arm_and_wrist((0.0, 1.0), trig_2_to_4);
        let horizontal_squared = x_sw.x * x_sw.x + x_sw.y * x_sw.y;
        let angle = if horizontal_squared >= WRIST_ABOVE_SHOULDER_BAND * WRIST_ABOVE_SHOULDER_BAND {
            let elbow_side = -self.parameters().elbow_to_wrist * q4_trig.0;
            match psi_from_upper_arm(&upper_arm, &x_sw, horizontal_squared, elbow_side) {
                Some(angle) => angle,
                None => self.arm_angle_from_shoulder_rotation((0.0, 1.0), trig_2_to_4, q)?,
            }
        } else {
            self.arm_angle_from_shoulder_rotation(trig::sin_cos(q[0]), trig_2_to_4, q)?
        };
        Ok((ConfigurationSet::of_joints(q), angle))
    }

    /// `R_0^3`, the upper arm's direction and the shoulder-wrist vector of joints whose first
    /// four are given as (sin, cos).
    #[inline(always)]
    fn upper_arm_and_wrist(
        &self,
        q1_trig: (f64, f64),
        [q2_trig, q3_trig, q4_trig]: [(f64, f64); 3],
    ) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>) {
        let d = self.dh_offsets();
        let r03 = shoulder_rotation_sc(q1_trig, q2_trig, q3_trig);
        // The upper arm is the y axis of frame 3 (the z axis of frame 2), the forearm the z
        // axis of frame 4.
        let upper_arm = r03.column(1).into_owned();
        let forearm = r03 * elbow_axis_sc(q4_trig);
        // The S-R-S chain has no offsets at joints 2 and 4, so the wrist is two segments away.
        (r03, upper_arm, upper_arm * d[2] + forearm * d[4])
    }

    /// The arm angle of joints whose first four are given as (sin, cos), read from the whole
    /// shoulder rotation: for the two cases [`psi_from_upper_arm`] does not cover, the wrist
    /// above the shoulder (where the reference plane is pinned) and the nearly stretched elbow.
    /// `q` only names the joints in errors.
    #[cold]
    fn arm_angle_from_shoulder_rotation(
        &self,
        q1_trig: (f64, f64),
        trig_2_to_4: [(f64, f64); 3],
        q: &Joints,
    ) -> Result<ArmAngle, KinematicsError> {
        let (r03, _, x_sw) = self.upper_arm_and_wrist(q1_trig, trig_2_to_4);
        if x_sw.norm() < 1e-12 {
            return Err(KinematicsError::InvalidInput {
                field: "joints".into(),
                value: format!("{q:?}"),
                expected: "a configuration with the wrist away from the shoulder".into(),
            });
        }
        let (sin, cos) = self.psi_from_shoulder_rotation(&r03, &x_sw, trig_2_to_4[2]);
        Ok(ArmAngle::from_scaled(sin, cos))
    }

    /// (sin psi, cos psi) read from the whole shoulder rotation `r03`: the rotation
    /// `R_0^3 R_0^3(reference)^T` about the shoulder-wrist axis. Well defined near the
    /// stretched elbow too, where the upper arm alone no longer shows psi.
    fn psi_from_shoulder_rotation(
        &self,
        r03: &Matrix3<f64>,
        x_sw: &Vector3<f64>,
        q4_trig: (f64, f64),
    ) -> (f64, f64) {
        let inverse_norm = 1.0 / x_sw.norm();
        let u = x_sw * inverse_norm;
        let rotation = r03 * reference_shoulder(self, x_sw, inverse_norm, q4_trig).transpose();
        // Rot(u, psi): the skew part is sin psi [u]x, the trace is 1 + 2 cos psi.
        let skew_part = Vector3::new(
            rotation[(2, 1)] - rotation[(1, 2)],
            rotation[(0, 2)] - rotation[(2, 0)],
            rotation[(1, 0)] - rotation[(0, 1)],
        ) * 0.5;
        (u.dot(&skew_part), (rotation.trace() - 1.0) * 0.5)
    }

    /// All joints for a tool pose, configuration set and arm angle, ignoring joint limits.
    pub fn ik_unbounded(
        &self,
        tool_pose: &Isometry3<f64>,
        cs: ConfigurationSet,
        psi: f64,
    ) -> Result<Joints, KinematicsError> {
        let flange = self.flange_from_tool(tool_pose);
        PsiParametrisation::new(self, &flange, cs)?.joints_at(psi)
    }

    /// All joints for a tool pose, configuration set and arm angle (thesis eqs. 4.3.14 to
    /// 4.3.32), or why there is no such solution inside the joint limits.
    pub fn ik(
        &self,
        tool_pose: &Isometry3<f64>,
        cs: ConfigurationSet,
        psi: f64,
    ) -> Result<Joints, KinematicsError> {
        let q = self.ik_unbounded(tool_pose, cs, psi)?;
        self.check_joints(&q, 0.0)?;
        Ok(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sinusoid_roots_solve_the_equation() {
        let f = Sinusoid {
            a: 0.3,
            b: -0.8,
            c: 0.1,
        };
        let (roots, _) = f.unit_roots(0.4).unwrap();
        for (s, c) in roots {
            assert!((f.at(s, c) - 0.4).abs() < 1e-14);
            assert!((s * s + c * c - 1.0).abs() < 1e-14);
        }
        assert!(f.unit_roots(2.0).is_none());
        // Just inside the peak the two roots nearly coincide: the band is close to 0.
        let (_, band) = f.unit_roots(f.c + f.amplitude() * (1.0 - 1e-9)).unwrap();
        assert!(band > 0.0 && band < 1e-8, "tangency band {band}");
        let (_, centre) = f.unit_roots(f.c).unwrap();
        assert!((centre - 1.0).abs() < 1e-15);
    }

    #[test]
    fn wrap_angle_range() {
        use std::f64::consts::PI;
        assert_eq!(wrap_angle(PI), -PI);
        assert!((wrap_angle(3.0 * PI + 0.1) - (-PI + 0.1)).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    }

    #[test]
    fn ik_inverts_fk_for_one_configuration() {
        let arm = ArmModel::iiwa14();
        let q = [0.3, 0.7, -0.4, -1.2, 0.5, 0.9, -0.6];
        let (cs, psi) = arm.arm_angle(&q).unwrap();
        let pose = arm.tool_pose(&q).unwrap();
        let back = arm.ik(&pose, cs, psi).unwrap();
        for (a, b) in q.iter().zip(back) {
            assert!((a - b).abs() < 1e-10, "{q:?} vs {back:?}");
        }
    }

    #[test]
    fn arm_angle_from_the_upper_arm_equals_the_shoulder_rotation_reading() {
        use rand::{RngExt, SeedableRng};
        let arm = ArmModel::iiwa14();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut fallbacks = 0;
        for i in 0..20_000 {
            let mut q: Joints = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
            // Down to the stretched elbow, where the upper arm alone no longer shows psi.
            q[3] = q[3].signum() * 10f64.powf(-(i % 9) as f64 * 0.75);
            let (_, angle) = arm.arm_angle_unit(&q).unwrap();
            // R_0^3 and the wrist centre (the origin of DH frame 5) from the forward kinematics.
            let frames = arm.joint_frames(&q).unwrap();
            let x_sw = frames.origins[4] - arm.shoulder_position();
            let (s, c) =
                arm.psi_from_shoulder_rotation(&frames.rotations[2], &x_sw, trig::sin_cos(q[3]));
            let reference = trig::atan2(s, c);
            let apart = wrap_angle(angle.psi - reference).abs();
            // The reading degrades with the elbow angle; both agree to 1e-9 rad wherever
            // |q4| >= 1e-4 rad.
            let tolerance = if q[3].abs() >= 1e-4 { 1e-9 } else { 1e-4 };
            assert!(apart < tolerance, "q = {q:?}: {} vs {reference}", angle.psi);
            assert!((angle.sin.hypot(angle.cos) - 1.0).abs() < 1e-15);
            assert!(wrap_angle(trig::atan2(angle.sin, angle.cos) - angle.psi).abs() < 1e-15);
            fallbacks += usize::from(q[3].abs() < 1e-4);
        }
        assert!(fallbacks > 1000);
    }

    #[test]
    fn arm_angle_round_trips_with_the_wrist_above_the_shoulder() {
        // There the reference plane is pinned at q1 = 0 and does not turn with joint 1, so the
        // arm angle must be read in the arm's own frame: a reading with q1 = 0 would be off by
        // q1 and the IK would return other joints.
        let arm = ArmModel::iiwa14();
        let joints = |q2: f64| [1.1, q2, 0.0, -1.0, 0.4, 0.8, -0.3];
        // With q3 = 0 the arm is planar; the wrist's signed offset from joint 1's axis along
        // the plane changes sign as q2 sweeps, and bisection puts it on the axis.
        let offset = |q2: f64| {
            let frames = arm.joint_frames(&joints(q2)).unwrap();
            let x_sw = frames.origins[4] - arm.shoulder_position();
            x_sw.x * 1.1f64.cos() + x_sw.y * 1.1f64.sin()
        };
        let (mut lo, mut hi) = (-1.5, 1.5);
        assert!(offset(lo).signum() != offset(hi).signum());
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if offset(mid).signum() == offset(lo).signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        // On the axis, and just off it on either side of the band.
        for q2 in [lo, lo + 2e-10, lo - 5e-9, lo + 5e-9] {
            let q = joints(q2);
            let (cs, psi) = arm.arm_angle(&q).unwrap();
            let back = arm.ik(&arm.tool_pose(&q).unwrap(), cs, psi).unwrap();
            for (a, b) in q.iter().zip(back) {
                assert!((a - b).abs() < 1e-6, "q2 = {q2}: {q:?} vs {back:?}");
            }
        }
    }

    #[test]
    fn unreachable_pose_is_out_of_reach() {
        let arm = ArmModel::iiwa14();
        let pose = super::super::pose::tool_down_pose(Vector3::new(2.0, 0.0, 0.5), 0.0);
        let err = arm.ik(&pose, ConfigurationSet::default(), 0.0).unwrap_err();
        assert!(matches!(err, KinematicsError::OutOfReach { .. }), "{err}");
    }
}
