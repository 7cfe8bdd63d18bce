//! Conversions between numpy arrays and the core's types: shape checks that name the argument,
//! rows of a batch read as joints and poses, and the core's output buffers handed to numpy
//! without a copy.

use grasp_core::arm::{self, ConfigurationSet, Joints, KinematicsError};
use grasp_core::sim::PhysicsConfig;
use nalgebra::{Isometry3, Matrix4};
use numpy::ndarray::{Array2, ArrayViewD};
use numpy::prelude::*;
use numpy::PyArray2;
use pyo3::prelude::*;

use crate::errors::{invalid, kinematics_err, sim_err, InternalError};

/// Checks that `array` has shape `(n, tail...)` and returns `n`.
pub(crate) fn batch_len(
    name: &str,
    array: &ArrayViewD<'_, f64>,
    tail: &[usize],
) -> PyResult<usize> {
    let shape = array.shape();
    if shape.len() != tail.len() + 1 || shape[1..] != *tail {
        let expected = tail
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(", ");
        return Err(invalid(
            &format!("{name}.shape"),
            format!("{shape:?}"),
            &format!("(N, {expected})"),
        ));
    }
    Ok(shape[0])
}

/// Checks that `array` has shape `(n, tail...)` for the batch size `n` of the poses.
pub(crate) fn same_batch(
    name: &str,
    array: &ArrayViewD<'_, f64>,
    tail: &[usize],
    n: usize,
) -> PyResult<()> {
    if batch_len(name, array, tail)? != n {
        let dims: Vec<String> = std::iter::once(n)
            .chain(tail.iter().copied())
            .map(|d| d.to_string())
            .collect();
        return Err(invalid(
            &format!("{name}.shape"),
            format!("{:?}", array.shape()),
            &format!("({})", dims.join(", ")),
        ));
    }
    Ok(())
}

/// Row `i` of a (N, 7) array as joints.
pub(crate) fn joints_row(array: &ArrayViewD<'_, f64>, i: usize) -> Joints {
    std::array::from_fn(|j| array[[i, j]])
}

/// Item `i` of a (N, 4, 4) array as a rigid pose (checked by the core).
pub(crate) fn pose_at(
    array: &ArrayViewD<'_, f64>,
    i: usize,
) -> Result<Isometry3<f64>, KinematicsError> {
    let m = Matrix4::from_fn(|r, c| array[[i, r, c]]);
    arm::pose_from_matrix(&m)
}

/// A configuration set from three signs (+1 / -1; anything else is refused by the core,
/// naming the sign and the value given).
pub(crate) fn configuration_set(signs: [f64; 3], context: &str) -> PyResult<ConfigurationSet> {
    ConfigurationSet::from_sign_values(signs).map_err(|e| kinematics_err(e, context))
}

/// The signs of a configuration set as a row of floats.
pub(crate) fn cs_row(cs: &ConfigurationSet) -> [f64; 3] {
    cs.signs().map(f64::from)
}

/// Pose and configuration set of batch item `i`, with errors naming the item.
pub(crate) fn pose_and_cs(
    poses: &ArrayViewD<'_, f64>,
    cs: &ArrayViewD<'_, f64>,
    i: usize,
) -> PyResult<(Isometry3<f64>, ConfigurationSet, String)> {
    let context = format!("item {i}");
    let set = configuration_set([cs[[i, 0]], cs[[i, 1]], cs[[i, 2]]], &context)?;
    let pose = pose_at(poses, i).map_err(|e| kinematics_err(e, &context))?;
    Ok((pose, set, context))
}

/// A (rows, cols) float32 array that takes over `data` (the core's observation buffer).
pub(crate) fn obs_array<'py>(
    py: Python<'py>,
    data: Vec<f32>,
    rows: usize,
    cols: usize,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let array = Array2::from_shape_vec((rows, cols), data)
        .map_err(|e| InternalError::new_err(format!("observation buffer: {e}")))?;
    Ok(array.into_pyarray(py))
}

/// Physics parameters from a JSON object of overrides ([`PhysicsConfig::from_json`]);
/// `None`: the defaults.
pub(crate) fn physics_config(overrides: Option<&str>) -> PyResult<PhysicsConfig> {
    overrides.map_or_else(
        || Ok(PhysicsConfig::default()),
        |text| PhysicsConfig::from_json(text).map_err(sim_err),
    )
}
