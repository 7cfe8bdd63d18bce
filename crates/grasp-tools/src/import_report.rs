//! Summaries of objects for listings and import reports (`trigrasp objects ...`).

use std::path::Path;
use std::time::Instant;

use serde::Serialize;

use grasp_core::objects::source::resolve_entries;
use grasp_core::objects::{
    builtin_objects, CacheOutcome, DecompositionBudget, DecompositionCache, Fallback, LoadOptions,
    Material, ObjectError, ObjectGeometry, ObjectModel, ObjectSpec, RepairReport, SourceError,
    SourceObject, Topology, VhacdParams,
};
use grasp_core::objects::{ObjectEntry, ResolvedEntry};
use grasp_core::progress::Progress;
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
    /// Whether every edge is shared by exactly two triangles (after the repair).
    pub watertight: bool,
    /// What the repair on load changed (all zero, `repaired` false, when it was off).
    pub repair: RepairReport,
    /// The repairs as phrases ("welded 312 vertices", "flipped 57 triangles", "2 holes");
    /// empty for a clean mesh.
    pub repairs: Vec<String>,
    /// Volume enclosed by the mesh, m^3.
    pub mesh_volume_m3: f64,
    /// Relative volume error of the convex pieces against the mesh.
    pub volume_error: f64,
    /// `hit`, `miss` or `recomputed: <why>`.
    pub cache: String,
    /// Wall-clock time of the build (decomposition or cache read), s.
    pub build_seconds: f64,
    /// Decomposition parameters asked for.
    pub params: VhacdParams,
    /// The time and memory the decomposition was allowed.
    pub budget: DecompositionBudget,
    /// Set when the decomposition is not the one asked for (the budget or V-HACD forced a
    /// cheaper one); its note says what was done instead and why.
    pub fallback: Option<Fallback>,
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

/// How imported meshes are loaded and decomposed: V-HACD parameters, the decomposition's
/// time and memory budget, and whether a defective mesh is repaired or refused.
#[derive(Debug, Clone, PartialEq)]
pub struct ImportSettings {
    /// Decomposition parameters.
    pub params: VhacdParams,
    /// The time and memory each decomposition may take.
    pub budget: DecompositionBudget,
    /// Repair defective meshes on load (welding, winding, holes) rather than refuse them.
    pub repair: bool,
}

impl Default for ImportSettings {
    fn default() -> Self {
        Self {
            params: VhacdParams::default(),
            budget: DecompositionBudget::default(),
            repair: true,
        }
    }
}

/// Loads, decomposes (through `cache`) and summarises a mesh file, within the default
/// [`DecompositionBudget`].
pub fn import_mesh(
    path: &Path,
    options: &LoadOptions,
    material: Material,
    params: VhacdParams,
    cache: Option<&DecompositionCache>,
) -> Result<ImportReport, ObjectError> {
    import_mesh_with(
        path,
        options,
        material,
        params,
        cache,
        &DecompositionBudget::default(),
        None,
    )
}

/// [`import_mesh`] with the decomposition held to `budget` and stopped by `cancel`.
pub fn import_mesh_with(
    path: &Path,
    options: &LoadOptions,
    material: Material,
    params: VhacdParams,
    cache: Option<&DecompositionCache>,
    budget: &DecompositionBudget,
    cancel: Option<&Progress>,
) -> Result<ImportReport, ObjectError> {
    let (spec, repair) =
        ObjectSpec::from_mesh_file_with_repairs(path, options, material, params.clone())?;
    import_spec(path, spec, repair, params, cache, budget, cancel)
}

/// Loads, decomposes (through `cache`, within `settings`' budget, stopped by `cancel`) and
/// summarises an object of a source entry (a mesh, one object of a folder or manifest, an
/// object URDF).
pub fn import_source(
    object: &SourceObject,
    settings: &ImportSettings,
    cache: Option<&DecompositionCache>,
    cancel: Option<&Progress>,
) -> Result<ImportReport, SourceError> {
    let (spec, repair) = object.spec_with_repairs(&settings.params, settings.repair)?;
    let mut report = import_spec(
        &object.mesh,
        spec,
        repair,
        settings.params.clone(),
        cache,
        &settings.budget,
        cancel,
    )
    .map_err(|source| SourceError::Object {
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
    settings: &ImportSettings,
    cache: Option<&DecompositionCache>,
    cancel: Option<&Progress>,
) -> Result<Vec<ImportReport>, SourceError> {
    let resolved = resolve_entries(entries, base, "objects")?;
    resolved
        .par_iter()
        .filter_map(|r| match r {
            ResolvedEntry::Object(o) => Some(o),
            ResolvedEntry::Name { .. } => None,
        })
        .map(|o| import_source(o, settings, cache, cancel))
        .collect()
}

fn import_spec(
    path: &Path,
    spec: ObjectSpec,
    repair: RepairReport,
    params: VhacdParams,
    cache: Option<&DecompositionCache>,
    budget: &DecompositionBudget,
    cancel: Option<&Progress>,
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
    let model = spec.build_with(cache, budget, cancel)?;
    let build_seconds = started.elapsed().as_secs_f64();
    let fallback = model
        .decomposition
        .as_ref()
        .and_then(|d| d.fallback.clone());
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
        repairs: repair.describe(),
        repair,
        mesh_volume_m3: mesh_volume,
        volume_error,
        cache: cache_outcome,
        build_seconds,
        params,
        budget: budget.clone(),
        fallback,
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

    #[test]
    fn the_report_counts_every_repair_and_names_the_fallback() {
        let dir = tempfile::tempdir().unwrap();
        let cache = DecompositionCache::new(dir.path().join("cache"));
        // The cube with every face given its own corners (24 vertices, as exporters that split
        // vertices by normal write it), the top face wound the wrong way and one side twice.
        let s = 0.04;
        let corner = |i: usize| {
            [
                (i & 1) as f64 * s,
                ((i >> 1) & 1) as f64 * s,
                (i >> 2) as f64 * s,
            ]
        };
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [1, 3, 7, 5],
            [3, 2, 6, 7],
            [2, 0, 4, 6],
        ];
        let mut text = String::new();
        let mut faces = String::new();
        for (q, quad) in quads.iter().enumerate() {
            for &c in quad {
                let [x, y, z] = corner(c);
                text.push_str(&format!("v {x} {y} {z}\n"));
            }
            let b = 4 * q + 1;
            let (t1, t2) = if q == 1 {
                ([b, b + 2, b + 1], [b, b + 3, b + 2])
            } else {
                ([b, b + 1, b + 2], [b, b + 2, b + 3])
            };
            faces.push_str(&format!(
                "f {} {} {}\nf {} {} {}\n",
                t1[0], t1[1], t1[2], t2[0], t2[1], t2[2]
            ));
            if q == 2 {
                faces.push_str(&format!("f {} {} {}\n", t1[0], t1[1], t1[2]));
            }
        }
        text.push_str(&faces);
        let path = dir.path().join("split_cube.obj");
        std::fs::write(&path, text).unwrap();
        let report = import_mesh(
            &path,
            &LoadOptions::default(),
            Material::plastic(),
            VhacdParams::default(),
            Some(&cache),
        )
        .unwrap();
        assert!(report.watertight, "{report:?}");
        assert_eq!(report.repair.welded_vertices, 16);
        assert_eq!(report.repair.dropped_duplicate, 1);
        assert_eq!(report.repair.flipped, 2);
        assert_eq!(
            report.repairs,
            [
                "welded 16 vertices",
                "dropped 1 duplicate triangle",
                "flipped 2 triangles"
            ]
        );
        assert!(report.fallback.is_none());
        assert!((report.mesh_volume_m3 - s * s * s).abs() < 1e-15);

        // Without the repair the same file is refused, naming the defect.
        let strict = LoadOptions {
            repair: false,
            ..LoadOptions::default()
        };
        let e = import_mesh(
            &path,
            &strict,
            Material::plastic(),
            VhacdParams::default(),
            None,
        )
        .unwrap_err();
        assert!(e.to_string().contains("split_cube.obj"), "{e}");

        // A budget too small for the asked resolution: the report says what was done instead.
        let fine = VhacdParams {
            resolution: 256,
            ..VhacdParams::default()
        };
        let tight = DecompositionBudget {
            max_memory_mb: 16.0,
            ..DecompositionBudget::default()
        };
        let report = import_mesh_with(
            &path,
            &LoadOptions::default(),
            Material::plastic(),
            fine,
            Some(&cache),
            &tight,
            None,
        )
        .unwrap();
        let fallback = report.fallback.expect("a fallback");
        assert!(fallback.planned);
        assert!(
            fallback
                .note
                .starts_with("V-HACD at resolution 256 with exact hulls was estimated at"),
            "{}",
            fallback.note
        );
        assert!(
            fallback.note.contains("above the 16 MB budget"),
            "{}",
            fallback.note
        );
    }
}
