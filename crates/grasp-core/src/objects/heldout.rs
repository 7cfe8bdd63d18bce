//! Held-out objects for evaluation only: a procedural family disjoint from the training
//! family of [`procedural`](super::procedural) (other shape classes: frustums, polygonal
//! prisms, lying wedges, flattened ellipsoids, T shapes, crosses and step blocks), and four
//! mesh objects read from OBJ files (assets/objects/heldout, embedded at compile time) and
//! decomposed by V-HACD like any user mesh. An agent trained on `"procedural"` meets all of
//! them, and the 24 built-ins, as unknown objects.

use std::f64::consts::{PI, TAU};

use nalgebra::{Point3, Vector3};
use rand::RngExt;

use super::builtin::{Family, ObjectError, ObjectGeometry, ObjectModel, ObjectSpec};
use super::decompose::{DecompositionCache, VhacdParams};
use super::io::parse_obj;
use super::material::Material;
use super::mesh::LoadOptions;
use super::procedural::build_light_enough;
use super::shape::{Compound, ConvexHull, Piece, Primitive};

/// The name of the held-out procedural family in object lists and infos.
pub const PROCEDURAL_HELDOUT_NAME: &str = "procedural_heldout";

/// Kinds of the held-out family, drawn uniformly.
const KINDS: usize = 7;

macro_rules! heldout_obj {
    ($file:literal) => {
        include_str!(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../assets/objects/heldout/",
            $file
        ))
    };
}

/// One held-out mesh: object name, OBJ file name, OBJ text, material, description.
type HeldoutMesh = (
    &'static str,
    &'static str,
    &'static str,
    fn() -> Material,
    &'static str,
);

/// The held-out meshes.
const MESHES: [HeldoutMesh; 4] = [
    (
        "mesh_vase",
        "vase.obj",
        heldout_obj!("vase.obj"),
        Material::ceramic,
        "ceramic vase with a narrow neck, 72 mm wide, 120 mm tall (OBJ, V-HACD)",
    ),
    (
        "mesh_pear",
        "pear.obj",
        heldout_obj!("pear.obj"),
        Material::rubber,
        "pear-shaped solid with a waist, 66 mm wide, 96 mm tall (OBJ, V-HACD)",
    ),
    (
        "mesh_star_prism",
        "star_prism.obj",
        heldout_obj!("star_prism.obj"),
        Material::wood,
        "five-point star prism, 90 mm across, 40 mm tall (OBJ, V-HACD)",
    ),
    (
        "mesh_crescent",
        "crescent.obj",
        heldout_obj!("crescent.obj"),
        Material::plastic,
        "C-shaped crescent, 90 mm across, 35 mm tall (OBJ, V-HACD)",
    ),
];

/// V-HACD settings of the held-out meshes: as fine as the bowl's (see `bowl_params`).
fn mesh_params() -> VhacdParams {
    VhacdParams {
        resolution: 48,
        concavity: 0.005,
        max_convex_hulls: 24,
        ..VhacdParams::default()
    }
}

/// Names of the held-out mesh objects.
pub fn heldout_mesh_names() -> Vec<&'static str> {
    MESHES.iter().map(|m| m.0).collect()
}

/// The held-out mesh objects' specifications, parsed from their OBJ files (watertight
/// required).
pub fn heldout_mesh_specs() -> Result<Vec<ObjectSpec>, ObjectError> {
    MESHES.iter().map(mesh_spec).collect()
}

/// The specification of one entry of [`MESHES`], its OBJ text parsed (watertight required).
fn mesh_spec(
    (name, file, text, material, description): &HeldoutMesh,
) -> Result<ObjectSpec, ObjectError> {
    let options = LoadOptions {
        require_watertight: true,
        ..LoadOptions::default()
    };
    let mesh = parse_obj(
        &format!("assets/objects/heldout/{file}"),
        text.as_bytes(),
        &options,
    )?;
    Ok(ObjectSpec {
        name: (*name).into(),
        family: Family::Everyday,
        description: (*description).into(),
        material: material(),
        mass: None,
        geometry: ObjectGeometry::Mesh {
            mesh,
            params: mesh_params(),
        },
    })
}

/// The held-out mesh object `name`, decomposed through the on-disk cache (the first build
/// of each decomposes it and later ones read the cache; an unwritable cache only costs the
/// decomposition). `None` for other names.
pub fn heldout_mesh(name: &str) -> Option<Result<ObjectModel, ObjectError>> {
    MESHES.iter().find(|m| m.0 == name).map(|entry| {
        let spec = mesh_spec(entry)?;
        spec.build(Some(&DecompositionCache::default_location()))
            .or_else(|_| spec.build(None))
    })
}

/// A random object of the held-out family, built from convex hulls and boxes.
pub fn random_heldout_object<R: rand::Rng + ?Sized>(
    rng: &mut R,
) -> Result<ObjectModel, ObjectError> {
    let geometry_err = |source| ObjectError::Geometry {
        name: PROCEDURAL_HELDOUT_NAME.into(),
        source,
    };
    let mut u = |lo: f64, hi: f64| rng.random_range(lo..=hi);
    let kind = (u(0.0, KINDS as f64 - 1e-9)).floor() as usize;
    let ring = |r: f64, z: f64, n: usize, phase: f64| -> Vec<Point3<f64>> {
        (0..n)
            .map(|k| {
                let a = phase + TAU * k as f64 / n as f64;
                Point3::new(r * a.cos(), r * a.sin(), z)
            })
            .collect()
    };
    let hull = |points: Vec<Point3<f64>>| -> Result<Piece, ObjectError> {
        Ok(Piece::hull(
            ConvexHull::from_points(&points).map_err(geometry_err)?,
        ))
    };
    let block = |x: f64, y: f64, z: f64, at: Vector3<f64>| -> Result<Piece, ObjectError> {
        Ok(Piece::primitive_at(
            Primitive::cuboid(x, y, z).map_err(geometry_err)?,
            at,
        ))
    };
    let pieces: Vec<Piece> = match kind {
        0 => {
            // Frustum (a cone cut flat), wide end down or up.
            let (r0, h) = (u(0.02, 0.045), u(0.03, 0.12));
            let r1 = r0 * u(0.3, 0.8);
            let (bottom, top) = if u(0.0, 1.0) < 0.5 {
                (r0, r1)
            } else {
                (r1, r0)
            };
            let mut p = ring(bottom, 0.0, 24, 0.0);
            p.extend(ring(top, h, 24, 0.0));
            vec![hull(p)?]
        }
        1 => {
            // Standing triangular, pentagonal or hexagonal prism.
            let n = [3usize, 5, 6][(u(0.0, 3.0 - 1e-9)).floor() as usize];
            let (r, h) = (u(0.022, 0.05), u(0.02, 0.12));
            let phase = u(0.0, PI);
            let mut p = ring(r, 0.0, n, phase);
            p.extend(ring(r, h, n, phase));
            vec![hull(p)?]
        }
        2 => {
            // Wedge lying on its rectangular face: a triangular prism along y.
            let (w, d, h) = (u(0.03, 0.08), u(0.04, 0.12), u(0.02, 0.07));
            let apex = u(-0.5, 0.5) * w;
            let mut p = Vec::new();
            for y in [-d / 2.0, d / 2.0] {
                p.push(Point3::new(-w / 2.0, y, 0.0));
                p.push(Point3::new(w / 2.0, y, 0.0));
                p.push(Point3::new(apex, y, h));
            }
            vec![hull(p)?]
        }
        3 => {
            // Flattened ellipsoid (a river stone), as the hull of a scaled sphere.
            let (a, b, c) = (u(0.02, 0.045), u(0.025, 0.06), u(0.012, 0.035));
            let mut p = Vec::new();
            for i in 0..=8 {
                let lat = -PI / 2.0 + PI * i as f64 / 8.0;
                for q in ring(1.0, 0.0, 16, 0.0) {
                    p.push(Point3::new(
                        a * lat.cos() * q.x,
                        b * lat.cos() * q.y,
                        c * (1.0 + lat.sin()),
                    ));
                }
            }
            vec![hull(p)?]
        }
        4 => {
            // T shape lying flat: a bar with a cross bar at one end.
            let (l, w, t) = (u(0.06, 0.12), u(0.015, 0.03), u(0.015, 0.04));
            let cross = u(0.05, 0.11);
            vec![
                block(w, l, t, Vector3::new(0.0, -w / 2.0, t / 2.0))?,
                block(cross, w, t, Vector3::new(0.0, l / 2.0 - w / 2.0, t / 2.0))?,
            ]
        }
        5 => {
            // Plus-shaped cross lying flat.
            let (l, w, t) = (u(0.06, 0.12), u(0.015, 0.03), u(0.015, 0.04));
            vec![
                block(l, w, t, Vector3::new(0.0, 0.0, t / 2.0))?,
                block(w, l, t, Vector3::new(0.0, 0.0, t / 2.0))?,
            ]
        }
        _ => {
            // Step block: two boxes of different heights side by side.
            let (w, d) = (u(0.03, 0.07), u(0.025, 0.05));
            let (h0, h1) = (u(0.02, 0.1), u(0.01, 0.05));
            vec![
                block(w, d, h0, Vector3::new(0.0, -d / 2.0, h0 / 2.0))?,
                block(w, d, h1, Vector3::new(0.0, d / 2.0, h1 / 2.0))?,
            ]
        }
    };
    let presets = Material::presets();
    let material = presets[rng.random_range(0..presets.len())].clone();
    let spec = ObjectSpec {
        name: PROCEDURAL_HELDOUT_NAME.into(),
        family: Family::Primitive,
        description: "held-out procedural object".into(),
        material,
        mass: None,
        geometry: ObjectGeometry::Compound(Compound::new(pieces).map_err(geometry_err)?),
    };
    build_light_enough(&spec, None)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn heldout_family_fits_the_envelope_and_rests_on_z0() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        for _ in 0..500 {
            let m = random_heldout_object(&mut rng).unwrap();
            m.check_envelope().unwrap();
            assert!(m.aabb.min.z.abs() < 1e-9, "{:?}", m.aabb);
            assert!(m.mass_properties.mass > 0.0 && m.height() > 0.01);
        }
    }

    #[test]
    fn heldout_meshes_are_watertight_and_decompose() {
        for spec in heldout_mesh_specs().unwrap() {
            let m = spec.build(None).unwrap();
            m.check_envelope().unwrap();
            let d = m.decomposition.as_ref().unwrap();
            assert!(d.pieces >= 2, "{}: {} pieces", m.name, d.pieces);
            assert!(
                d.volume_error < 0.5,
                "{}: volume error {}",
                m.name,
                d.volume_error
            );
            assert!(m.aabb.min.z.abs() < 1e-6, "{}: {:?}", m.name, m.aabb);
        }
    }
}
