//! Numbers in error messages, written compactly.
//!
//! `f64`'s `Display` never uses an exponent: `1e300` prints as 301 digits and `1e-300` as a
//! "0." followed by 299 zeros. Every error type of the crate that shows a float the user gave
//! formats it with [`Compact`] (or [`compact`]), which keeps plain decimals for ordinary
//! magnitudes and switches to scientific notation outside them.

use std::fmt;

/// Smallest magnitude written as a plain decimal; below it, scientific notation.
const PLAIN_FROM: f64 = 1e-4;

/// Magnitude from which scientific notation is used.
const SCIENTIFIC_FROM: f64 = 1e6;

/// A float that displays compactly: the shortest round-trip decimal (`0.25`, `-3.5`,
/// `123456.5`) for zero and magnitudes in [1e-4, 1e6), the shortest round-trip scientific form
/// (`1e300`, `2.5e-7`) outside, and `NaN`, `inf`, `-inf` as they are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compact(pub f64);

impl fmt::Display for Compact {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        let magnitude = v.abs();
        if !v.is_finite() || v == 0.0 || (PLAIN_FROM..SCIENTIFIC_FROM).contains(&magnitude) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

impl From<f32> for Compact {
    fn from(v: f32) -> Self {
        // Through the shortest decimal of the f32, so that 0.1f32 shows as 0.1, not as the
        // f64 0.10000000149011612.
        Compact(v.to_string().parse().unwrap_or(f64::from(v)))
    }
}

/// `v` written as [`Compact`] does.
pub fn compact(v: f64) -> String {
    Compact(v).to_string()
}

/// A value as an error message shows it: floats as [`Compact`] does, everything else as it
/// displays. The `invalid(field, value, allowed)` constructors of the error types take it, so
/// that every float they are handed prints compactly without each caller wrapping it.
pub trait ErrorText {
    /// The text of the value in an error message.
    fn error_text(&self) -> String;
}

impl ErrorText for f64 {
    fn error_text(&self) -> String {
        compact(*self)
    }
}

impl ErrorText for f32 {
    fn error_text(&self) -> String {
        Compact::from(*self).to_string()
    }
}

impl ErrorText for Compact {
    fn error_text(&self) -> String {
        self.to_string()
    }
}

impl ErrorText for str {
    fn error_text(&self) -> String {
        self.to_owned()
    }
}

impl ErrorText for String {
    fn error_text(&self) -> String {
        self.clone()
    }
}

impl<T: ErrorText + ?Sized> ErrorText for &T {
    fn error_text(&self) -> String {
        (**self).error_text()
    }
}

macro_rules! displayed_as_is {
    ($($t:ty),*) => {$(
        impl ErrorText for $t {
            fn error_text(&self) -> String {
                self.to_string()
            }
        }
    )*};
}

displayed_as_is!(u8, u16, u32, u64, usize, i8, i16, i32, i64, isize, bool, char);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_inside_the_range_scientific_outside() {
        for (v, text) in [
            (0.0, "0"),
            (-0.0, "-0"),
            (0.25, "0.25"),
            (-3.5, "-3.5"),
            (123456.5, "123456.5"),
            (1e-4, "0.0001"),
            (999999.0, "999999"),
            (1e6, "1e6"),
            (1e300, "1e300"),
            (-2.5e-7, "-2.5e-7"),
            (f64::MAX, "1.7976931348623157e308"),
            (f64::MIN_POSITIVE, "2.2250738585072014e-308"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
            (f64::NEG_INFINITY, "-inf"),
        ] {
            assert_eq!(compact(v), text, "{v:?}");
        }
        assert_eq!(Compact::from(0.1f32).to_string(), "0.1");
        assert_eq!(Compact::from(3e38f32).to_string(), "3e38");
        assert_eq!(1e300.error_text(), "1e300");
        assert_eq!(2.5f32.error_text(), "2.5");
        assert_eq!(u64::MAX.error_text(), "18446744073709551615");
        assert_eq!("text".error_text(), "text");
    }
}
