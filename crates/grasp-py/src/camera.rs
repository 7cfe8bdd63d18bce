//! The depth camera and perception over a table with one built-in object: the rendered depth
//! image as a numpy array, perception's result as Python objects.

use grasp_core::camera::{CameraConfig, DepthCamera, DepthNoise};
use grasp_core::objects::builtin_objects;
use grasp_core::perception::PerceptionConfig;
use grasp_core::sim;
use nalgebra::Isometry3;
use numpy::ndarray::Array2;
use numpy::prelude::*;
use numpy::PyArray2;
use pyo3::prelude::*;

use crate::errors::{compute, invalid, object_err, sim_err, InternalError, InvalidInputError};
use crate::to_python::to_python;

/// A table with one built-in object at `(x, y, yaw)` and the default top-down camera (noise
/// from `noise_seed` when given).
fn camera_scene(
    object: &str,
    x: f64,
    y: f64,
    yaw: f64,
    noise_seed: Option<u64>,
) -> PyResult<(sim::World, DepthCamera)> {
    for (name, v) in [("x", x), ("y", y), ("yaw", yaw)] {
        if !v.is_finite() {
            return Err(invalid(name, v, "finite"));
        }
    }
    let spec = builtin_objects()
        .into_iter()
        .find(|s| s.name == object)
        .ok_or_else(|| invalid("object", object, "a built-in object name (objects list)"))?;
    let model = spec.build(None).map_err(object_err)?;
    let mut world = sim::World::new(&sim::PhysicsConfig::default()).map_err(sim_err)?;
    sim::Table::add(&mut world, [0.6, 0.0], [1.2, 1.0, 0.05], 0.0).map_err(sim_err)?;
    let pose = Isometry3::from_parts(
        nalgebra::Translation3::new(x, y, 0.0),
        nalgebra::UnitQuaternion::from_axis_angle(&nalgebra::Vector3::z_axis(), yaw),
    );
    sim::SimObject::add(&mut world, &model, &pose).map_err(sim_err)?;
    let mut config = CameraConfig::default();
    if let Some(seed) = noise_seed {
        config.noise = DepthNoise::kinect_like(seed);
    }
    let camera = DepthCamera::new(config).map_err(|e| InvalidInputError::new_err(e.to_string()))?;
    Ok((world, camera))
}

/// Depth image (256 x 256 float32, m along the optical axis, NaN = no reading) of the default
/// top-down camera over a table with built-in `object` at `(x, y, yaw)`; Kinect-like noise
/// when `noise_seed` is given.
#[pyfunction]
#[pyo3(signature = (object, x = 0.6, y = 0.0, yaw = 0.0, noise_seed = None))]
pub(crate) fn render_depth<'py>(
    py: Python<'py>,
    object: &str,
    x: f64,
    y: f64,
    yaw: f64,
    noise_seed: Option<u64>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let image = compute(py, || {
        let (world, mut camera) = camera_scene(object, x, y, yaw, noise_seed)?;
        Ok(camera.capture(&world))
    })?;
    let (w, h) = (image.width() as usize, image.height() as usize);
    let array = Array2::from_shape_vec((h, w), image.into_vec())
        .map_err(|e| InternalError::new_err(e.to_string()))?;
    Ok(array.into_pyarray(py))
}

/// Perception of the scene of `render_depth`: `status` (`ok` or the degeneracy), `blobs` and
/// `estimate` (height, position, yaw, outline, ...) or `None`.
#[pyfunction]
#[pyo3(signature = (object, x = 0.6, y = 0.0, yaw = 0.0, noise_seed = None, points = 32))]
pub(crate) fn perceive<'py>(
    py: Python<'py>,
    object: &str,
    x: f64,
    y: f64,
    yaw: f64,
    noise_seed: Option<u64>,
    points: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let perception = compute(py, || {
        let (world, mut camera) = camera_scene(object, x, y, yaw, noise_seed)?;
        let config = PerceptionConfig {
            points,
            ..Default::default()
        };
        let image = camera.capture(&world);
        grasp_core::perception::perceive(&camera, &image, &config)
            .map_err(|e| InvalidInputError::new_err(e.to_string()))
    })?;
    to_python(py, &perception)
}
