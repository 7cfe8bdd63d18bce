//! Object perception from the top-down depth image (SPEC section 4, thesis section 4.5):
//! height, outline, position and yaw of the object on the table, from the image alone.
//!
//! [`perceive`] runs the pipeline on one [`DepthImage`]:
//!
//! 1. every measured pixel is back-projected through the pinhole model and expressed as its
//!    height above the table plane (for the straight-down camera this is exactly `D - depth`,
//!    so everything below is the depth image of the thesis; the general form keeps working for
//!    a tilted camera, whose table depth varies across the image);
//! 2. pixels higher than [`PerceptionConfig::max_object_height_m`] are *occluders* (gripper,
//!    arm); the rest are thresholded by Otsu's method on their height histogram (0.5 mm
//!    bins), floored at the table level plus [`PerceptionConfig::min_height_m`] or
//!    [`PerceptionConfig::noise_sigmas`] times the table noise (estimated from the pixels below
//!    the table level, which only noise can put there), so a flat empty table is not split into
//!    two classes of noise;
//! 3. missing and below-threshold pixels with at least three foreground 4-neighbours are
//!    filled (a missing or noisy pixel on an object would otherwise notch its outline);
//! 4. 8-connected components (imageproc), the largest is the object; its outer border
//!    (imageproc's Suzuki-Abe border following) is moved half a pixel outwards (the true edge
//!    lies between the last pixel centre inside and the first outside) and back-projected at
//!    each border pixel's own depth, which puts the top-view silhouette into table coordinates
//!    whether a border pixel lies on a top face or a side wall;
//! 5. the object's position and yaw are the centroid and principal axis of the region inside
//!    that metric outline (Green's theorem over the polygon). Averaging back-projected mask
//!    pixels instead would weight the side walls a perspective camera sees near the image
//!    edges and pull the centroid by several millimetres towards them;
//! 6. the outline is resampled uniformly by arc length to [`PerceptionConfig::points`] points,
//!    counter-clockwise seen from above, starting where the ray from the centroid along +x
//!    leaves the outline;
//! 7. the height is the [`PerceptionConfig::height_percentile`] of the object pixels' heights
//!    counted from the top (eq. 4.5.1's `D - min(depth)`, robust to single noisy pixels).
//!
//! Scenes the estimate cannot be trusted in are reported as [`Degeneracy`], with the estimate
//! alongside where there is one. A scene with one blob and no other degeneracy is last tested
//! for two objects touching each other (one blob): the blob's top-view footprint, grown over
//! the low pixels Otsu's threshold left out, either has a narrow waist between two thick parts
//! (a distance-transform watershed) or splits at a height step into two nearly convex parts
//! side by side in a concave footprint ([`Degeneracy::ObjectsTouching`]; the method and its
//! measured margins are in `touching.rs`).
//!
//! Otsu's threshold is hand-written: imageproc's `otsu_level` takes a whole 8-bit image, and
//! here the histogram must leave out the missing and occluder pixels and keep sub-millimetre
//! bins. The camera benchmark (`trigrasp bench camera`, `grasp_tools::benchmark::camera`)
//! times both on the same frame.

use image::{GrayImage, Luma};
use imageproc::contours::{find_contours, BorderType};
use imageproc::region_labelling::{connected_components, Connectivity};
use serde::{Serialize, Serializer};
use thiserror::Error;

use crate::camera::{CameraError, DepthCamera, DepthImage};
use crate::float_text::ErrorText;

mod touching;

/// Height histogram bin for Otsu's threshold, m.
const BIN_M: f64 = 0.0005;

/// Largest depth change of the half-pixel extrapolation at the border, m.
const EXTRAPOLATION_M: f64 = 0.02;

/// What can go wrong in perception (degenerate scenes are results, not errors).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PerceptionError {
    /// A configuration value is out of its allowed range.
    #[error("invalid perception parameter: {field} = {value}; allowed: {allowed}")]
    InvalidParameter {
        /// Name of the offending field.
        field: String,
        /// The value that was given, formatted.
        value: String,
        /// The allowed range.
        allowed: String,
    },
    /// The image does not come from this camera.
    #[error("depth image is {got_w} x {got_h}, the camera renders {want_w} x {want_h}")]
    ImageSize {
        /// Image width.
        got_w: u32,
        /// Image height.
        got_h: u32,
        /// Camera width.
        want_w: u32,
        /// Camera height.
        want_h: u32,
    },
    /// Rendering the frame failed.
    #[error(transparent)]
    Camera(#[from] CameraError),
}

fn invalid(field: &str, value: impl ErrorText, allowed: &str) -> PerceptionError {
    PerceptionError::InvalidParameter {
        field: field.into(),
        value: value.error_text(),
        allowed: allowed.into(),
    }
}

/// When the task refreshes its perception.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Refresh {
    /// One picture at the start of each episode (the thesis).
    #[default]
    PerEpisode,
    /// A new picture every step (real-time vision; sees the object move and the gripper).
    PerStep,
}

/// How the object is separated from the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Threshold {
    /// Otsu's threshold on the height histogram, floored by the noise floor (SPEC section 4).
    #[default]
    Otsu,
    /// The noise floor alone: keeps the low parts of sloped objects (a wedge's thin end) that
    /// Otsu's threshold cuts off.
    NoiseFloor,
}

/// The perception parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PerceptionConfig {
    /// Height of the table top, world z, m.
    pub table_top_z: f64,
    /// Outline points (3..=4096; thesis: 32).
    pub points: usize,
    /// The object's height is this percentile of its pixels' heights counted from the top,
    /// percent (0..=50; 0 is eq. 4.5.1's minimum depth). 2 % keeps a sphere's top within
    /// 0.3 mm and ignores the highest 2 % of noisy pixels.
    pub height_percentile: f64,
    /// Least height above the table of object pixels, m (0.0005..=0.1).
    pub min_height_m: f64,
    /// Object pixels must also stand this many table-noise standard deviations above the
    /// table (0..=20).
    pub noise_sigmas: f64,
    /// Pixels higher than this above the table are occluders (gripper, arm), not object, m
    /// (0.01..=2). The tallest built-in object is 0.21 m.
    pub max_object_height_m: f64,
    /// Blobs smaller than this, or than 5 % of the largest blob, are noise, pixels
    /// (4..=1,000,000). The smallest built-in object covers about 150 pixels of the default
    /// camera.
    pub min_blob_pixels: usize,
    /// Thresholding method.
    pub threshold: Threshold,
    /// Refresh policy for the task ([`Vision`] applies it).
    pub refresh: Refresh,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            table_top_z: 0.0,
            points: 32,
            height_percentile: 2.0,
            min_height_m: 0.003,
            noise_sigmas: 3.0,
            max_object_height_m: 0.25,
            min_blob_pixels: 20,
            threshold: Threshold::Otsu,
            refresh: Refresh::PerEpisode,
        }
    }
}

impl PerceptionConfig {
    /// Checks every field; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), PerceptionError> {
        let range = |name: &str, v: f64, lo: f64, hi: f64, allowed: &str| {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(invalid(name, v, allowed))
            }
        };
        range(
            "table_top_z",
            self.table_top_z,
            -100.0,
            100.0,
            "-100..=100 m",
        )?;
        if !(3..=4096).contains(&self.points) {
            return Err(invalid("points", self.points, "3..=4096"));
        }
        range(
            "height_percentile",
            self.height_percentile,
            0.0,
            50.0,
            "0..=50 %",
        )?;
        range(
            "min_height_m",
            self.min_height_m,
            0.0005,
            0.1,
            "0.0005..=0.1 m",
        )?;
        range("noise_sigmas", self.noise_sigmas, 0.0, 20.0, "0..=20")?;
        range(
            "max_object_height_m",
            self.max_object_height_m,
            0.01,
            2.0,
            "0.01..=2 m",
        )?;
        if !(4..=1_000_000).contains(&self.min_blob_pixels) {
            return Err(invalid(
                "min_blob_pixels",
                self.min_blob_pixels,
                "4..=1000000",
            ));
        }
        Ok(())
    }
}

/// What was seen of the object.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectEstimate {
    /// Height above the table, m.
    pub height_m: f64,
    /// Centroid of the top-view region, world x, y, m.
    pub position: [f64; 2],
    /// Direction of the principal (long) axis, world frame, rad in (-pi/2, pi/2].
    pub yaw_rad: f64,
    /// Square root of the ratio of the region's principal second moments (1 for a disc or a
    /// square, where the yaw means nothing).
    pub elongation: f64,
    /// Area of the top-view region, m^2.
    pub area_m2: f64,
    /// Outline points, world x, y, m: uniform in arc length, counter-clockwise from above.
    pub outline: Vec<[f64; 2]>,
    /// Pixels of the object.
    pub pixels: usize,
    /// Height threshold that separated object from table, m.
    pub threshold_m: f64,
}

/// Why an estimate cannot be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Degeneracy {
    /// No blob above the table.
    NothingInView,
    /// The object touches the image border: part of it is out of view.
    CutByBorder,
    /// The object touches pixels of something above the object band (the gripper or arm):
    /// part of it may be hidden in their shadow.
    TouchingGripperShadow,
    /// More than one blob: another object in view.
    MultipleObjects,
    /// One blob that is two objects touching each other: a narrow waist between two thick
    /// parts of its top-view footprint, or two side-by-side parts of different heights in a
    /// concave footprint (see [`perceive`]).
    ObjectsTouching,
}

impl Degeneracy {
    /// snake_case name, as in the JSON.
    pub fn tag(self) -> &'static str {
        match self {
            Degeneracy::NothingInView => "nothing_in_view",
            Degeneracy::CutByBorder => "cut_by_border",
            Degeneracy::TouchingGripperShadow => "touching_gripper_shadow",
            Degeneracy::MultipleObjects => "multiple_objects",
            Degeneracy::ObjectsTouching => "objects_touching",
        }
    }
}

/// The result of [`perceive`].
#[derive(Debug, Clone, PartialEq)]
pub enum Perception {
    /// One object, fully in view.
    Object(ObjectEstimate),
    /// A scene the estimate cannot be trusted in.
    Degenerate {
        /// Why.
        reason: Degeneracy,
        /// The estimate of the largest blob, where there is one; use with care.
        partial: Option<ObjectEstimate>,
        /// Blobs of at least [`PerceptionConfig::min_blob_pixels`].
        blobs: usize,
    },
}

impl Perception {
    /// The estimate, only when the scene is not degenerate.
    pub fn object(&self) -> Option<&ObjectEstimate> {
        match self {
            Perception::Object(e) => Some(e),
            Perception::Degenerate { .. } => None,
        }
    }

    /// `ok` or the [`Degeneracy`] tag.
    pub fn status(&self) -> &'static str {
        match self {
            Perception::Object(_) => "ok",
            Perception::Degenerate { reason, .. } => reason.tag(),
        }
    }
}

impl Serialize for Perception {
    /// `{"status": "ok" | degeneracy, "blobs": n, "estimate": {...} | null}`.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct View<'a> {
            status: &'a str,
            blobs: usize,
            estimate: Option<&'a ObjectEstimate>,
        }
        let view = match self {
            Perception::Object(e) => View {
                status: "ok",
                blobs: 1,
                estimate: Some(e),
            },
            Perception::Degenerate {
                reason,
                partial,
                blobs,
            } => View {
                status: reason.tag(),
                blobs: *blobs,
                estimate: partial.as_ref(),
            },
        };
        view.serialize(s)
    }
}

/// Otsu's threshold of a histogram: the bin index `t` that maximises the between-class
/// variance of bins `..t` and `t..`; `None` when fewer than two bins are populated.
pub fn otsu_bin(hist: &[u32]) -> Option<usize> {
    let total: f64 = hist.iter().map(|&c| f64::from(c)).sum();
    let sum: f64 = hist
        .iter()
        .enumerate()
        .map(|(i, &c)| i as f64 * f64::from(c))
        .sum();
    let (mut w0, mut sum0) = (0.0, 0.0);
    let mut best: Option<(usize, f64)> = None;
    for t in 1..hist.len() {
        let c = f64::from(hist[t - 1]);
        w0 += c;
        sum0 += (t - 1) as f64 * c;
        let w1 = total - w0;
        if w0 == 0.0 || w1 == 0.0 {
            continue;
        }
        let d = sum0 / w0 - (sum - sum0) / w1;
        let between = w0 * w1 * d * d;
        if best.is_none_or(|(_, b)| between > b) {
            best = Some((t, between));
        }
    }
    best.map(|(t, _)| t)
}

/// Runs the pipeline of the [module documentation](self) on `image`, taken by `camera`.
pub fn perceive(
    camera: &DepthCamera,
    image: &DepthImage,
    config: &PerceptionConfig,
) -> Result<Perception, PerceptionError> {
    config.validate()?;
    let cc = camera.config();
    if image.width() != cc.width || image.height() != cc.height {
        return Err(PerceptionError::ImageSize {
            got_w: image.width(),
            got_h: image.height(),
            want_w: cc.width,
            want_h: cc.height,
        });
    }
    let (w, h) = (cc.width as usize, cc.height as usize);
    let depth = image.data();

    // 1. Heights above the table: world z of depth * ray is t_z + depth * (row 2 of R) . ray.
    let k = camera.intrinsics();
    let r = cc.pose.rotation.to_rotation_matrix();
    let rz = r.matrix().row(2);
    let base = cc.pose.translation.vector.z - config.table_top_z;
    let ax: Vec<f64> = (0..w)
        .map(|u| rz[0] * (u as f64 + 0.5 - k.cx) / k.fx)
        .collect();
    let mut heights = vec![f32::NAN; w * h];
    let top = config.max_object_height_m;
    // Besides the heights: the lowest and highest height of the object band (z <= top) and
    // the highest stored (f32) band height of each row and column, which give step 3's
    // bounding box of the foreground without another pass over the image. Heights a row at a
    // time, then the extremes per lane of LANES columns, with selects and strict comparisons
    // rather than branches, `min` and one accumulator, so that one pixel does not wait for
    // the one before (step 2's partial histograms serve the same end; timings in
    // `docs/benchmarks.md`). The results equal those of plain loops bit for bit.
    const LANES: usize = 8;
    let (mut lo8, mut hi8) = ([f64::INFINITY; LANES], [f64::NEG_INFINITY; LANES]);
    let mut row_max = vec![f64::NEG_INFINITY; h];
    let mut col_max = vec![f64::NEG_INFINITY; w];
    let mut z_row = vec![0.0f64; w];
    let n = w / LANES * LANES;
    for (v, (row, out)) in depth
        .chunks_exact(w)
        .zip(heights.chunks_exact_mut(w))
        .enumerate()
    {
        let ay = rz[1] * (v as f64 + 0.5 - k.cy) / k.fy + rz[2];
        let (row, out, z_row, ax) = (&row[..w], &mut out[..w], &mut z_row[..w], &ax[..w]);
        for u in 0..w {
            let d = f64::from(row[u]);
            // Where d is missing the product is NaN or infinite; the select makes it NaN.
            let z = base + d * (ax[u] + ay);
            z_row[u] = if d.is_finite() { z } else { f64::NAN };
            out[u] = z_row[u] as f32;
        }
        let mut rmax8 = [f64::NEG_INFINITY; LANES];
        let mut extremes = |z: f64, stored: f32, cmax: &mut f64, j: usize| {
            // NaN compares false: missing pixels stay out of the band.
            let band = z <= top;
            lo8[j] = if band && z < lo8[j] { z } else { lo8[j] };
            hi8[j] = if band && z > hi8[j] { z } else { hi8[j] };
            let s = f64::from(stored);
            let m = if s <= top { s } else { f64::NEG_INFINITY };
            rmax8[j] = if m > rmax8[j] { m } else { rmax8[j] };
            *cmax = if m > *cmax { m } else { *cmax };
        };
        for ((z8, o8), c8) in z_row[..n]
            .chunks_exact(LANES)
            .zip(out[..n].chunks_exact(LANES))
            .zip(col_max[..n].chunks_exact_mut(LANES))
        {
            for j in 0..LANES {
                extremes(z8[j], o8[j], &mut c8[j], j);
            }
        }
        for u in n..w {
            extremes(z_row[u], out[u], &mut col_max[u], 0);
        }
        row_max[v] = rmax8.into_iter().fold(f64::NEG_INFINITY, f64::max);
    }
    let lo = lo8.into_iter().fold(f64::INFINITY, f64::min);
    let hi = hi8.into_iter().fold(f64::NEG_INFINITY, f64::max);
    let nothing = |blobs| Perception::Degenerate {
        reason: Degeneracy::NothingInView,
        partial: None,
        blobs,
    };
    if !lo.is_finite() {
        return Ok(nothing(0));
    }

    // 2. Histogram of the object band, table level (its mode), noise floor, Otsu.
    let bins = (((hi - lo) / BIN_M).floor() as usize + 1).min(1 << 16);
    let bin_of = |z: f64| (((z - lo) / BIN_M) as usize).min(bins - 1);
    // Four partial histograms: most pixels are table and land in one bin, and a single
    // counter would serialise every increment on the one before. A pixel equal to the one
    // before it (the table of a noise-free frame, row after row) reuses its bin rather than
    // dividing again. Bin `bins` collects the pixels outside the band and is dropped.
    let mut part = vec![vec![0u32; bins + 1]; 4];
    let (mut last, mut last_bin) = (f32::NAN.to_bits(), bins);
    let mut bin = |z: f32| {
        if z.to_bits() != last {
            last = z.to_bits();
            let z = f64::from(z);
            last_bin = if z <= top { bin_of(z) } else { bins };
        }
        last_bin
    };
    let (quads, rest) = heights.split_at(heights.len() / 4 * 4);
    if let [p0, p1, p2, p3] = &mut part[..] {
        for q in quads.chunks_exact(4) {
            p0[bin(q[0])] += 1;
            p1[bin(q[1])] += 1;
            p2[bin(q[2])] += 1;
            p3[bin(q[3])] += 1;
        }
        for &z in rest {
            p0[bin(z)] += 1;
        }
    }
    let hist: Vec<u32> = (0..bins).map(|b| part.iter().map(|p| p[b]).sum()).collect();
    let mode = hist
        .iter()
        .enumerate()
        .max_by_key(|(_, &c)| c)
        .map_or(0, |(i, _)| i);
    let table = lo + (mode as f64 + 0.5) * BIN_M;
    let (mut below, mut n_below) = (0.0, 0u32);
    for (i, &c) in hist.iter().enumerate().take(mode) {
        let dz = lo + (i as f64 + 0.5) * BIN_M - table;
        below += f64::from(c) * dz * dz;
        n_below += c;
    }
    let sigma = if n_below > 0 {
        (below / f64::from(n_below)).sqrt()
    } else {
        0.0
    };
    let floor = table + config.min_height_m.max(config.noise_sigmas * sigma);
    let threshold = match (config.threshold, otsu_bin(&hist)) {
        (Threshold::Otsu, Some(t)) => floor.max(lo + t as f64 * BIN_M),
        _ => floor,
    };
    if hi <= threshold {
        return Ok(nothing(0));
    }

    // 3. Foreground mask in the bounding box of the candidate pixels, one pixel of margin.
    let is_fg = |i: usize| {
        let z = f64::from(heights[i]);
        z > threshold && z <= top
    };
    // A row (column) holds foreground exactly when its highest band pixel is above the
    // threshold.
    let above = |m: &f64| *m > threshold;
    let (Some(u0), Some(u1), Some(v0), Some(v1)) = (
        col_max.iter().position(above),
        col_max.iter().rposition(above),
        row_max.iter().position(above),
        row_max.iter().rposition(above),
    ) else {
        return Ok(nothing(0));
    };
    let (u0, v0) = (u0.saturating_sub(1), v0.saturating_sub(1));
    let (u1, v1) = ((u1 + 1).min(w - 1), (v1 + 1).min(h - 1));
    let (cw, ch) = (u1 - u0 + 1, v1 - v0 + 1);
    let mut mask = GrayImage::new(cw as u32, ch as u32);
    // Depths of the crop, with filled holes taking their foreground neighbours' mean.
    let mut crop_depth = vec![f32::NAN; cw * ch];
    for y in 0..ch {
        for x in 0..cw {
            let i = (y + v0) * w + (x + u0);
            if is_fg(i) {
                mask.put_pixel(x as u32, y as u32, Luma([255]));
                crop_depth[y * cw + x] = depth[i];
            } else if !depth[i].is_finite() || f64::from(heights[i]) <= top {
                let (u, v) = (x + u0, y + v0);
                let mut n = 0;
                let mut sum = 0.0;
                for (du, dv) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                    let (uu, vv) = (u as i64 + du, v as i64 + dv);
                    if uu >= 0 && vv >= 0 && (uu as usize) < w && (vv as usize) < h {
                        let j = vv as usize * w + uu as usize;
                        if is_fg(j) {
                            n += 1;
                            sum += depth[j];
                        }
                    }
                }
                if n >= 3 {
                    mask.put_pixel(x as u32, y as u32, Luma([255]));
                    crop_depth[y * cw + x] = if depth[i].is_finite() {
                        depth[i]
                    } else {
                        sum / n as f32
                    };
                }
            }
        }
    }

    // 4. Blobs; the largest is the object.
    let labels = connected_components(&mask, Connectivity::Eight, Luma([0u8]));
    let mut sizes: Vec<usize> = Vec::new();
    for p in labels.pixels() {
        let l = p.0[0] as usize;
        if l > 0 {
            if sizes.len() <= l {
                sizes.resize(l + 1, 0);
            }
            sizes[l] += 1;
        }
    }
    let Some((label, &pixels)) = sizes.iter().enumerate().max_by_key(|(_, &s)| s) else {
        return Ok(nothing(0));
    };
    // A fragment under 5 % of the object is noise or a chipped edge, not a second object.
    let significant = config.min_blob_pixels.max(pixels / 20);
    let blobs = sizes.iter().filter(|&&s| s >= significant).count();
    if pixels < config.min_blob_pixels {
        return Ok(nothing(0));
    }
    let label = label as u32;
    let in_blob = |x: i64, y: i64| {
        x >= 0
            && y >= 0
            && (x as usize) < cw
            && (y as usize) < ch
            && labels.get_pixel(x as u32, y as u32).0[0] == label
    };

    // Degeneracies, and the object's heights.
    let mut cut = false;
    let mut shadow = false;
    let mut object_heights = Vec::with_capacity(pixels);
    let mut blob_mask = GrayImage::new(cw as u32, ch as u32);
    for y in 0..ch {
        for x in 0..cw {
            if labels.get_pixel(x as u32, y as u32).0[0] != label {
                continue;
            }
            blob_mask.put_pixel(x as u32, y as u32, Luma([255]));
            let (u, v) = (x + u0, y + v0);
            let z = heights[v * w + u];
            if z.is_finite() {
                object_heights.push(z);
            }
            cut |= u == 0 || v == 0 || u == w - 1 || v == h - 1;
            if !shadow {
                for dv in -1i64..=1 {
                    for du in -1i64..=1 {
                        let (uu, vv) = (u as i64 + du, v as i64 + dv);
                        if uu >= 0 && vv >= 0 && (uu as usize) < w && (vv as usize) < h {
                            let z = f64::from(heights[vv as usize * w + uu as usize]);
                            shadow |= z > top;
                        }
                    }
                }
            }
        }
    }

    // 5. Outer border, half a pixel outwards, back-projected at its own depth.
    let contours = find_contours::<i64>(&blob_mask);
    let Some(border) = contours
        .iter()
        .filter(|c| c.border_type == BorderType::Outer && c.parent.is_none())
        .max_by_key(|c| c.points.len())
    else {
        return Ok(nothing(blobs));
    };
    let mut dense: Vec<[f64; 2]> = Vec::with_capacity(border.points.len());
    for p in &border.points {
        let (mut sx, mut sy) = (0.0f64, 0.0f64);
        for (dx, dy) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
            if !in_blob(p.x + dx, p.y + dy) {
                sx += dx as f64;
                sy += dy as f64;
            }
        }
        let n = sx.hypot(sy);
        let (sx, sy) = if n > 0.0 {
            (0.5 * sx / n, 0.5 * sy / n)
        } else {
            (0.0, 0.0)
        };
        let d = f64::from(crop_depth[p.y as usize * cw + p.x as usize]);
        if !d.is_finite() {
            continue;
        }
        // The visible surface continued half a pixel outwards: its depth extrapolated from
        // the neighbour inwards. Exact for a side wall (the shifted point stays on the wall)
        // and a flat top; on a sphere's far side it follows the surface towards the tangent
        // ray instead of stopping at the last pixel's hit (2-3 mm nearer the camera axis).
        let (ix, iy) = (
            p.x - sx.signum() as i64 * i64::from(sx.abs() > 0.2),
            p.y - sy.signum() as i64 * i64::from(sy.abs() > 0.2),
        );
        let d = if in_blob(ix, iy) && (ix, iy) != (p.x, p.y) {
            let di = f64::from(crop_depth[iy as usize * cw + ix as usize]);
            let step = (((ix - p.x).pow(2) + (iy - p.y).pow(2)) as f64).sqrt();
            if di.is_finite() {
                d + (0.5 * (d - di) / step).clamp(-EXTRAPOLATION_M, EXTRAPOLATION_M)
            } else {
                d
            }
        } else {
            d
        };
        let (u, v) = ((p.x as usize + u0) as f64, (p.y as usize + v0) as f64);
        let q = camera.back_project(u + 0.5 + sx, v + 0.5 + sy, d);
        dense.push([q.x, q.y]);
    }
    dense.dedup();
    if dense.len() > 1 && dense.first() == dense.last() {
        dense.pop();
    }
    if dense.len() < 3 {
        return Ok(nothing(blobs));
    }
    // The border is a staircase of pixel steps; a (1, 2, 1) / 4 filter along it halves the
    // steps' error on curved outlines (sphere: 2.9 to 2.0 mm largest error) and rounds a
    // box corner by a fraction of a pixel (measured in tests/rust/camera.rs).
    let n = dense.len();
    let dense: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let (a, b, c) = (dense[(i + n - 1) % n], dense[i], dense[(i + 1) % n]);
            [
                0.25 * (a[0] + c[0]) + 0.5 * b[0],
                0.25 * (a[1] + c[1]) + 0.5 * b[1],
            ]
        })
        .collect();

    let estimate = estimate_from_outline(dense, config, object_heights, pixels, threshold);
    let reason = if cut {
        Some(Degeneracy::CutByBorder)
    } else if shadow {
        Some(Degeneracy::TouchingGripperShadow)
    } else if blobs > 1 {
        Some(Degeneracy::MultipleObjects)
    } else {
        None
    };
    // Only a scene that is otherwise fine pays for the touching test.
    let reason = match reason {
        None if objects_touching(camera, image, &heights, &blob_mask, [u0, v0], floor, config) => {
            Some(Degeneracy::ObjectsTouching)
        }
        other => other,
    };
    Ok(match reason {
        None => Perception::Object(estimate),
        Some(reason) => Perception::Degenerate {
            reason,
            partial: Some(estimate),
            blobs,
        },
    })
}

/// Whether the blob (`blob`, a crop at `origin` of the image) is two objects touching
/// (see the `touching` module): its support is the blob grown, 8-connected, over every pixel
/// of the object band above the noise floor `floor`, so that a low object next to a tall one,
/// left out by Otsu's threshold, is part of the test.
fn objects_touching(
    camera: &DepthCamera,
    image: &DepthImage,
    heights: &[f32],
    blob: &GrayImage,
    origin: [usize; 2],
    floor: f64,
    config: &PerceptionConfig,
) -> bool {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let cw = blob.width() as usize;
    let top = config.max_object_height_m;
    let band = |i: usize| {
        let z = f64::from(heights[i]);
        z > floor && z <= top
    };
    let mut seen = vec![false; w * h];
    let mut support: Vec<usize> = Vec::new();
    for (i, m) in blob.pixels().enumerate() {
        if m.0[0] > 0 {
            let g = (i / cw + origin[1]) * w + (i % cw + origin[0]);
            seen[g] = true;
            support.push(g);
        }
    }
    let mut k = 0;
    while k < support.len() {
        let g = support[k];
        k += 1;
        let (x, y) = (g % w, g / w);
        for ny in y.saturating_sub(1)..(y + 2).min(h) {
            for nx in x.saturating_sub(1)..(x + 2).min(w) {
                let j = ny * w + nx;
                if !seen[j] && band(j) {
                    seen[j] = true;
                    support.push(j);
                }
            }
        }
    }
    let depth = image.data();
    let mut farthest = 0.0f64;
    let points: Vec<[f64; 3]> = support
        .iter()
        .filter(|&&g| depth[g].is_finite())
        .map(|&g| {
            let d = f64::from(depth[g]);
            farthest = farthest.max(d);
            let q = camera.back_project((g % w) as f64 + 0.5, (g / w) as f64 + 0.5, d);
            [q.x, q.y, q.z - config.table_top_z]
        })
        .collect();
    // The table seen around the support (a few pixels beyond its box).
    let (mut u0, mut v0, mut u1, mut v1) = (w, h, 0, 0);
    for &g in &support {
        (u0, v0, u1, v1) = (u0.min(g % w), v0.min(g / w), u1.max(g % w), v1.max(g / w));
    }
    let mut table = Vec::new();
    for v in v0.saturating_sub(4)..(v1 + 5).min(h) {
        for u in u0.saturating_sub(4)..(u1 + 5).min(w) {
            let g = v * w + u;
            if !seen[g] && depth[g].is_finite() && f64::from(heights[g]) <= floor {
                let q = camera.back_project(u as f64 + 0.5, v as f64 + 0.5, f64::from(depth[g]));
                table.push([q.x, q.y]);
            }
        }
    }
    let centre = camera.config().pose.translation.vector;
    // One cell per pixel where pixels are largest (nearest the table): no cell is skipped
    // between neighbouring pixels.
    touching::objects_touching(
        &points,
        &table,
        [centre.x, centre.y, centre.z - config.table_top_z],
        camera.pixel_footprint(farthest),
    )
}

/// Area, centroid and principal axis of the polygon, the resampled outline and the height.
fn estimate_from_outline(
    mut dense: Vec<[f64; 2]>,
    config: &PerceptionConfig,
    mut heights: Vec<f32>,
    pixels: usize,
    threshold: f64,
) -> ObjectEstimate {
    // Moments about the first vertex, for precision far from the origin.
    let o = dense[0];
    let n = dense.len();
    let (mut a2, mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for i in 0..n {
        let (x0, y0) = (dense[i][0] - o[0], dense[i][1] - o[1]);
        let j = (i + 1) % n;
        let (x1, y1) = (dense[j][0] - o[0], dense[j][1] - o[1]);
        let c = x0 * y1 - x1 * y0;
        a2 += c;
        sx += (x0 + x1) * c;
        sy += (y0 + y1) * c;
        sxx += (x0 * x0 + x0 * x1 + x1 * x1) * c;
        syy += (y0 * y0 + y0 * y1 + y1 * y1) * c;
        sxy += (x0 * y1 + 2.0 * x0 * y0 + 2.0 * x1 * y1 + x1 * y0) * c;
    }
    if a2 < 0.0 {
        dense.reverse();
    }
    let area = 0.5 * a2;
    let (centroid, yaw, elongation) = if area.abs() > 1e-12 {
        let (cx, cy) = (sx / (3.0 * a2), sy / (3.0 * a2));
        let mxx = sxx / (6.0 * a2) - cx * cx;
        let myy = syy / (6.0 * a2) - cy * cy;
        let mxy = sxy / (12.0 * a2) - cx * cy;
        let yaw = 0.5 * (2.0 * mxy).atan2(mxx - myy);
        let mean = 0.5 * (mxx + myy);
        let dev = (0.25 * (mxx - myy).powi(2) + mxy * mxy).sqrt();
        let elongation = if mean - dev > 0.0 {
            ((mean + dev) / (mean - dev)).sqrt()
        } else {
            f64::INFINITY
        };
        ([cx + o[0], cy + o[1]], yaw, elongation)
    } else {
        let m = dense
            .iter()
            .fold([0.0, 0.0], |s, p| [s[0] + p[0], s[1] + p[1]]);
        ([m[0] / n as f64, m[1] / n as f64], 0.0, 1.0)
    };
    // (-pi/2, pi/2]
    let yaw = if yaw <= -std::f64::consts::FRAC_PI_2 {
        yaw + std::f64::consts::PI
    } else {
        yaw
    };

    let outline = resample(&dense, centroid, config.points);
    let height = if heights.is_empty() {
        0.0
    } else {
        let rank =
            ((config.height_percentile / 100.0) * (heights.len() - 1) as f64).round() as usize;
        let (_, z, _) = heights.select_nth_unstable_by(rank, |a, b| b.total_cmp(a));
        f64::from(*z)
    };
    ObjectEstimate {
        height_m: height,
        position: centroid,
        yaw_rad: yaw,
        elongation,
        area_m2: area.abs(),
        outline,
        pixels,
        threshold_m: threshold,
    }
}

/// `points` points uniform in arc length along the closed polygon `dense`, starting where the
/// ray from `centroid` along +x crosses it last (or at the vertex nearest that direction when
/// it does not cross, for outlines that do not surround their centroid).
fn resample(dense: &[[f64; 2]], centroid: [f64; 2], points: usize) -> Vec<[f64; 2]> {
    let n = dense.len();
    // Start: the farthest +x crossing, as (edge index, fraction along it).
    let mut start: Option<(usize, f64, f64)> = None;
    for i in 0..n {
        let (a, b) = (dense[i], dense[(i + 1) % n]);
        let (ya, yb) = (a[1] - centroid[1], b[1] - centroid[1]);
        if (ya <= 0.0 && yb > 0.0) || (yb <= 0.0 && ya > 0.0) {
            let t = ya / (ya - yb);
            let x = a[0] + t * (b[0] - a[0]);
            if x > centroid[0] && start.is_none_or(|(_, _, best)| x > best) {
                start = Some((i, t, x));
            }
        }
    }
    let (i0, t0) = match start {
        Some((i, t, _)) => (i, t),
        None => {
            let angle = |p: &[f64; 2]| (p[1] - centroid[1]).atan2(p[0] - centroid[0]).abs();
            let i = (0..n)
                .min_by(|&i, &j| angle(&dense[i]).total_cmp(&angle(&dense[j])))
                .unwrap_or(0);
            (i, 0.0)
        }
    };
    let lerp =
        |a: [f64; 2], b: [f64; 2], t: f64| [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
    // The polygon re-ordered to begin at the start point (and close on it).
    let first = lerp(dense[i0], dense[(i0 + 1) % n], t0);
    let mut ring = Vec::with_capacity(n + 2);
    ring.push(first);
    for k in 1..=n {
        ring.push(dense[(i0 + k) % n]);
    }
    ring.push(first);
    let seg: Vec<f64> = ring
        .windows(2)
        .map(|p| (p[1][0] - p[0][0]).hypot(p[1][1] - p[0][1]))
        .collect();
    let total: f64 = seg.iter().sum();
    let mut out = Vec::with_capacity(points);
    let (mut j, mut walked) = (0usize, 0.0);
    for k in 0..points {
        let s = total * k as f64 / points as f64;
        while j + 1 < seg.len() && walked + seg[j] < s {
            walked += seg[j];
            j += 1;
        }
        let t = if seg[j] > 0.0 {
            ((s - walked) / seg[j]).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(lerp(ring[j], ring[j + 1], t));
    }
    out
}

/// Camera plus perception with the refresh policy applied: what the task calls each step.
#[derive(Debug, Clone)]
pub struct Vision {
    camera: DepthCamera,
    config: PerceptionConfig,
    last: Option<(DepthImage, Perception)>,
}

impl Vision {
    /// A vision system (both configurations validated).
    pub fn new(camera: DepthCamera, config: PerceptionConfig) -> Result<Self, PerceptionError> {
        config.validate()?;
        Ok(Vision {
            camera,
            config,
            last: None,
        })
    }

    /// The camera.
    pub fn camera(&self) -> &DepthCamera {
        &self.camera
    }

    /// The perception parameters.
    pub fn config(&self) -> &PerceptionConfig {
        &self.config
    }

    /// The perception for this step: a new frame at the start of an episode and, under
    /// [`Refresh::PerStep`], every step; otherwise the episode's first picture again.
    pub fn observe(
        &mut self,
        world: &crate::sim::World,
        episode_start: bool,
    ) -> Result<&Perception, PerceptionError> {
        let fresh = episode_start || self.config.refresh == Refresh::PerStep || self.last.is_none();
        if fresh {
            let image = self.camera.capture(world);
            let p = perceive(&self.camera, &image, &self.config)?;
            self.last = Some((image, p));
        }
        match &self.last {
            Some((_, p)) => Ok(p),
            // Set just above.
            None => Err(invalid("vision state", "empty", "a captured frame")),
        }
    }

    /// The depth frame behind the last perception.
    pub fn last_image(&self) -> Option<&DepthImage> {
        self.last.as_ref().map(|(i, _)| i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn otsu_agrees_with_imageproc_on_whole_images() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..20 {
            let a: u8 = rng.random_range(10..100);
            let b: u8 = rng.random_range(150..250);
            let img = GrayImage::from_fn(64, 64, |x, y| {
                let base = if (x + y) % 5 == 0 { b } else { a };
                Luma([base.saturating_add(rng.random_range(0..8))])
            });
            let mut hist = [0u32; 256];
            for p in img.pixels() {
                hist[p.0[0] as usize] += 1;
            }
            // imageproc's level is the last value of the lower class; ours the first of the
            // upper class.
            let ours = otsu_bin(&hist).unwrap();
            let theirs = imageproc::contrast::otsu_level(&img) as usize;
            assert_eq!(ours, theirs + 1, "a {a} b {b}");
        }
    }

    #[test]
    fn resampling_a_square_is_uniform_and_starts_on_plus_x() {
        let sq = vec![[1.0, -1.0], [1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0]];
        let out = resample(&sq, [0.0, 0.0], 8);
        assert_eq!(out.len(), 8);
        assert!((out[0][0] - 1.0).abs() < 1e-12 && out[0][1].abs() < 1e-12);
        for w in out.windows(2) {
            let d = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!(d > 0.9, "{out:?}");
        }
        assert!((out[1][0] - 1.0).abs() < 1e-12 && (out[1][1] - 1.0).abs() < 1e-12);
    }
}
