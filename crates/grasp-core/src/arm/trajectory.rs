//! Joint-space point-to-point motion (the robot's PTP mode, thesis eq. 4.3.45):
//! `q(t) = q0 + 3 (qf - q0) t^2 / T^2 - 2 (qf - q0) t^3 / T^3`, at rest at both ends.

use serde::{Deserialize, Serialize};

use super::error::{ensure_finite, KinematicsError};
use super::model::{ArmModel, Joints, JOINT_COUNT};
use crate::float_text::compact;

/// Limits that set the duration of a PTP motion.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryLimits {
    /// Fraction of each joint's maximum speed to use, in (0, 1] (KUKA's velocity override).
    pub speed_scale: f64,
    /// Optional joint acceleration limit, rad/s^2, applied to every joint.
    pub max_acceleration: Option<f64>,
    /// Shortest motion, seconds (a zero-length move still takes this long).
    pub min_duration: f64,
}

impl Default for TrajectoryLimits {
    fn default() -> Self {
        TrajectoryLimits {
            speed_scale: 1.0,
            max_acceleration: None,
            min_duration: 0.0,
        }
    }
}

impl TrajectoryLimits {
    fn validate(&self) -> Result<(), KinematicsError> {
        let bad = |field: &str, value: f64, expected: &str| KinematicsError::InvalidInput {
            field: field.into(),
            value: compact(value),
            expected: expected.into(),
        };
        if !(self.speed_scale.is_finite() && self.speed_scale > 0.0 && self.speed_scale <= 1.0) {
            return Err(bad("speed_scale", self.speed_scale, "a fraction in (0, 1]"));
        }
        if !(self.min_duration.is_finite() && self.min_duration >= 0.0) {
            return Err(bad("min_duration", self.min_duration, "a duration >= 0 s"));
        }
        if let Some(a) = self.max_acceleration {
            if !(a.is_finite() && a > 0.0) {
                return Err(bad(
                    "max_acceleration",
                    a,
                    "a positive acceleration in rad/s^2",
                ));
            }
        }
        Ok(())
    }
}

/// One cubic PTP motion between two joint vectors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    /// Start joints.
    pub start: Joints,
    /// End joints.
    pub end: Joints,
    /// Duration, seconds.
    pub duration: f64,
}

impl JointTrajectory {
    /// The fastest cubic from `start` to `end` whose peak joint speeds (1.5 |dq| / T) stay
    /// within the arm's limits scaled by `limits.speed_scale`, and whose peak accelerations
    /// (6 |dq| / T^2) stay within `limits.max_acceleration`.
    pub fn ptp(
        arm: &ArmModel,
        start: &Joints,
        end: &Joints,
        limits: &TrajectoryLimits,
    ) -> Result<Self, KinematicsError> {
        ensure_finite("start", start)?;
        ensure_finite("end", end)?;
        limits.validate()?;
        let speed = arm.max_joint_speed();
        let mut duration = limits.min_duration;
        for i in 0..JOINT_COUNT {
            let delta = (end[i] - start[i]).abs();
            duration = duration.max(1.5 * delta / (speed[i] * limits.speed_scale));
            if let Some(a) = limits.max_acceleration {
                duration = duration.max((6.0 * delta / a).sqrt());
            }
        }
        Ok(JointTrajectory {
            start: *start,
            end: *end,
            duration,
        })
    }

    fn normalised_time(&self, t: f64) -> f64 {
        if self.duration <= 0.0 {
            1.0
        } else {
            (t / self.duration).clamp(0.0, 1.0)
        }
    }

    /// Joints at time `t` (clamped to [0, duration]).
    pub fn position(&self, t: f64) -> Joints {
        let s = self.normalised_time(t);
        let blend = s * s * (3.0 - 2.0 * s);
        std::array::from_fn(|i| self.start[i] + (self.end[i] - self.start[i]) * blend)
    }

    /// Joint velocities at time `t`, rad/s.
    pub fn velocity(&self, t: f64) -> Joints {
        if self.duration <= 0.0 || !(0.0..=self.duration).contains(&t) {
            return [0.0; JOINT_COUNT];
        }
        let s = t / self.duration;
        let rate = 6.0 * s * (1.0 - s) / self.duration;
        std::array::from_fn(|i| (self.end[i] - self.start[i]) * rate)
    }

    /// Joint accelerations at time `t`, rad/s^2.
    pub fn acceleration(&self, t: f64) -> Joints {
        if self.duration <= 0.0 || !(0.0..=self.duration).contains(&t) {
            return [0.0; JOINT_COUNT];
        }
        let s = t / self.duration;
        let rate = 6.0 * (1.0 - 2.0 * s) / (self.duration * self.duration);
        std::array::from_fn(|i| (self.end[i] - self.start[i]) * rate)
    }
}

/// A sequence of PTP motions, one after the other.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PtpPath {
    /// The motions, in order.
    pub segments: Vec<JointTrajectory>,
}

impl PtpPath {
    /// Total duration, seconds.
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s.duration).sum()
    }

    /// Index of the segment active at `t` and the time within it (`None` for an empty path).
    pub fn segment_at(&self, t: f64) -> Option<(usize, f64)> {
        let mut start = 0.0;
        for (i, segment) in self.segments.iter().enumerate() {
            if t <= start + segment.duration || i + 1 == self.segments.len() {
                return Some((i, t - start));
            }
            start += segment.duration;
        }
        None
    }

    /// Joints at time `t`, or `None` for an empty path.
    pub fn position(&self, t: f64) -> Option<Joints> {
        self.segment_at(t)
            .map(|(i, local)| self.segments[i].position(local))
    }

    /// Sample times at `rate_hz` from 0 to the end (the end itself included) and the segment
    /// each belongs to.
    pub fn sample_times(&self, rate_hz: f64) -> Result<Vec<f64>, KinematicsError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0) {
            return Err(KinematicsError::InvalidInput {
                field: "rate_hz".into(),
                value: compact(rate_hz),
                expected: "a rate in (0, 100000] Hz".into(),
            });
        }
        let total = self.duration();
        let count = (total * rate_hz).floor() as usize;
        let mut times: Vec<f64> = (0..=count).map(|k| k as f64 / rate_hz).collect();
        if times.last().is_some_and(|t| total - t > 1e-12) {
            times.push(total);
        }
        Ok(times)
    }

    /// Joints sampled at `rate_hz` (see [`PtpPath::sample_times`]).
    pub fn sample(&self, rate_hz: f64) -> Result<Vec<(f64, Joints)>, KinematicsError> {
        let times = self.sample_times(rate_hz)?;
        Ok(times
            .into_iter()
            .filter_map(|t| self.position(t).map(|q| (t, q)))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cubic_respects_speed_limits_and_ends_at_rest() {
        let arm = ArmModel::iiwa14();
        let start = [0.0; 7];
        let end = [1.0, -0.5, 0.2, 0.0, 2.0, 0.1, -1.0];
        let traj = JointTrajectory::ptp(&arm, &start, &end, &TrajectoryLimits::default()).unwrap();
        // Joint 1 moves 1 rad at 85 deg/s and joint 5 2 rad at 130 deg/s: joint 5 sets T.
        let expected = 1.5 * 2.0 / 130f64.to_radians();
        assert!((traj.duration - expected).abs() < 1e-12);
        assert_eq!(traj.position(0.0), start);
        assert_eq!(traj.position(traj.duration), end);
        assert_eq!(traj.velocity(0.0), [0.0; 7]);
        let peak = traj.velocity(0.5 * traj.duration);
        for (v, limit) in peak.iter().zip(arm.max_joint_speed()) {
            assert!(v.abs() <= limit * (1.0 + 1e-12));
        }
        assert!((peak[4].abs() - 130f64.to_radians()).abs() < 1e-9);
        // Finite-difference check of the velocity.
        let t = 0.3 * traj.duration;
        let h = 1e-6;
        let fd = (traj.position(t + h)[0] - traj.position(t - h)[0]) / (2.0 * h);
        assert!((fd - traj.velocity(t)[0]).abs() < 1e-6);
    }

    #[test]
    fn sampling_includes_the_end() {
        let arm = ArmModel::iiwa14();
        let path = PtpPath {
            segments: vec![
                JointTrajectory::ptp(&arm, &[0.0; 7], &[0.1; 7], &TrajectoryLimits::default())
                    .unwrap(),
                JointTrajectory::ptp(&arm, &[0.1; 7], &[0.3; 7], &TrajectoryLimits::default())
                    .unwrap(),
            ],
        };
        let samples = path.sample(250.0).unwrap();
        assert_eq!(samples[0].1, [0.0; 7]);
        let last = samples.last().unwrap();
        assert!((last.0 - path.duration()).abs() < 1e-12);
        assert_eq!(last.1, [0.3; 7]);
        assert!(path.sample(0.0).is_err());
        assert!(path.sample(f64::NAN).is_err());
    }

    #[test]
    fn bad_limits_are_refused() {
        let arm = ArmModel::iiwa14();
        let limits = TrajectoryLimits {
            speed_scale: 1.5,
            ..Default::default()
        };
        let err = JointTrajectory::ptp(&arm, &[0.0; 7], &[0.1; 7], &limits).unwrap_err();
        assert!(err.to_string().contains("speed_scale"));
    }
}
