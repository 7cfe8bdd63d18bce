use std::fmt;

use serde::{Deserialize, Serialize};

use super::error::KinematicsError;
use super::model::Joints;
use crate::float_text::compact;

/// Configuration set CS = (sign q2, sign q4, sign q6), with +1 for q >= 0 (thesis eq. 4.3.2).
///
/// For a given pose and arm angle the iiwa has up to eight inverse-kinematics solutions, one per
/// configuration set. Within one set the joints vary continuously with the arm angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ConfigurationSet {
    shoulder: i8,
    elbow: i8,
    wrist: i8,
}

fn sign_of(q: f64) -> i8 {
    if q >= 0.0 {
        1
    } else {
        -1
    }
}

impl ConfigurationSet {
    /// Builds a set from three signs, each +1 or -1.
    pub fn new(shoulder: i8, elbow: i8, wrist: i8) -> Result<Self, KinematicsError> {
        for (name, s) in [("shoulder", shoulder), ("elbow", elbow), ("wrist", wrist)] {
            if s != 1 && s != -1 {
                return Err(KinematicsError::InvalidInput {
                    field: format!("cs.{name}"),
                    value: s.to_string(),
                    expected: "+1 or -1".into(),
                });
            }
        }
        Ok(ConfigurationSet {
            shoulder,
            elbow,
            wrist,
        })
    }

    /// Builds a set from three signs given as numbers (from Python, a file), each exactly
    /// +1.0 or -1.0; anything else is refused naming the sign and the value given.
    pub fn from_sign_values(signs: [f64; 3]) -> Result<Self, KinematicsError> {
        let names = ["shoulder", "elbow", "wrist"];
        let mut out = [0i8; 3];
        for ((name, value), sign) in names.into_iter().zip(signs).zip(&mut out) {
            *sign = if value == 1.0 {
                1
            } else if value == -1.0 {
                -1
            } else {
                return Err(KinematicsError::InvalidInput {
                    field: format!("cs.{name}"),
                    value: compact(value),
                    expected: "+1 or -1".into(),
                });
            };
        }
        Self::new(out[0], out[1], out[2])
    }

    /// The set a joint vector belongs to.
    pub fn of_joints(q: &Joints) -> Self {
        ConfigurationSet {
            shoulder: sign_of(q[1]),
            elbow: sign_of(q[3]),
            wrist: sign_of(q[5]),
        }
    }

    /// All eight sets, in index order.
    pub fn all() -> [ConfigurationSet; 8] {
        std::array::from_fn(|i| Self::from_index(i as u8).unwrap_or_default())
    }

    /// Set number `index` in 0..8: bit 0 is the shoulder (set = negative), bit 1 the elbow,
    /// bit 2 the wrist.
    pub fn from_index(index: u8) -> Result<Self, KinematicsError> {
        if index >= 8 {
            return Err(KinematicsError::InvalidInput {
                field: "cs".into(),
                value: index.to_string(),
                expected: "an index in 0..=7".into(),
            });
        }
        let bit = |b: u8| if index & (1 << b) != 0 { -1 } else { 1 };
        Ok(ConfigurationSet {
            shoulder: bit(0),
            elbow: bit(1),
            wrist: bit(2),
        })
    }

    /// Index in 0..8, the inverse of [`ConfigurationSet::from_index`].
    pub fn index(&self) -> u8 {
        let bit = |s: i8, b: u8| if s < 0 { 1 << b } else { 0 };
        bit(self.shoulder, 0) | bit(self.elbow, 1) | bit(self.wrist, 2)
    }

    /// Sign of joint 2 as a float.
    pub fn shoulder(&self) -> f64 {
        f64::from(self.shoulder)
    }

    /// Sign of joint 4 as a float.
    pub fn elbow(&self) -> f64 {
        f64::from(self.elbow)
    }

    /// Sign of joint 6 as a float.
    pub fn wrist(&self) -> f64 {
        f64::from(self.wrist)
    }

    /// The signs as integers `[sign q2, sign q4, sign q6]`.
    pub fn signs(&self) -> [i8; 3] {
        [self.shoulder, self.elbow, self.wrist]
    }

    /// Number of signs that differ from `other`.
    pub fn distance(&self, other: &ConfigurationSet) -> u32 {
        (self.index() ^ other.index()).count_ones()
    }
}

impl Default for ConfigurationSet {
    /// The elbow-up set used for top-down grasps: (+1, -1, +1).
    fn default() -> Self {
        ConfigurationSet {
            shoulder: 1,
            elbow: -1,
            wrist: 1,
        }
    }
}

impl fmt::Display for ConfigurationSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let c = |s: i8| if s > 0 { '+' } else { '-' };
        write!(
            f,
            "({}, {}, {})",
            c(self.shoulder),
            c(self.elbow),
            c(self.wrist)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_round_trip_and_signs() {
        for i in 0..8u8 {
            let cs = ConfigurationSet::from_index(i).unwrap();
            assert_eq!(cs.index(), i);
            let [a, b, c] = cs.signs();
            assert_eq!(ConfigurationSet::new(a, b, c).unwrap(), cs);
        }
        assert!(ConfigurationSet::from_index(8).is_err());
        assert!(ConfigurationSet::new(0, 1, 1).is_err());
        let q = [0.0, -0.1, 0.0, 0.0, 0.0, 0.2, 0.0];
        assert_eq!(ConfigurationSet::of_joints(&q).signs(), [-1, 1, 1]);
    }
}
