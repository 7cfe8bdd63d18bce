use crate::float_text::compact;
use thiserror::Error;

/// Why a kinematic computation could not return a result.
///
/// Every variant names the quantity at fault, its value and what would have been allowed, so a
/// caller (or a Python user) can act on it without reading the source.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum KinematicsError {
    /// An input value is NaN, infinite or otherwise malformed.
    #[error("invalid input: {field} = {value}; expected {expected}")]
    InvalidInput {
        /// Name of the offending field.
        field: String,
        /// The value that was given, formatted.
        value: String,
        /// What would have been accepted.
        expected: String,
    },
    /// The wrist centre is farther from (or closer to) the shoulder than the arm can reach.
    #[error(
        "target out of reach: shoulder-wrist distance {distance:.6} m is outside [{min:.6}, {max:.6}] m"
    )]
    OutOfReach {
        /// Distance from shoulder to the wrist centre the pose requires.
        distance: f64,
        /// Shortest reachable shoulder-wrist distance.
        min: f64,
        /// Longest reachable shoulder-wrist distance.
        max: f64,
    },
    /// Joint 2 is zero: joints 1 and 3 are aligned and cannot be told apart.
    #[error("shoulder singularity at psi = {psi:.6} rad: joint 2 = {joint2:.3e} rad (|q2| must exceed {tolerance:.1e})")]
    ShoulderSingularity {
        /// Arm angle at which the singularity occurs.
        psi: f64,
        /// Value of joint 2.
        joint2: f64,
        /// Smallest |q2| accepted.
        tolerance: f64,
    },
    /// Joint 6 is zero: joints 5 and 7 are aligned and cannot be told apart.
    #[error("wrist singularity at psi = {psi:.6} rad: joint 6 = {joint6:.3e} rad (|q6| must exceed {tolerance:.1e})")]
    WristSingularity {
        /// Arm angle at which the singularity occurs.
        psi: f64,
        /// Value of joint 6.
        joint6: f64,
        /// Smallest |q6| accepted.
        tolerance: f64,
    },
    /// The solution exists but a joint is outside its range.
    #[error("joint {joint} = {value:.6} rad is outside its limits [{lower:.6}, {upper:.6}] rad")]
    JointLimit {
        /// Joint number, 1-based as on the robot (A1..A7).
        joint: usize,
        /// Value the solution needs.
        value: f64,
        /// Lower limit in force (including margins).
        lower: f64,
        /// Upper limit in force (including margins).
        upper: f64,
    },
    /// No arm angle keeps every joint inside its limits (and away from singularities).
    #[error("no feasible arm angle for configuration set {cs}: {reason}")]
    NoFeasiblePsi {
        /// The configuration set(s) that were tried.
        cs: String,
        /// Which constraint ruled the pose out.
        reason: String,
    },
    /// A robot description could not be used.
    #[error("robot model: {0}")]
    Model(String),
}

impl KinematicsError {
    /// Error for a non-finite scalar input.
    pub(crate) fn not_finite(field: impl Into<String>, value: f64) -> Self {
        KinematicsError::InvalidInput {
            field: field.into(),
            value: compact(value),
            expected: "a finite number".into(),
        }
    }
}

/// Checks that every element is finite, naming the first offender.
#[inline]
pub(crate) fn ensure_finite(field: &str, values: &[f64]) -> Result<(), KinematicsError> {
    // `v * 0` is 0 for every finite v and NaN otherwise: one branch-free sum (it vectorises)
    // settles the common case; the search for the culprit runs only when there is one.
    if values.iter().fold(0.0, |sum, v| sum + v * 0.0) == 0.0 {
        return Ok(());
    }
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(KinematicsError::not_finite(
            format!("{field}[{i}]"),
            values[i],
        )),
        None => Ok(()),
    }
}
