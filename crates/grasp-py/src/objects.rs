//! The objects to grasp: the built-in listing, mesh import, object sources (resolution,
//! split check, import) and the V-HACD parameters, each returned as Python objects.

use std::path::Path;

use grasp_core::config_json;
use grasp_core::objects::source::{check_split, resolve_entries};
use grasp_core::objects::{
    DecompositionBudget, DecompositionCache, DecompositionError, LoadOptions, Material,
    ObjectEntry, ResolvedEntry, VhacdParams,
};
use grasp_tools::import_report::{import_mesh_with, import_sources, list_builtin, ImportSettings};
use pyo3::prelude::*;

use crate::errors::{compute, invalid, object_err, source_err};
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
    let budget = decomposition_budget(max_seconds, max_memory_mb)?;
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

/// The decomposition budget with the given limits over the defaults, validated (an error
/// names the limit, its value and its range).
fn decomposition_budget(
    max_seconds: Option<f64>,
    max_memory_mb: Option<f64>,
) -> PyResult<DecompositionBudget> {
    let defaults = DecompositionBudget::default();
    let budget = DecompositionBudget {
        max_seconds: max_seconds.unwrap_or(defaults.max_seconds),
        max_memory_mb: max_memory_mb.unwrap_or(defaults.max_memory_mb),
    };
    budget.validate().map_err(|e| match e {
        DecompositionError::InvalidParameter {
            name,
            value,
            reason,
        } => invalid(name, value, reason),
        other => invalid("decomposition budget", other, "a valid budget"),
    })?;
    Ok(budget)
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

/// Object entries (names and source tables) from a JSON list; errors name `field[i].key`.
fn parse_entries(text: &str, field: &str) -> PyResult<Vec<ObjectEntry>> {
    config_json::parse::<Vec<ObjectEntry>>(text).map_err(|e| {
        let at = if e.path.is_empty() {
            field.to_string()
        } else {
            format!("{field}{}", e.path)
        };
        invalid(&at, e.value, &e.allowed)
    })
}

/// Resolves object entries (a JSON list of names and source tables; relative paths against
/// `base_dir`, default the working directory) without loading a mesh: folders scanned,
/// manifests and URDFs read, files hashed, names checked unique. Returns the pinned list:
/// names as given, one table per file object (absolute path, name, digest).
#[pyfunction]
#[pyo3(signature = (entries_json, base_dir = None, field = "objects"))]
pub(crate) fn resolve_objects<'py>(
    py: Python<'py>,
    entries_json: &str,
    base_dir: Option<&str>,
    field: &str,
) -> PyResult<Bound<'py, PyAny>> {
    let entries = parse_entries(entries_json, field)?;
    let base = base_dir.unwrap_or("").to_string();
    let field = field.to_string();
    let pinned = compute(py, move || {
        let resolved = resolve_entries(&entries, Path::new(&base), &field).map_err(source_err)?;
        Ok(resolved
            .iter()
            .map(|r| match r {
                ResolvedEntry::Name { name, .. } => ObjectEntry::Name(name.clone()),
                ResolvedEntry::Object(o) => ObjectEntry::from(o.pinned()),
            })
            .collect::<Vec<_>>())
    })?;
    to_python(py, &pinned)
}

/// Refuses a training and an evaluation set (JSON lists of object entries) that share a mesh
/// file by content, naming it.
#[pyfunction]
#[pyo3(signature = (train_json, eval_json, base_dir = None))]
pub(crate) fn check_object_split(
    py: Python<'_>,
    train_json: &str,
    eval_json: &str,
    base_dir: Option<&str>,
) -> PyResult<()> {
    let train = parse_entries(train_json, "objects.train")?;
    let eval = parse_entries(eval_json, "objects.eval")?;
    let base = base_dir.unwrap_or("").to_string();
    compute(py, move || {
        let base = Path::new(&base);
        let train = resolve_entries(&train, base, "objects.train").map_err(source_err)?;
        let eval = resolve_entries(&eval, base, "objects.eval").map_err(source_err)?;
        check_split(&train, &eval).map_err(source_err)
    })
}

/// Imports every file object of a JSON list of source entries: resolve, load, repair (unless
/// `repair` is false), decompose (cached, in parallel, in order, each within the time and
/// memory budget) and summarise each. Name entries are refused. Ctrl-C stops it.
#[pyfunction]
#[pyo3(signature = (entries_json, params_json = None, cache_dir = None, base_dir = None, repair = true, max_seconds = None, max_memory_mb = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn objects_import_sources<'py>(
    py: Python<'py>,
    entries_json: &str,
    params_json: Option<&str>,
    cache_dir: Option<&str>,
    base_dir: Option<&str>,
    repair: bool,
    max_seconds: Option<f64>,
    max_memory_mb: Option<f64>,
) -> PyResult<Bound<'py, PyAny>> {
    let entries = parse_entries(entries_json, "objects")?;
    if let Some((i, ObjectEntry::Name(n))) = entries
        .iter()
        .enumerate()
        .find(|(_, e)| matches!(e, ObjectEntry::Name(_)))
    {
        return Err(invalid(
            &format!("objects[{i}]"),
            format!("{n:?}"),
            "a mesh file, a folder, a manifest or an object URDF (built-in objects are listed by `trigrasp objects list`)",
        ));
    }
    let settings = ImportSettings {
        params: match params_json {
            Some(text) => parse_vhacd_params(text)?,
            None => VhacdParams::default(),
        },
        budget: decomposition_budget(max_seconds, max_memory_mb)?,
        repair,
    };
    let base = base_dir.unwrap_or("").to_string();
    let cache_dir = cache_dir.map(str::to_string);
    let reports = interruptible(py, None, move |progress| {
        let cache = object_cache(cache_dir.as_deref());
        import_sources(
            &entries,
            Path::new(&base),
            &settings,
            Some(&cache),
            Some(progress),
        )
        .map_err(source_err)
    })?;
    to_python(py, &reports)
}
