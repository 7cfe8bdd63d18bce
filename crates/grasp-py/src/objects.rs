//! The objects to grasp: the built-in listing, mesh import and the V-HACD parameters, each
//! returned as Python objects.

use grasp_core::config_json;
use grasp_core::objects::{
    DecompositionBudget, DecompositionCache, DecompositionError, LoadOptions, Material, VhacdParams,
};
use grasp_tools::import_report::{import_mesh_with, list_builtin};
use pyo3::prelude::*;

use crate::errors::{compute, invalid, object_err};
use crate::interrupt::interruptible;
use crate::to_python::to_python;

/// The decomposition cache in `cache_dir`, or at its default location.
fn object_cache(cache_dir: Option<&str>) -> DecompositionCache {
    match cache_dir {
        Some(dir) => DecompositionCache::new(dir),
        None => DecompositionCache::default_location(),
    }
}

/// The built-in objects as a list of summaries (mesh objects go through the cache).
#[pyfunction]
#[pyo3(signature = (cache_dir = None))]
pub(crate) fn objects_list<'py>(
    py: Python<'py>,
    cache_dir: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let list = compute(py, || {
        let cache = object_cache(cache_dir);
        list_builtin(Some(&cache)).map_err(object_err)
    })?;
    to_python(py, &list)
}

/// Imports a mesh file (OBJ, STL or PLY): load, repair (unless `repair` is false), decompose
/// (cached) within the time and memory budget, and summarise. `params_json` holds V-HACD
/// parameters to override (unknown keys are refused). The decomposition runs on a worker
/// thread: Ctrl-C stops it.
#[pyfunction]
#[pyo3(signature = (path, unit_scale = 1.0, material = "plastic", params_json = None, cache_dir = None, repair = true, max_seconds = None, max_memory_mb = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn objects_import<'py>(
    py: Python<'py>,
    path: &str,
    unit_scale: f64,
    material: &str,
    params_json: Option<&str>,
    cache_dir: Option<&str>,
    repair: bool,
    max_seconds: Option<f64>,
    max_memory_mb: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let material = Material::by_name(material).ok_or_else(|| {
        let names: Vec<String> = Material::presets().into_iter().map(|m| m.name).collect();
        invalid(
            "material",
            format!("{material:?}"),
            &format!("one of {}", names.join(", ")),
        )
    })?;
    let params: VhacdParams = match params_json {
        Some(text) => parse_vhacd_params(text)?,
        None => VhacdParams::default(),
    };
    let defaults = DecompositionBudget::default();
    let budget = DecompositionBudget {
        max_seconds: max_seconds.unwrap_or(defaults.max_seconds),
        max_memory_mb: max_memory_mb.unwrap_or(defaults.max_memory_mb),
    };
    if let Err(e) = budget.validate() {
        return Err(match e {
            DecompositionError::InvalidParameter {
                name,
                value,
                reason,
            } => invalid(name, value, reason),
            other => invalid("decomposition budget", other, "a valid budget"),
        });
    }
    let options = LoadOptions {
        unit_scale,
        repair,
        ..LoadOptions::default()
    };
    let report = interruptible(py, None, |progress| {
        let cache = object_cache(cache_dir);
        import_mesh_with(
            std::path::Path::new(path),
            &options,
            material,
            params,
            Some(&cache),
            &budget,
            Some(progress),
        )
        .map_err(object_err)
    })?;
    to_python(py, &report)
}

/// V-HACD parameters from a JSON object of overrides, the defaults filling the rest; an
/// error names the key path, the value and what the key allows.
fn parse_vhacd_params(text: &str) -> PyResult<VhacdParams> {
    config_json::parse(text).map_err(|e| {
        let field = if e.path.is_empty() {
            "vhacd parameters".to_string()
        } else {
            format!("vhacd parameter {}", e.path)
        };
        invalid(&field, e.value, &e.allowed)
    })
}

/// Complete V-HACD parameters from a JSON object of overrides (the defaults fill the rest);
/// unknown keys and out-of-range values are refused, naming the key.
#[pyfunction]
pub(crate) fn vhacd_params<'py>(py: Python<'py>, overrides: &str) -> PyResult<Bound<'py, PyAny>> {
    let params = parse_vhacd_params(overrides)?;
    params
        .validate()
        .map_err(|e| invalid("vhacd parameters", overrides, &e.to_string()))?;
    to_python(py, &params)
}
