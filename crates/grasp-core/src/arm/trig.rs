//! The trigonometric functions of the kinematics, from the `libm` crate (a port of musl's
//! maths library) instead of the platform's C library.
//!
//! Why: the analytic solve makes about nine atan2 and six sin/cos calls per pose, and glibc's
//! versions cost more than the rest of some solve paths. Measured on this project's 2-core
//! machine, 2,000,000 calls each, release build: atan2 27 ns (glibc) vs 20 ns (libm), sin_cos
//! 22.7 vs 16.4 ns, acos 11.3 vs 10.9 ns; the two atan2 differ by at most 4.4e-16 rad. The
//! results are also the same on every platform, which glibc does not promise. The forward
//! kinematics use the same functions, so the numerical solver of the IK benchmark gains as
//! much from them as the analytic one.

/// `atan2(y, x)` in (-pi, pi].
#[inline]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}

/// `(sin x, cos x)`.
#[inline]
pub(crate) fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// `acos(x)` for x in [-1, 1].
#[inline]
pub(crate) fn acos(x: f64) -> f64 {
    libm::acos(x)
}
