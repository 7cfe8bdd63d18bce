//! Sensor noise: Gaussian depth noise, structured-light disparity quantisation and missing
//! pixels, in that order, from a seeded stream per frame and row (so a frame is the same on
//! one thread and on all cores).

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

use super::{CameraError, DepthImage};

/// Disparity quantisation of a structured-light sensor: depth z is measured through the
/// disparity `f * b / z` (focal length f in the sensor's own pixels, baseline b), which the
/// sensor resolves in steps of `step_px`; the depth step therefore grows as z^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisparityQuantisation {
    /// Projector-to-sensor baseline, m (Kinect v1: 0.075).
    pub baseline_m: f64,
    /// Focal length of the sensor's native resolution, pixels (Kinect v1: 580 at 640 x 480);
    /// independent of the rendered resolution, because quantisation happens in the sensor.
    pub focal_px: f64,
    /// Disparity resolution, pixels (Kinect v1: 1/8).
    pub step_px: f64,
}

impl Default for DisparityQuantisation {
    /// Kinect v1: 7.5 cm baseline, 580 px focal length, 1/8 px disparity steps (3.0 mm depth
    /// steps at 1.02 m).
    fn default() -> Self {
        DisparityQuantisation {
            baseline_m: 0.075,
            focal_px: 580.0,
            step_px: 0.125,
        }
    }
}

impl DisparityQuantisation {
    /// `z` snapped to the nearest measurable depth.
    pub fn apply(&self, z: f64) -> f64 {
        let fb = self.focal_px * self.baseline_m;
        let d = (fb / z / self.step_px).round() * self.step_px;
        if d > 0.0 {
            fb / d
        } else {
            f64::NAN
        }
    }
}

/// The noise models; all off by default (a perfect sensor).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthNoise {
    /// Seed of the noise stream (frame `k` of a camera always gets the same noise).
    pub seed: u64,
    /// Standard deviation of Gaussian depth noise at depth 0, m (0: off).
    pub sigma_m: f64,
    /// Growth of the standard deviation with depth: sigma(z) = sigma_m + sigma_per_m2 * z^2,
    /// 1/m.
    pub sigma_per_m2: f64,
    /// Probability that a pixel reads as missing (NaN), 0..=1.
    pub missing_probability: f64,
    /// Disparity quantisation, `None`: off.
    pub quantisation: Option<DisparityQuantisation>,
}

impl Default for DepthNoise {
    fn default() -> Self {
        Self::off()
    }
}

impl DepthNoise {
    /// No noise at all.
    pub fn off() -> Self {
        DepthNoise {
            seed: 0,
            sigma_m: 0.0,
            sigma_per_m2: 0.0,
            missing_probability: 0.0,
            quantisation: None,
        }
    }

    /// A Kinect v1 like sensor: sigma(z) = 1.2 mm + 0.6 mm/m^2 z^2 (1.8 mm at 1.02 m, close to
    /// the 1.9 mm of Nguyen, Izadi and Lovell 2012, sigma = 1.2 mm + 1.9 mm (z - 0.4 m)^2),
    /// 1 % missing pixels and the default [`DisparityQuantisation`].
    pub fn kinect_like(seed: u64) -> Self {
        DepthNoise {
            seed,
            sigma_m: 0.0012,
            sigma_per_m2: 0.0006,
            missing_probability: 0.01,
            quantisation: Some(DisparityQuantisation::default()),
        }
    }

    /// True when every model is off.
    pub fn is_off(&self) -> bool {
        self.sigma_m == 0.0
            && self.sigma_per_m2 == 0.0
            && self.missing_probability == 0.0
            && self.quantisation.is_none()
    }

    /// Checks every field; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), CameraError> {
        let check = |name: &str, v: f64, max: f64, allowed: &str| {
            if v.is_finite() && (0.0..=max).contains(&v) {
                Ok(())
            } else {
                Err(CameraError::invalid(format!("noise.{name}"), v, allowed))
            }
        };
        check("sigma_m", self.sigma_m, 0.1, "0..=0.1 m")?;
        check("sigma_per_m2", self.sigma_per_m2, 0.1, "0..=0.1 1/m")?;
        check(
            "missing_probability",
            self.missing_probability,
            1.0,
            "0..=1",
        )?;
        if let Some(q) = &self.quantisation {
            for (name, v) in [
                ("quantisation.baseline_m", q.baseline_m),
                ("quantisation.focal_px", q.focal_px),
                ("quantisation.step_px", q.step_px),
            ] {
                if !(v.is_finite() && v > 0.0 && v <= 1e5) {
                    return Err(CameraError::invalid(
                        format!("noise.{name}"),
                        v,
                        "> 0 and <= 1e5",
                    ));
                }
            }
        }
        Ok(())
    }

    /// Adds the noise of frame `frame` to `image`; results outside `near..far` read as
    /// missing.
    pub(super) fn apply(&self, image: &mut DepthImage, frame: u64, near: f64, far: f64) {
        if self.is_off() {
            return;
        }
        let width = image.width() as usize;
        let seed = self.seed;
        image
            .data_mut()
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(v, row)| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                // One stream per (frame, row): independent of how rows are scheduled.
                rng.set_stream(frame.wrapping_mul(1 << 20).wrapping_add(v as u64));
                for d in row.iter_mut() {
                    if !d.is_finite() {
                        continue;
                    }
                    let mut z = f64::from(*d);
                    let sigma = self.sigma_m + self.sigma_per_m2 * z * z;
                    if sigma > 0.0 {
                        let n: f64 = StandardNormal.sample(&mut rng);
                        z += sigma * n;
                    }
                    if let Some(q) = &self.quantisation {
                        z = q.apply(z);
                    }
                    let missing = self.missing_probability > 0.0
                        && rng.random_range(0.0..1.0) < self.missing_probability;
                    *d = if missing || !(z >= near && z < far) {
                        f32::NAN
                    } else {
                        z as f32
                    };
                }
            });
    }
}
