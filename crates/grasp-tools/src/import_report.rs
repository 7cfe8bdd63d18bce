//! Summaries of objects for listings and import reports (`trigrasp objects ...`).

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use grasp_core::objects::source::resolve_entries;
use grasp_core::objects::{
    builtin_objects, CacheOutcome, DecompositionCache, LoadOptions, Material, ObjectError,
    ObjectGeometry, ObjectModel, ObjectSpec, SourceError, SourceObject, Topology, VhacdParams,
};
use grasp_core::objects::{ObjectEntry, ResolvedEntry};
use grasp_core::task::{graspability, Graspability, TaskConfig};
use rayon::prelude::*;

/// One object as a listing shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectSummary {
    /// Unique name.
    pub name: String,
    /// `primitive` or `everyday`.
    pub family: String,
    /// One line of description.
    pub description: String,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Bounding-box size x, y, z in the resting frame, m.
    pub size_m: [f64; 3],
    /// Narrower horizontal extent: the width a top-down grasp closes across, m.
    pub grasp_width_m: f64,
    /// Whether the object counts as low (hard for the thesis's agent).
    pub low: bool,
    /// Convex collision pieces.
    pub pieces: usize,
    /// Collision volume, m^3.
    pub volume_m3: f64,
    /// Material preset name.
    pub material: String,
    /// Friction coefficient.
    pub friction: f64,
    /// Whether the hand can grasp it with the default task settings (force byte 128), and
    /// why not.
    pub graspability: Graspability,
}

impl ObjectSummary {
    /// Summary of a built object; `description` comes from its spec.
    pub fn of(model: &ObjectModel, description: &str) -> Self {
        Self::under(model, description, &TaskConfig::default())
    }

    /// [`ObjectSummary::of`], the graspability judged under `config`'s grasp settings.
    pub fn under(model: &ObjectModel, description: &str, config: &TaskConfig) -> Self {
        let e = model.aabb.extents();
        ObjectSummary {
            name: model.name.clone(),
            family: model.family.tag().into(),
            description: description.into(),
            mass_kg: model.mass_properties.mass,
            size_m: [e.x, e.y, e.z],
            grasp_width_m: model.grasp_width(),
            low: model.is_low(),
            pieces: model.pieces.len(),
            volume_m3: model.volume,
            material: model.material.name.clone(),
            friction: model.material.friction,
            graspability: graspability(model, config),
        }
    }
}

/// Builds and summarises the built-in object set, in its stable order.
pub fn list_builtin(cache: Option<&DecompositionCache>) -> Result<Vec<ObjectSummary>, ObjectError> {
    builtin_objects()
        .iter()
        .map(|spec| Ok(ObjectSummary::of(&spec.build(cache)?, &spec.description)))
        .collect()
}

/// What importing a mesh file produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImportReport {
    /// The file.
    pub file: String,
    /// Where the object came from (`objects[0] (folder ...)`) when imported from a source
    /// entry, and the content digest of its files.
    pub source: Option<ImportSource>,
    /// The object as a listing would show it.
    pub object: ObjectSummary,
    /// Mesh vertices and triangles.
    pub vertices: usize,
    /// Mesh triangles.
    pub triangles: usize,
    /// Whether every edge is shared by exactly two triangles.
    pub watertight: bool,
    /// Volume enclosed by the mesh, m^3.
    pub mesh_volume_m3: f64,
    /// Relative volume error of the convex pieces against the mesh.
    pub volume_error: f64,
    /// `hit`, `miss` or `recomputed: <why>`.
    pub cache: String,
    /// Wall-clock time of the build (decomposition or cache read), s.
    pub build_seconds: f64,
    /// Decomposition parameters used.
    pub params: VhacdParams,
    /// Why the object does not fit the gripper, if it does not.
    pub envelope_problem: Option<String>,
    /// What makes the imported object doubtful although it was accepted (an open mesh,
    /// whose enclosed volume and so whose mass are not reliable); empty when nothing does.
    pub warnings: Vec<String>,
}

/// The source entry an imported object came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ImportSource {
    /// The entry and its file or folder.
    pub origin: String,
    /// The content digest of the object's files.
    pub digest: String,
}

/// Loads, decomposes (through `cache`) and summarises a mesh file.
pub fn import_mesh(
    path: &Path,
    options: &LoadOptions,
    material: Material,
    params: VhacdParams,
    cache: Option<&DecompositionCache>,
) -> Result<ImportReport, ObjectError> {
    let spec = ObjectSpec::from_mesh_file(path, options, material, params.clone())?;
    import_spec(path, spec, params, cache)
}

/// Loads, decomposes (through `cache`) and summarises an object of a source entry (a mesh,
/// one object of a folder or manifest, an object URDF).
pub fn import_source(
    object: &SourceObject,
    params: VhacdParams,
    cache: Option<&DecompositionCache>,
) -> Result<ImportReport, SourceError> {
    let spec = object.spec(&params)?;
    let mut report =
        import_spec(&object.mesh, spec, params, cache).map_err(|source| SourceError::Object {
            origin: object.origin_with_file(),
            source: Box::new(source),
        })?;
    report.source = Some(ImportSource {
        origin: object.origin.clone(),
        digest: object.digest.clone(),
    });
    Ok(report)
}

/// Resolves `entries` (relative paths against `base`) and imports every file object they
/// give, in parallel, in their order ([`import_source`]); name entries give nothing.
pub fn import_sources(
    entries: &[ObjectEntry],
    base: &Path,
    params: &VhacdParams,
    cache: Option<&DecompositionCache>,
) -> Result<Vec<ImportReport>, SourceError> {
    let resolved = resolve_entries(entries, base, "objects")?;
    resolved
        .par_iter()
        .filter_map(|r| match r {
            ResolvedEntry::Object(o) => Some(o),
            ResolvedEntry::Name { .. } => None,
        })
        .map(|o| import_source(o, params.clone(), cache))
        .collect()
}

fn import_spec(
    path: &Path,
    spec: ObjectSpec,
    params: VhacdParams,
    cache: Option<&DecompositionCache>,
) -> Result<ImportReport, ObjectError> {
    let (vertices, triangles, topology, mesh_volume) = match &spec.geometry {
        ObjectGeometry::Mesh { mesh, .. } => (
            mesh.vertices.len(),
            mesh.triangles.len(),
            Some(mesh.topology()),
            mesh.signed_volume().abs(),
        ),
        ObjectGeometry::Compound(_) => (0, 0, None, 0.0),
    };
    let watertight = topology.is_none_or(|t| t.is_watertight());
    let started = Instant::now();
    let model = spec.build(cache)?;
    let build_seconds = started.elapsed().as_secs_f64();
    let (volume_error, cache_outcome) = match &model.decomposition {
        Some(d) => (
            d.volume_error,
            match &d.cache {
                Some(CacheOutcome::Hit) => "hit".to_string(),
                Some(CacheOutcome::Miss) => "miss".to_string(),
                Some(CacheOutcome::Recomputed(why)) => format!("recomputed: {why}"),
                None => "not used".to_string(),
            },
        ),
        None => (0.0, "not used".to_string()),
    };
    let warnings = topology
        .filter(|t| !t.is_watertight())
        .map(|t| open_mesh_warning(&t, volume_error))
        .into_iter()
        .collect();
    Ok(ImportReport {
        file: path.display().to_string(),
        source: None,
        warnings,
        envelope_problem: model.check_envelope().err().map(|e| e.to_string()),
        object: ObjectSummary::of(&model, &spec.description),
        vertices,
        triangles,
        watertight,
        mesh_volume_m3: mesh_volume,
        volume_error,
        cache: cache_outcome,
        build_seconds,
        params,
    })
}

/// The warning of an import whose mesh is not a closed, consistently oriented surface: the
/// divergence theorem then gives no enclosed volume, so neither the mesh volume nor the mass
/// (density times the volume of the convex pieces) can be trusted.
fn open_mesh_warning(topology: &Topology, volume_error: f64) -> String {
    let mut defects = Vec::new();
    for (count, what) in [
        (topology.boundary_edges, "boundary edges"),
        (topology.non_manifold_edges, "non-manifold edges"),
        (topology.misoriented_edges, "inconsistently oriented edges"),
    ] {
        if count > 0 {
            defects.push(format!("{count} {what}"));
        }
    }
    format!(
        "the mesh is not watertight ({}): its volume, and the mass taken from it, are not \
         reliable (the convex pieces differ from the mesh volume by {:.1} %); close the mesh \
         or check the mass",
        defects.join(", "),
        100.0 * volume_error
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 40 mm cube as OBJ text, without its top when `open_top`.
    fn cube_obj(open_top: bool) -> String {
        let s = 0.04;
        let mut text = String::new();
        for z in [0.0, s] {
            for y in [0.0, s] {
                for x in [0.0, s] {
                    text.push_str(&format!("v {x} {y} {z}\n"));
                }
            }
        }
        let faces = [
            [1, 3, 4],
            [1, 4, 2],
            [5, 6, 8],
            [5, 8, 7],
            [1, 2, 6],
            [1, 6, 5],
            [2, 4, 8],
            [2, 8, 6],
            [4, 3, 7],
            [4, 7, 8],
            [3, 1, 5],
            [3, 5, 7],
        ];
        for (i, [a, b, c]) in faces.into_iter().enumerate() {
            if !(open_top && (i == 2 || i == 3)) {
                text.push_str(&format!("f {a} {b} {c}\n"));
            }
        }
        text
    }

    #[test]
    fn an_open_mesh_is_imported_with_a_warning_and_a_closed_one_without() {
        let dir = tempfile::tempdir().unwrap();
        let cache = DecompositionCache::new(dir.path().join("cache"));
        let import = |name: &str, open_top: bool| {
            let path = dir.path().join(name);
            std::fs::write(&path, cube_obj(open_top)).unwrap();
            import_mesh(
                &path,
                &LoadOptions::default(),
                Material::plastic(),
                VhacdParams::default(),
                Some(&cache),
            )
            .unwrap()
        };
        let closed = import("closed.obj", false);
        assert!(
            closed.watertight && closed.warnings.is_empty(),
            "{closed:?}"
        );
        let open = import("open.obj", true);
        assert!(!open.watertight);
        assert_eq!(open.warnings.len(), 1, "{:?}", open.warnings);
        assert!(
            open.warnings[0]
                .starts_with("the mesh is not watertight (4 boundary edges): its volume"),
            "{}",
            open.warnings[0]
        );
    }
}
