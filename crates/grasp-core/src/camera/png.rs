//! PNG export for reports: 16-bit depth (lossless to 0.1 mm), an 8-bit depth preview and the
//! shaded view. Everything is encoded in memory first; the `save_*` functions write the bytes
//! atomically (a failed write leaves no partial picture and keeps a previous one).

use std::io::Cursor;
use std::path::Path;

use image::{ImageBuffer, ImageFormat, Luma, Rgb};

use super::{CameraError, DepthImage, ShadedImage};

/// Depth units of [`depth_png16`]: one count is 0.1 mm (65535 counts = 6.55 m), 0 = missing.
pub const DEPTH_PNG_UNITS_PER_M: f64 = 10_000.0;

fn encode<P, C>(image: &ImageBuffer<P, C>) -> Result<Vec<u8>, CameraError>
where
    P: image::Pixel + image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut bytes = Vec::new();
    image
        .write_to(&mut Cursor::new(&mut bytes), ImageFormat::Png)
        .map_err(|e| CameraError::Png {
            path: "memory".into(),
            reason: e.to_string(),
        })?;
    Ok(bytes)
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), CameraError> {
    crate::atomic_file::write_atomic(path, bytes).map_err(|e| CameraError::Png {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

/// A 16-bit grey PNG of the depths in units of [`DEPTH_PNG_UNITS_PER_M`]; missing pixels
/// and depths beyond the range are 0.
pub fn depth_png16(depth: &DepthImage) -> Result<Vec<u8>, CameraError> {
    let data: Vec<u16> = depth
        .data()
        .iter()
        .map(|&d| {
            let c = (f64::from(d) * DEPTH_PNG_UNITS_PER_M).round();
            if d.is_finite() && (1.0..=65535.0).contains(&c) {
                c as u16
            } else {
                0
            }
        })
        .collect();
    let image: ImageBuffer<Luma<u16>, Vec<u16>> =
        ImageBuffer::from_raw(depth.width(), depth.height(), data).ok_or_else(|| {
            CameraError::Png {
                path: "memory".into(),
                reason: "image size".into(),
            }
        })?;
    encode(&image)
}

/// An 8-bit grey preview: the nearest measured depth white, the farthest black-ish (32),
/// missing pixels black.
pub fn depth_preview_png(depth: &DepthImage) -> Result<Vec<u8>, CameraError> {
    let (lo, hi) = depth
        .data()
        .iter()
        .filter(|d| d.is_finite())
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &d| {
            (lo.min(d), hi.max(d))
        });
    let span = (hi - lo).max(1e-6);
    let data: Vec<u8> = depth
        .data()
        .iter()
        .map(|&d| {
            if d.is_finite() {
                (255.0 - 223.0 * (d - lo) / span).round() as u8
            } else {
                0
            }
        })
        .collect();
    let image: ImageBuffer<Luma<u8>, Vec<u8>> =
        ImageBuffer::from_raw(depth.width(), depth.height(), data).ok_or_else(|| {
            CameraError::Png {
                path: "memory".into(),
                reason: "image size".into(),
            }
        })?;
    encode(&image)
}

/// An RGB PNG of a shaded view.
pub fn shaded_png(shaded: &ShadedImage) -> Result<Vec<u8>, CameraError> {
    let image: ImageBuffer<Rgb<u8>, Vec<u8>> =
        ImageBuffer::from_raw(shaded.width, shaded.height, shaded.rgb.clone()).ok_or_else(
            || CameraError::Png {
                path: "memory".into(),
                reason: format!(
                    "{} bytes for {} x {} RGB",
                    shaded.rgb.len(),
                    shaded.width,
                    shaded.height
                ),
            },
        )?;
    encode(&image)
}

/// Writes [`depth_png16`] to `path`.
pub fn save_depth_png16(depth: &DepthImage, path: &Path) -> Result<(), CameraError> {
    write(path, &depth_png16(depth)?)
}

/// Writes [`depth_preview_png`] to `path`.
pub fn save_depth_preview_png(depth: &DepthImage, path: &Path) -> Result<(), CameraError> {
    write(path, &depth_preview_png(depth)?)
}

/// Writes [`shaded_png`] to `path`.
pub fn save_shaded_png(shaded: &ShadedImage, path: &Path) -> Result<(), CameraError> {
    write(path, &shaded_png(shaded)?)
}
