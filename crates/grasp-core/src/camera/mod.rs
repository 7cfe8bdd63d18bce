//! The top-down depth camera of SPEC section 4: a pinhole depth sensor rendered by ray casting
//! against the collision world, on all cores, with optional sensor noise and PNG export.
//!
//! - [`CameraConfig`]: resolution, field of view, pose, depth range, noise and which collision
//!   groups are seen; [`CameraConfig::top_down`] is the thesis's camera, 1.02 m above the table;
//! - [`DepthCamera`]: renders a [`DepthImage`] (depth along the optical axis, metres; NaN where
//!   nothing was measured) or a [`ShadedImage`] of a [`World`](crate::sim::World);
//! - [`DepthNoise`]: Gaussian depth noise growing with depth squared, missing pixels and
//!   structured-light disparity quantisation, seeded;
//! - [`png`]: 16-bit depth PNGs, 8-bit depth previews and shaded views for reports.
//!
//! The camera frame follows the computer-vision convention: x to the right of the image, y
//! down the image, z along the optical axis. Depth is the z coordinate of the hit point in the
//! camera frame (what a Kinect reports), not the length of the ray.

mod noise;
pub mod png;
mod render;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::Group;
use thiserror::Error;

use crate::float_text::ErrorText;

pub use noise::{DepthNoise, DisparityQuantisation};
pub use render::ShadedImage;

/// Height of the camera above the table top, m (SPEC section 4, thesis section 4.5: D).
pub const DEFAULT_CAMERA_HEIGHT: f64 = 1.02;

/// Horizontal (and, for the square default image, vertical) field of view, degrees.
///
/// At [`DEFAULT_CAMERA_HEIGHT`] a 40 degree view covers 2 x 1.02 m x tan(20 deg) = 0.742 m
/// of the table on each axis: x 0.229..0.971 m and y -0.371..0.371 m around the table centre
/// (0.6, 0), which holds the task workspace (x 0.50..0.70, y -0.20..0.20) with a margin of
/// 0.17 m for objects pushed out of it. One pixel of the default 256 x 256 image covers
/// 2.9 mm of the table top.
pub const DEFAULT_FOV_DEG: f64 = 40.0;

/// Centre of the table under the default camera, world frame, m.
pub const DEFAULT_TABLE_CENTER: [f64; 2] = [0.6, 0.0];

/// What can go wrong with the camera.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CameraError {
    /// A configuration or input value is out of its allowed range.
    #[error("invalid camera parameter: {field} = {value}; allowed: {allowed}")]
    InvalidParameter {
        /// Name of the offending field (dotted path).
        field: String,
        /// The value that was given, formatted.
        value: String,
        /// The allowed range or set of values.
        allowed: String,
    },
    /// Writing or encoding a PNG failed.
    #[error("PNG export to {path}: {reason}")]
    Png {
        /// Where it was written (or `memory`).
        path: String,
        /// The encoder's or file system's message.
        reason: String,
    },
    /// The one-thread rendering pool could not be built.
    #[error("thread pool: {0}")]
    ThreadPool(String),
}

impl CameraError {
    pub(crate) fn invalid(
        field: impl Into<String>,
        value: impl ErrorText,
        allowed: impl Into<String>,
    ) -> Self {
        CameraError::InvalidParameter {
            field: field.into(),
            value: value.error_text(),
            allowed: allowed.into(),
        }
    }
}

/// How many threads render a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Threads {
    /// Rows spread over rayon's global pool (all cores).
    #[default]
    All,
    /// Every row on the calling thread: the one-thread figure of the benchmark, and the choice
    /// inside code that is itself already parallel (vectorised environments).
    One,
}

/// Everything that defines the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    /// Image width, pixels (1..=4096).
    pub width: u32,
    /// Image height, pixels (1..=4096).
    pub height: u32,
    /// Horizontal field of view, degrees (1..=170). Pixels are square, so the vertical field
    /// of view follows from the aspect ratio.
    pub horizontal_fov_deg: f64,
    /// The camera frame in the world frame: x right, y down the image, z along the optical
    /// axis.
    pub pose: Isometry3<f64>,
    /// Nearest measurable depth, m; closer surfaces read as missing (NaN).
    pub near_m: f64,
    /// Farthest measurable depth, m; surfaces beyond, and rays that hit nothing, read as
    /// missing (NaN).
    pub far_m: f64,
    /// Sensor noise, applied by [`DepthCamera::capture`]; off by default.
    pub noise: DepthNoise,
    /// Collision groups the camera sees: a collider is rendered when its memberships
    /// intersect this set (`Group::ALL` by default: table, objects, gripper and arm).
    pub visible: Group,
}

impl CameraConfig {
    /// The thesis's camera: 256 x 256, [`DEFAULT_FOV_DEG`], looking straight down from
    /// [`DEFAULT_CAMERA_HEIGHT`] above a table top at `table_top_z` centred at `center_xy`.
    /// Image columns run along world +x, image rows along world -y (the image shows the table
    /// as a map: x right, y up). Depth range 0.1..3.0 m.
    pub fn top_down(center_xy: [f64; 2], table_top_z: f64) -> Self {
        CameraConfig {
            width: 256,
            height: 256,
            horizontal_fov_deg: DEFAULT_FOV_DEG,
            pose: top_down_pose(center_xy, table_top_z + DEFAULT_CAMERA_HEIGHT),
            near_m: 0.1,
            far_m: 3.0,
            noise: DepthNoise::default(),
            visible: Group::ALL,
        }
    }

    /// Checks every field; the error names the first one out of range.
    pub fn validate(&self) -> Result<(), CameraError> {
        for (name, v) in [("width", self.width), ("height", self.height)] {
            if !(1..=4096).contains(&v) {
                return Err(CameraError::invalid(name, v, "1..=4096 pixels"));
            }
        }
        let fov = self.horizontal_fov_deg;
        if !(fov.is_finite() && (1.0..=170.0).contains(&fov)) {
            return Err(CameraError::invalid(
                "horizontal_fov_deg",
                fov,
                "1..=170 degrees",
            ));
        }
        let finite = self.pose.translation.vector.iter().all(|v| v.is_finite())
            && self.pose.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(CameraError::invalid(
                "pose",
                format!("{:?}", self.pose),
                "finite",
            ));
        }
        if !(self.near_m.is_finite() && self.near_m > 0.0) {
            return Err(CameraError::invalid("near_m", self.near_m, "> 0 m"));
        }
        if !(self.far_m.is_finite() && self.far_m > self.near_m && self.far_m <= 100.0) {
            return Err(CameraError::invalid(
                "far_m",
                self.far_m,
                format!("> near_m ({} m) and <= 100 m", self.near_m),
            ));
        }
        self.noise.validate()
    }

    /// The pinhole intrinsics of this configuration (square pixels, principal point at the
    /// image centre).
    pub fn intrinsics(&self) -> Intrinsics {
        let half = (self.horizontal_fov_deg.to_radians() / 2.0).tan();
        let f = f64::from(self.width) / 2.0 / half;
        Intrinsics {
            fx: f,
            fy: f,
            cx: f64::from(self.width) / 2.0,
            cy: f64::from(self.height) / 2.0,
        }
    }
}

impl Default for CameraConfig {
    /// [`CameraConfig::top_down`] over the default table (centre (0.6, 0), top at z = 0).
    fn default() -> Self {
        Self::top_down(DEFAULT_TABLE_CENTER, 0.0)
    }
}

/// The pose of a camera at `(center_xy, z)` looking straight down: camera x along world +x,
/// camera y along world -y, optical axis along world -z.
pub fn top_down_pose(center_xy: [f64; 2], z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(center_xy[0], center_xy[1], z),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    )
}

/// The pose of a camera at `eye` looking at `target`, with world `up` pointing up the image:
/// optical axis (camera z) from `eye` to `target`, camera x to the right of the image, camera
/// y down it. `None` when `eye` and `target` coincide, `up` is zero or parallel to the line
/// of sight, or a value is not finite.
pub fn look_at_pose(
    eye: &Point3<f64>,
    target: &Point3<f64>,
    up: &Vector3<f64>,
) -> Option<Isometry3<f64>> {
    let z = (target - eye).try_normalize(1e-12)?;
    let x = z.cross(up).try_normalize(1e-9)?;
    let y = z.cross(&x);
    let rotation = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
    let pose = Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&rotation),
    );
    let finite = pose.translation.vector.iter().all(|v| v.is_finite())
        && pose.rotation.coords.iter().all(|v| v.is_finite());
    finite.then_some(pose)
}

/// Pinhole intrinsics in pixels. Pixel `(u, v)` (column, row) covers `[u, u + 1) x [v, v + 1)`
/// in continuous image coordinates; its centre is at `(u + 0.5, v + 0.5)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point, x, pixels.
    pub cx: f64,
    /// Principal point, y, pixels.
    pub cy: f64,
}

impl Intrinsics {
    /// The ray through continuous image point `(x, y)`, camera frame, scaled so that its z
    /// component is 1 (a point at depth d is `d` times this vector).
    pub fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        Vector3::new((x - self.cx) / self.fx, (y - self.cy) / self.fy, 1.0)
    }
}

/// A depth frame: depth along the optical axis in metres, row-major (row 0 at the top of the
/// image), NaN where the sensor measured nothing (REP 118's convention for float depth).
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    width: u32,
    height: u32,
    data: Vec<f32>,
}

impl DepthImage {
    /// An image from row-major data; `data.len()` must be `width * height`.
    pub fn from_vec(width: u32, height: u32, data: Vec<f32>) -> Result<Self, CameraError> {
        let n = width as usize * height as usize;
        if data.len() != n || n == 0 {
            return Err(CameraError::invalid(
                "depth data length",
                data.len(),
                format!("width x height = {n} (> 0)"),
            ));
        }
        Ok(DepthImage {
            width,
            height,
            data,
        })
    }

    /// Width, pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height, pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Row-major depths, m.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Row-major depths, mutable (for noise models and tests).
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The depth at column `u`, row `v`; `None` outside the image.
    pub fn get(&self, u: u32, v: u32) -> Option<f32> {
        (u < self.width && v < self.height)
            .then(|| self.data[v as usize * self.width as usize + u as usize])
    }

    /// Pixels with a measurement.
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|d| d.is_finite()).count()
    }

    /// The data, consumed.
    pub fn into_vec(self) -> Vec<f32> {
        self.data
    }
}

/// A pinhole depth camera over the collision world. Built once from a validated
/// [`CameraConfig`]; [`DepthCamera::render`] is pure, [`DepthCamera::capture`] adds the noise
/// of the next frame.
#[derive(Debug, Clone)]
pub struct DepthCamera {
    config: CameraConfig,
    intrinsics: Intrinsics,
    // Normalised image coordinates of the pixel centres, per column and per row.
    xn: Vec<f32>,
    yn: Vec<f32>,
    frame: u64,
    /// Shared by clones; the cache key keeps a clone looking at another world correct.
    background: std::sync::Arc<std::sync::Mutex<render::Background>>,
}

impl DepthCamera {
    /// A camera for `config` (validated first).
    pub fn new(config: CameraConfig) -> Result<Self, CameraError> {
        config.validate()?;
        let intrinsics = config.intrinsics();
        let xn = (0..config.width)
            .map(|u| ((f64::from(u) + 0.5 - intrinsics.cx) / intrinsics.fx) as f32)
            .collect();
        let yn = (0..config.height)
            .map(|v| ((f64::from(v) + 0.5 - intrinsics.cy) / intrinsics.fy) as f32)
            .collect();
        Ok(DepthCamera {
            config,
            intrinsics,
            xn,
            yn,
            frame: 0,
            background: Default::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &CameraConfig {
        &self.config
    }

    /// The pinhole intrinsics.
    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Frames captured so far (the noise stream's position).
    pub fn frames(&self) -> u64 {
        self.frame
    }

    /// Restarts the noise stream with `seed` (episodes that must reproduce exactly).
    pub fn reseed(&mut self, seed: u64) {
        self.config.noise.seed = seed;
        self.frame = 0;
    }

    /// The noise-free depth frame of `world`.
    pub fn render(&self, world: &crate::sim::World, threads: Threads) -> DepthImage {
        let physics = world.physics();
        render::render_depth(
            self,
            &physics.colliders,
            Some(&physics.bodies),
            render::Culling::Footprint,
            threads,
        )
    }

    /// The noise-free depth frame of a Rapier collider set (for scenes built outside
    /// [`World`](crate::sim::World)).
    pub fn render_colliders(
        &self,
        colliders: &rapier3d::prelude::ColliderSet,
        threads: Threads,
    ) -> DepthImage {
        render::render_depth(self, colliders, None, render::Culling::Footprint, threads)
    }

    /// The noise-free depth frame of a Rapier collider set by brute force: every visible
    /// collider cast at every pixel, no footprint culling and no static-background cache.
    /// Tens of times slower than [`DepthCamera::render_colliders`], and equal to it bit for
    /// bit (`tests/rust/camera.rs`): the reference the culled renderer is checked against.
    pub fn render_reference(
        &self,
        colliders: &rapier3d::prelude::ColliderSet,
        threads: Threads,
    ) -> DepthImage {
        render::render_depth(self, colliders, None, render::Culling::None, threads)
    }

    /// The next sensor frame of `world`: rendered on all cores, then the configured noise for
    /// frame number [`DepthCamera::frames`] (so a camera rebuilt with the same seed repeats its
    /// frames exactly).
    pub fn capture(&mut self, world: &crate::sim::World) -> DepthImage {
        let mut image = self.render(world, Threads::All);
        self.config.noise.apply(
            &mut image,
            self.frame,
            self.config.near_m,
            self.config.far_m,
        );
        self.frame += 1;
        image
    }

    /// Applies the configured noise for frame `frame` to a clean image (what
    /// [`DepthCamera::capture`] does after rendering).
    pub fn add_noise(&self, image: &mut DepthImage, frame: u64) {
        self.config
            .noise
            .apply(image, frame, self.config.near_m, self.config.far_m);
    }

    /// A shaded view of `world` from this camera (Lambert shading lit from the camera,
    /// coloured by collision group), for reports.
    pub fn render_shaded(&self, world: &crate::sim::World, threads: Threads) -> ShadedImage {
        render::render_shaded(self, &world.physics().colliders, threads)
    }

    /// The world point seen at continuous image point `(x, y)` at depth `depth` m.
    pub fn back_project(&self, x: f64, y: f64, depth: f64) -> Point3<f64> {
        let p = self.intrinsics.ray(x, y) * depth;
        self.config.pose * Point3::from(p)
    }

    /// The continuous image point and depth of world point `p`; `None` behind the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64, f64)> {
        let c = self.config.pose.inverse_transform_point(p);
        (c.z > 0.0).then(|| {
            (
                self.intrinsics.fx * c.x / c.z + self.intrinsics.cx,
                self.intrinsics.fy * c.y / c.z + self.intrinsics.cy,
                c.z,
            )
        })
    }

    /// Size on the plane at depth `depth` of one pixel, m.
    pub fn pixel_footprint(&self, depth: f64) -> f64 {
        depth / self.intrinsics.fx
    }
}
