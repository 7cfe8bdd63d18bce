//! The trigonometric functions of the kinematics: the `libm` crate (a port of musl's maths
//! library) instead of the platform's C library, and [`atan2_lanes`] for the six joints of one
//! arm angle.
//!
//! Why libm: the analytic solve makes about nine atan2 and six sin/cos calls per pose, and
//! glibc's versions of all three are slower (figures in `docs/benchmarks.md`); the two atan2
//! differ by at most 4.4e-16 rad. The results are also the same on every platform, which glibc
//! does not promise. The forward kinematics use
//! the same functions, so the numerical solver of the IK benchmark gains as much from them as
//! the analytic one.
//!
//! Why [`atan2_lanes`]: with it the six joint angles cost three SIMD divisions and polynomials
//! instead of six branchy calls, a measurable share of a full solve (`docs/benchmarks.md`). A
//! branch-free scalar atan2 did not beat libm's in a solve, so single angles keep libm's.

/// fdlibm's `atan(0.5)` and `atan(1)` as a double and its remainder, and its coefficients of
/// the odd polynomial of atan on [-7/16, 7/16] (`s_atan.c`: Copyright (C) 1993 by Sun
/// Microsystems, Inc. All rights reserved. Developed at SunPro, a Sun Microsystems, Inc.
/// business. Permission to use, copy, modify, and distribute this software is freely granted,
/// provided that this notice is preserved.)
const ATAN_HALF: (f64, f64) = (4.636_476_090_008_061e-1, 2.269_877_745_296_168_7e-17);
const ATAN_ONE: (f64, f64) = (std::f64::consts::FRAC_PI_4, 3.061_616_997_868_383e-17);
const ATAN_COEFFICIENTS: [f64; 11] = [
    3.333_333_333_333_293e-1,
    -1.999_999_999_987_648_3e-1,
    1.428_571_427_250_346_6e-1,
    -1.111_111_040_546_235_6e-1,
    9.090_887_133_436_507e-2,
    -7.691_876_205_044_83e-2,
    6.661_073_137_387_531e-2,
    -5.833_570_133_790_573_5e-2,
    4.976_877_994_615_932_4e-2,
    -3.653_157_274_421_691_6e-2,
    1.628_582_011_536_578_2e-2,
];
/// pi / 2 and pi as a double and its remainder.
const HALF_PI: (f64, f64) = (std::f64::consts::FRAC_PI_2, 6.123_233_995_736_766e-17);
const PI: (f64, f64) = (std::f64::consts::PI, 1.224_646_799_147_353_2e-16);

/// Outside [TINY, LARGE] for the larger of |x| and |y| the argument reduction of
/// [`atan2_lanes`] could overflow or pick its range from subnormal products; such lanes (zeros,
/// infinities and NaN among them) go to libm.
const LARGE: f64 = 1e300;
const TINY: f64 = 1e-300;

/// `N` independent `atan2(y[i], x[i])` at once, equal to libm's to 2 ulp.
///
/// Why: the joints of one arm angle are six independent atan2. libm's picks its range and
/// quadrant by branches, one atan2 at a time. This one has no data-dependent branch for
/// arguments of ordinary size: fdlibm's three ranges of [0, 1] and the quadrant are chosen by
/// exact multiplications by 0 or 1. So the compiler runs the lanes side by side in SIMD
/// registers, and the polynomial is evaluated by Estrin's scheme, whose dependency chain is
/// half of Horner's.
#[inline(always)]
pub(crate) fn atan2_lanes<const N: usize>(y: [f64; N], x: [f64; N]) -> [f64; N] {
    let ordinary = (0..N).all(|i| {
        let (ax, ay) = (x[i].abs(), y[i].abs());
        ax < LARGE && ay < LARGE && (ax >= TINY || ay >= TINY)
    });
    if !ordinary {
        return std::array::from_fn(|i| libm::atan2(y[i], x[i]));
    }
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = atan2_ordinary(y[i], x[i]);
    }
    out
}

/// One lane of [`atan2_lanes`], for max(|x|, |y|) in [TINY, LARGE).
#[inline(always)]
fn atan2_ordinary(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let swapped = ay > ax;
    let (n, d) = if swapped { (ax, ay) } else { (ay, ax) };
    // fdlibm's ranges of t = n / d in [0, 1], chosen without dividing: [0, 7/16] as is,
    // (7/16, 11/16] as atan(1/2) + atan((2t - 1) / (2 + t)), above as
    // atan(1) + atan((t - 1) / (t + 1)). Over n and d each is one division.
    let r1 = f64::from(u8::from(n > 0.4375 * d));
    let r2 = f64::from(u8::from(n > 0.6875 * d));
    let middle = r1 - r2;
    let numerator = (1.0 + middle) * n - r1 * d;
    let denominator = r1 * n + (1.0 + middle) * d;
    // One of the two terms is exactly zero, so the offsets are exact.
    let hi = middle * ATAN_HALF.0 + r2 * ATAN_ONE.0;
    let lo = middle * ATAN_HALF.1 + r2 * ATAN_ONE.1;
    let t = numerator / denominator;
    let z = t * t;
    let w = z * z;
    let w2 = w * w;
    let w4 = w2 * w2;
    let c = &ATAN_COEFFICIENTS;
    let odd = z * ((c[0] + w * c[2]) + w2 * (c[4] + w * c[6]) + w4 * (c[8] + w * c[10]));
    let even = w * ((c[1] + w * c[3]) + w2 * (c[5] + w * c[7]) + w4 * c[9]);
    // With hi = lo = 0 this is fdlibm's t - t (odd + even).
    let first_octant = hi - ((t * (odd + even) - lo) - t);
    let k = f64::from(u8::from(swapped));
    let first_quadrant = k * (HALF_PI.0 - (first_octant - HALF_PI.1)) + (1.0 - k) * first_octant;
    let m = f64::from(u8::from(x.is_sign_negative()));
    let half_turn = m * (PI.0 - (first_quadrant - PI.1)) + (1.0 - m) * first_quadrant;
    half_turn.copysign(y)
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Units in the last place between two doubles of the same sign.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        if a.is_sign_negative() != b.is_sign_negative() {
            return u64::MAX;
        }
        a.abs().to_bits().abs_diff(b.abs().to_bits())
    }

    #[test]
    fn atan2_lanes_match_libm_within_two_ulps() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst = (0, 0.0, 0.0);
        for i in 0..500_000 {
            // Unit-scale pairs (the kinematics' case), then pairs over many magnitudes.
            let pair = |r: &mut ChaCha8Rng| -> f64 {
                let v: f64 = r.random_range(-1.0..1.0);
                if i % 2 == 0 {
                    v
                } else {
                    v * 10f64.powi(r.random_range(-300..300))
                }
            };
            let y: [f64; 4] = std::array::from_fn(|_| pair(&mut rng));
            let x: [f64; 4] = std::array::from_fn(|_| pair(&mut rng));
            for (lane, ours) in atan2_lanes(y, x).into_iter().enumerate() {
                let e = ulps(ours, libm::atan2(y[lane], x[lane]));
                if e > worst.0 {
                    worst = (e, y[lane], x[lane]);
                }
            }
        }
        assert!(
            worst.0 <= 2,
            "atan2({}, {}) is {} ulp from libm",
            worst.1,
            worst.2,
            worst.0
        );
    }

    #[test]
    fn atan2_lanes_at_the_range_ends_axes_and_special_values() {
        for t in [0.4375, 0.6875, 1.0, 0.4375 - 1e-16, 0.6875 + 1e-16, 0.0] {
            for (sy, sx) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                for (y, x) in [(t * sy, sx), (sy, t * sx)] {
                    let [ours] = atan2_lanes([y], [x]);
                    assert!(
                        ulps(ours, libm::atan2(y, x)) <= 2,
                        "atan2({y}, {x}) = {ours}"
                    );
                }
            }
        }
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::MIN_POSITIVE,
            5e-324,
            1e300,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for y in special {
            for x in special {
                // A special lane next to an ordinary one: each keeps its own answer.
                let [ours, ordinary] = atan2_lanes([y, 0.3], [x, -0.7]);
                let theirs = libm::atan2(y, x);
                let same = (ours.is_nan() && theirs.is_nan()) || ulps(ours, theirs) <= 1;
                assert!(same, "atan2({y:e}, {x:e}) = {ours:e}, libm {theirs:e}");
                assert!(ulps(ordinary, libm::atan2(0.3, -0.7)) <= 2);
            }
        }
    }
}
