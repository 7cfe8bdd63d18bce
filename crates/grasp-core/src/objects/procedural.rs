//! A procedural object family for training: random boxes, cylinders, spheres, capsules,
//! rounded bars and two-piece compounds (L shapes, lidded cylinders, dumbbells), sized within
//! the gripper's envelope, in random materials. None of them is one of the 24 built-ins, and
//! none belongs to the held-out family of [`heldout`](super::heldout), so an agent trained on
//! this family meets both as unknown objects.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::RngExt;

use super::builtin::{Family, ObjectError, ObjectGeometry, ObjectModel, ObjectSpec, MAX_MASS};
use super::decompose::DecompositionCache;
use super::material::Material;
use super::shape::{Compound, ConvexShape, Piece, Primitive};

/// The name every procedural object carries (its index in task infos is the last one).
pub const PROCEDURAL_NAME: &str = "procedural";

/// Kinds of the family, drawn uniformly.
const KINDS: usize = 7;

/// A random object of the family, built (no decomposition needed: primitives only).
pub fn random_object<R: rand::Rng + ?Sized>(rng: &mut R) -> Result<ObjectModel, ObjectError> {
    let geometry_err = |source| ObjectError::Geometry {
        name: PROCEDURAL_NAME.into(),
        source,
    };
    let mut u = |lo: f64, hi: f64| rng.random_range(lo..=hi);
    let kind = (u(0.0, KINDS as f64 - 1e-9)).floor() as usize;
    let at = |x: f64, y: f64, z: f64| Vector3::new(x, y, z);
    let pieces: Vec<Piece> = match kind {
        0 => {
            let (w, d, h) = (u(0.03, 0.09), u(0.03, 0.13), u(0.015, 0.13));
            vec![Piece::primitive_at(
                Primitive::cuboid(w, d, h).map_err(geometry_err)?,
                at(0.0, 0.0, h / 2.0),
            )]
        }
        1 => {
            let (r, h) = (u(0.015, 0.045), u(0.015, 0.16));
            vec![Piece::primitive_at(
                Primitive::cylinder(r, h).map_err(geometry_err)?,
                at(0.0, 0.0, h / 2.0),
            )]
        }
        2 => {
            let r = u(0.02, 0.045);
            vec![Piece::primitive_at(
                Primitive::sphere(r).map_err(geometry_err)?,
                at(0.0, 0.0, r),
            )]
        }
        3 => {
            // Lying capsule: its axis horizontal.
            let (r, l) = (u(0.012, 0.035), u(0.03, 0.12));
            let lying = Isometry3::from_parts(
                Translation3::new(0.0, 0.0, r),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            );
            vec![Piece::new(
                lying,
                ConvexShape::Primitive(Primitive::capsule(r, l).map_err(geometry_err)?),
            )]
        }
        4 => {
            // L shape: a base plate and an upright block at one end.
            let (w, d, t) = (u(0.03, 0.07), u(0.06, 0.13), u(0.012, 0.03));
            let (bd, bh) = (u(0.015, d / 2.0), u(0.02, 0.08));
            vec![
                Piece::primitive_at(
                    Primitive::cuboid(w, d, t).map_err(geometry_err)?,
                    at(0.0, 0.0, t / 2.0),
                ),
                Piece::primitive_at(
                    Primitive::cuboid(w, bd, bh).map_err(geometry_err)?,
                    at(0.0, (d - bd) / 2.0, t + bh / 2.0),
                ),
            ]
        }
        5 => {
            // Lidded cylinder: a wider disc on top.
            let (r, h) = (u(0.015, 0.035), u(0.03, 0.12));
            let (lr, lh) = (u(r + 0.003, r + 0.012), u(0.008, 0.02));
            vec![
                Piece::primitive_at(
                    Primitive::cylinder(r, h).map_err(geometry_err)?,
                    at(0.0, 0.0, h / 2.0),
                ),
                Piece::primitive_at(
                    Primitive::cylinder(lr, lh).map_err(geometry_err)?,
                    at(0.0, 0.0, h + lh / 2.0),
                ),
            ]
        }
        _ => {
            // Dumbbell lying along y: two end boxes and a bar between them.
            let (s, l, br) = (u(0.025, 0.05), u(0.04, 0.09), u(0.008, 0.015));
            let lying = Isometry3::from_parts(
                Translation3::new(0.0, 0.0, s / 2.0),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            );
            vec![
                Piece::primitive_at(
                    Primitive::cuboid(s, s, s).map_err(geometry_err)?,
                    at(0.0, -(l + s) / 2.0, s / 2.0),
                ),
                Piece::primitive_at(
                    Primitive::cuboid(s, s, s).map_err(geometry_err)?,
                    at(0.0, (l + s) / 2.0, s / 2.0),
                ),
                Piece::new(
                    lying,
                    ConvexShape::Primitive(
                        Primitive::cylinder(br, l + 0.002).map_err(geometry_err)?,
                    ),
                ),
            ]
        }
    };
    let presets = Material::presets();
    let material = presets[rng.random_range(0..presets.len())].clone();
    let spec = ObjectSpec {
        name: PROCEDURAL_NAME.into(),
        family: Family::Primitive,
        description: "procedural training object".into(),
        material,
        mass: None,
        geometry: ObjectGeometry::Compound(Compound::new(pieces).map_err(geometry_err)?),
    };
    build_light_enough(&spec, None)
}

/// Builds a random object (a mesh decomposed through `cache` where one is given), scaling
/// its density down into the mass envelope where a dense material made it too heavy (solid
/// metal blocks).
pub(super) fn build_light_enough(
    spec: &ObjectSpec,
    cache: Option<&DecompositionCache>,
) -> Result<ObjectModel, ObjectError> {
    let mut model = spec.build(cache)?;
    if model.mass_properties.mass > MAX_MASS {
        let density = model.material.density * 0.9 * MAX_MASS / model.mass_properties.mass;
        model.mass_properties = model
            .mass_properties
            .scaled(density / model.material.density);
        model.material = model.material.with_density(density);
    }
    Ok(model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn random_objects_fit_the_envelope_and_rest_on_z0() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for _ in 0..500 {
            let m = random_object(&mut rng).unwrap();
            m.check_envelope().unwrap();
            assert!(m.aabb.min.z.abs() < 1e-9, "{:?}", m.aabb);
            assert!(m.mass_properties.mass > 0.0 && m.height() > 0.01);
        }
    }
}
