//! The trigonometric functions of the kinematics: `sin_cos` and `acos` from the `libm` crate (a
//! port of musl's maths library) instead of the platform's C library, and an `atan2` of our own
//! that has no data-dependent branches.
//!
//! Why libm: the analytic solve makes about nine atan2 and six sin/cos calls per pose, and
//! glibc's versions cost more than the rest of some solve paths. Measured on this project's
//! 2-core machine, 2,000,000 calls each, release build: atan2 27 ns (glibc) vs 20 ns (libm),
//! sin_cos 22.7 vs 16.4 ns, acos 11.3 vs 10.9 ns. The results are also the same on every
//! platform, which glibc does not promise.
//!
//! Why our own atan2: libm's picks one of five argument ranges and one of eight quadrant cases
//! by branches that depend on the data. The arm angles of the IK benchmark's random poses make
//! those branches unpredictable: under cachegrind's branch model, atan2 caused 40 % of the
//! mispredicted branches of a full IK solve (23 of 57 per solve). [`atan2`] reduces the
//! argument to [0, 1] with min / max, picks the range by an index into small tables and
//! applies the quadrant by exact multiplications by 0 or 1, so a solve pays no misprediction
//! for it. It uses fdlibm's ranges and polynomial, so it keeps libm's accuracy (the tests check
//! it against libm to 2 ulp). The forward kinematics use the same functions, so the numerical
//! solver of the IK benchmark gains as much from them as the analytic one.

/// `atan(0.5)` and `atan(1)` split into a double and its remainder, and the coefficients of the
/// odd polynomial of atan on [-7/16, 7/16]: fdlibm's `s_atan.c` (Copyright (C) 1993 by Sun
/// Microsystems, Inc. All rights reserved. Developed at SunPro, a Sun Microsystems, Inc.
/// business. Permission to use, copy, modify, and distribute this software is freely granted,
/// provided that this notice is preserved.)
const ATAN_HALF: (f64, f64) = (4.636_476_090_008_061e-1, 2.269_877_745_296_168_7e-17);
const ATAN_ONE: (f64, f64) = (7.853_981_633_974_483e-1, 3.061_616_997_868_383e-17);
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
const HALF_PI: (f64, f64) = (1.570_796_326_794_896_6, 6.123_233_995_736_766e-17);
const PI: (f64, f64) = (3.141_592_653_589_793, 1.224_646_799_147_353_2e-16);

/// Outside [TINY, LARGE] for the larger of |x| and |y| the argument reduction could overflow,
/// or choose its range from subnormal products. Such inputs (zeros, infinities and NaN too) go
/// to libm, behind a branch that the kinematics' unit-scale arguments never take.
const LARGE: f64 = 1e300;
const TINY: f64 = 1e-300;

/// `atan2(y, x)` in [-pi, pi], with libm's special values (signed zeros included).
#[inline]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let d = ax.max(ay);
    if !(ax < LARGE && ay < LARGE && d >= TINY) {
        return libm::atan2(y, x);
    }
    // atan2(ay, ax) = atan(n / d), or pi/2 minus it when the two were swapped.
    let swapped = f64::from(u8::from(ay > ax));
    let n = ax.min(ay);
    // fdlibm's ranges of t = n / d, chosen without dividing: [0, 7/16) is evaluated as is,
    // [7/16, 11/16) as atan(1/2) + atan((2t - 1) / (2 + t)), [11/16, 1] as
    // atan(1) + atan((t - 1) / (t + 1)). Written over n and d, each needs one division.
    let range = usize::from(n > 0.4375 * d) + usize::from(n > 0.6875 * d);
    const NUMERATOR: [(f64, f64); 3] = [(1.0, 0.0), (2.0, -1.0), (1.0, -1.0)];
    const DENOMINATOR: [(f64, f64); 3] = [(0.0, 1.0), (1.0, 2.0), (1.0, 1.0)];
    const OFFSET: [(f64, f64); 3] = [(0.0, 0.0), ATAN_HALF, ATAN_ONE];
    let (pn, pd) = NUMERATOR[range];
    let (qn, qd) = DENOMINATOR[range];
    let (hi, lo) = OFFSET[range];
    let t = (pn * n + pd * d) / (qn * n + qd * d);
    let z = t * t;
    let w = z * z;
    let c = &ATAN_COEFFICIENTS;
    let odd = z * (c[0] + w * (c[2] + w * (c[4] + w * (c[6] + w * (c[8] + w * c[10])))));
    let even = w * (c[1] + w * (c[3] + w * (c[5] + w * (c[7] + w * c[9]))));
    // With hi = lo = 0 this is exactly fdlibm's t - t (odd + even).
    let first_octant = hi - ((t * (odd + even) - lo) - t);
    // The quadrant by multiplications by exactly 0 or 1: one of the two terms is exactly zero.
    let first_quadrant = swapped * (HALF_PI.0 - (first_octant - HALF_PI.1))
        + (1.0 - swapped) * first_octant;
    let negative_x = f64::from(u8::from(x.is_sign_negative()));
    let upper_half = negative_x * (PI.0 - (first_quadrant - PI.1)) + (1.0 - negative_x) * first_quadrant;
    upper_half.copysign(y)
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

    /// Distance in units in the last place between two doubles of the same sign.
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
    fn atan2_matches_libm_within_two_ulps() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst = (0, 0.0, 0.0);
        for i in 0..2_000_000 {
            // Unit-scale pairs (the kinematics' case), then pairs spread over many magnitudes.
            let (y, x) = if i % 2 == 0 {
                (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
            } else {
                let scale = |r: &mut ChaCha8Rng| {
                    let v: f64 = r.random_range(-1.0..1.0);
                    v * 10f64.powi(r.random_range(-300..300))
                };
                (scale(&mut rng), scale(&mut rng))
            };
            let e = ulps(atan2(y, x), libm::atan2(y, x));
            if e > worst.0 {
                worst = (e, y, x);
            }
        }
        assert!(worst.0 <= 2, "atan2({}, {}) is {} ulp from libm", worst.1, worst.2, worst.0);
    }

    #[test]
    fn atan2_is_accurate_at_the_range_ends_and_axes() {
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
        for t in [0.4375, 0.6875, 1.0, 0.4375 - 1e-16, 0.6875 + 1e-16] {
            for (sy, sx) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                for (y, x) in [(t * sy, sx), (sy, t * sx)] {
                    assert!(ulps(atan2(y, x), libm::atan2(y, x)) <= 2, "atan2({y}, {x})");
                }
            }
        }
        // On the axes and the diagonal: the correctly rounded angle, or one ulp from it (libm
        // answers an axis from a table; here pi - pi/2 is rounded once more).
        for (y, x, angle) in [
            (1.0, 1.0, FRAC_PI_4),
            (1.0, 0.0, FRAC_PI_2),
            (-1.0, -0.0, -FRAC_PI_2),
            (0.0, -1.0, PI),
            (-0.0, -1.0, -PI),
            (0.0, 1.0, 0.0),
        ] {
            assert!(ulps(atan2(y, x), angle) <= 1, "atan2({y}, {x}) = {}", atan2(y, x));
        }
    }

    #[test]
    fn atan2_special_values_are_libms() {
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            1e300,
            -2e300,
            f64::MAX,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for y in special {
            for x in special {
                let (ours, theirs) = (atan2(y, x), libm::atan2(y, x));
                let same = ours.to_bits() == theirs.to_bits()
                    || (ours.is_nan() && theirs.is_nan())
                    || ulps(ours, theirs) <= 2;
                assert!(same, "atan2({y:e}, {x:e}) = {ours:e}, libm {theirs:e}");
            }
        }
    }
}
