//! Irregular mesh objects: generated triangle meshes that look like things found in a house or
//! a garden rather than like primitives, decomposed by V-HACD like any user mesh.
//!
//! Six kinds, each a closed, consistently wound surface before any decomposition:
//!
//! - **stone**: an ellipsoid whose radius is modulated by a few random smooth waves over the
//!   sphere (pebbles, potatoes, river stones);
//! - **peanut**: the union of two overlapping balls, squashed and noised, with a waist between
//!   them (a concave, two-lobed shape);
//! - **superquadric**: a superellipsoid with random exponents, from soap-bar boxy to pinched
//!   and concave between its corners;
//! - **extrusion**: a random closed outline (concave lobes allowed), extruded and tapered
//!   (cookie cutters, toy blocks, flat tools);
//! - **banana**: a tube of varying radius along a short arc, rounded at both ends;
//! - **horseshoe**: the same tube along most of a circle (a C, deeply concave).
//!
//! Each object is placed lying (its shortest axis vertical) or standing (its longest axis
//! vertical), then scaled into the hand's envelope: a width the open hand spans and the
//! phalanges can hold (see [`HAND_FIT`]). Materials and masses come from the same presets as
//! the procedural families.
//!
//! Three fixed collections are drawn from disjoint random streams, so no object is in two:
//! [`IRREGULAR_NAME`] (`irregular_00` ..) for training, [`IRREGULAR_VALIDATION_NAME`]
//! (`irregular_validation_00` ..) for choosing checkpoints and settings, and
//! [`IRREGULAR_HELDOUT_NAME`] (`irregular_heldout_00` ..) for reported evaluations only. An object is the same on every machine
//! (the generator is seeded by its collection and index, and ChaCha8 and the arithmetic are
//! deterministic), so its decomposition is cached like a file's.

use std::f64::consts::{PI, TAU};

use nalgebra::{Point3, Vector3};
use rand::{Rng, RngExt, SeedableRng};

use super::builtin::{Family, ObjectError, ObjectGeometry, ObjectModel, ObjectSpec};
use super::decompose::{DecompositionCache, VhacdParams};
use super::material::Material;
use super::mesh::TriangleMesh;
use super::procedural::build_light_enough;

/// The training collection's name in object lists (it expands to its members).
pub const IRREGULAR_NAME: &str = "irregular";
/// The validation collection's name in object lists (it expands to its members).
pub const IRREGULAR_VALIDATION_NAME: &str = "irregular_validation";
/// The held-out collection's name in object lists (it expands to its members).
pub const IRREGULAR_HELDOUT_NAME: &str = "irregular_heldout";

/// A fixed collection of irregular objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Collection {
    /// For training: [`IRREGULAR_NAME`].
    Training,
    /// For choosing checkpoints and settings, never a reported test set:
    /// [`IRREGULAR_VALIDATION_NAME`].
    Validation,
    /// For evaluation only: [`IRREGULAR_HELDOUT_NAME`].
    HeldOut,
}

impl Collection {
    /// Every collection.
    pub const ALL: [Collection; 3] = [
        Collection::Training,
        Collection::Validation,
        Collection::HeldOut,
    ];

    /// The collection's name in object lists.
    pub fn name(self) -> &'static str {
        match self {
            Collection::Training => IRREGULAR_NAME,
            Collection::Validation => IRREGULAR_VALIDATION_NAME,
            Collection::HeldOut => IRREGULAR_HELDOUT_NAME,
        }
    }

    /// Objects in the collection: 64 to train on, 24 to validate on and 24 held out (as many
    /// as the built-ins, so that 4 episodes per object make 96 episodes).
    pub fn len(self) -> usize {
        match self {
            Collection::Training => 64,
            Collection::Validation | Collection::HeldOut => 24,
        }
    }

    /// Whether the collection is empty (never).
    pub fn is_empty(self) -> bool {
        self.len() == 0
    }

    /// The collection called `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The name of member `index`: the collection's name and two digits.
    pub fn member_name(self, index: usize) -> String {
        format!("{}_{index:02}", self.name())
    }

    /// The names of every member, in order.
    pub fn member_names(self) -> Vec<String> {
        (0..self.len()).map(|i| self.member_name(i)).collect()
    }

    /// The seed of member `index`: the collections' streams never meet (their keys differ
    /// in the high word).
    fn seed(self, index: usize) -> u64 {
        let key: u64 = match self {
            Collection::Training => 0x1a2b_0001,
            Collection::HeldOut => 0x1a2b_0002,
            Collection::Validation => 0x1a2b_0003,
        };
        (key << 32) | index as u64
    }
}

/// The member `name` refers to (`irregular_07`, `irregular_heldout_12`), if it is one.
pub fn member(name: &str) -> Option<(Collection, usize)> {
    // The other prefixes extend the training one: try them first.
    [
        Collection::HeldOut,
        Collection::Validation,
        Collection::Training,
    ]
    .into_iter()
    .find_map(|c| {
        let digits = name.strip_prefix(c.name())?.strip_prefix('_')?;
        if digits.len() != 2 || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let index: usize = digits.parse().ok()?;
        (index < c.len()).then_some((c, index))
    })
}

/// Every name this module knows: the collections and all their members.
pub fn known_names() -> Vec<String> {
    let mut names = Vec::new();
    for c in Collection::ALL {
        names.push(c.name().to_string());
        names.extend(c.member_names());
    }
    names
}

/// The shape kinds, cycled through by index so that every kind is equally represented.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A noised ellipsoid.
    Stone,
    /// Two overlapping balls with a waist.
    Peanut,
    /// A superellipsoid.
    Superquadric,
    /// An extruded random outline.
    Extrusion,
    /// A tube along a short arc.
    Banana,
    /// A tube along most of a circle.
    Horseshoe,
}

impl Kind {
    const ALL: [Kind; 6] = [
        Kind::Stone,
        Kind::Peanut,
        Kind::Superquadric,
        Kind::Extrusion,
        Kind::Banana,
        Kind::Horseshoe,
    ];

    /// Lower-case name, as in descriptions.
    pub fn tag(self) -> &'static str {
        match self {
            Kind::Stone => "stone",
            Kind::Peanut => "peanut",
            Kind::Superquadric => "superquadric",
            Kind::Extrusion => "extrusion",
            Kind::Banana => "banana",
            Kind::Horseshoe => "horseshoe",
        }
    }
}

/// What the hand can take, m: the width across the grasp (the smaller horizontal extent)
/// between one phalanx width with margin (32 mm is the smallest object held, see
/// `task::graspability`) and what the open hand spans with margin, the larger horizontal
/// extent at most the envelope's, and a height the fingers reach around: at least
/// [`LOW_HEIGHT`](super::builtin::LOW_HEIGHT), below which the thesis found objects hard
/// to grasp at all (the built-ins keep such flat objects).
pub const HAND_FIT: HandFit = HandFit {
    width: [0.038, 0.10],
    length: [0.045, 0.13],
    height: [0.03, 0.13],
};

/// Ranges of an object's extents, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandFit {
    /// The smaller horizontal extent.
    pub width: [f64; 2],
    /// The larger horizontal extent.
    pub length: [f64; 2],
    /// The vertical extent.
    pub height: [f64; 2],
}

impl HandFit {
    /// The range of uniform scale factors that bring extents `e` into the fit, if any.
    fn scales(&self, e: &Vector3<f64>) -> Option<(f64, f64)> {
        let (w, l) = (e.x.min(e.y), e.x.max(e.y));
        let mut range = (0.0f64, f64::INFINITY);
        for (v, r) in [(w, self.width), (l, self.length), (e.z, self.height)] {
            let v = v.max(1e-9);
            range = (range.0.max(r[0] / v), range.1.min(r[1] / v));
        }
        // Shrunk a little so that round-off cannot push an extent out.
        let (lo, hi) = (range.0 * (1.0 + 1e-9), range.1 * (1.0 - 1e-9));
        (lo <= hi).then_some((lo, hi))
    }

    /// Whether extents `e` lie within the fit.
    pub fn contains(&self, e: &Vector3<f64>) -> bool {
        let (w, l) = (e.x.min(e.y), e.x.max(e.y));
        let inside = |v: f64, r: [f64; 2]| (r[0]..=r[1]).contains(&v);
        inside(w, self.width) && inside(l, self.length) && inside(e.z, self.height)
    }
}

/// Draws before a kind's parameters give up (never reached with these ranges: tested).
const MAX_DRAWS: usize = 64;

/// V-HACD settings of the irregular objects: the defaults, which keep the peanut's waist and
/// the horseshoe's gap (tested by the volume error).
fn params() -> VhacdParams {
    VhacdParams::default()
}

/// The kind of member `index`.
pub fn kind_of(index: usize) -> Kind {
    Kind::ALL[index % Kind::ALL.len()]
}

/// The specification of member `index` of `collection`: its mesh generated, not decomposed.
pub fn spec(collection: Collection, index: usize) -> Result<ObjectSpec, ObjectError> {
    let name = collection.member_name(index);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(collection.seed(index));
    let kind = kind_of(index);
    let mut last = None;
    for _ in 0..MAX_DRAWS {
        let raw = generate(kind, &mut rng);
        let lying = rng.random_bool(if kind == Kind::Horseshoe || kind == Kind::Banana {
            1.0
        } else {
            0.5
        });
        let placed = place(raw, lying);
        // The scales at which every extent fits the hand; none: draw again.
        let Some((lo, hi)) = HAND_FIT.scales(&placed.aabb().extents()) else {
            last = Some(placed.aabb().extents());
            continue;
        };
        let mesh = scaled(placed, rng.random_range(lo..=hi));
        let e = mesh.aabb().extents();
        let presets = Material::presets();
        let material = presets[rng.random_range(0..presets.len())].clone();
        let description = format!(
            "irregular {} {}, {:.0} x {:.0} x {:.0} mm (generated mesh, V-HACD)",
            kind.tag(),
            if lying { "lying" } else { "standing" },
            e.x * 1e3,
            e.y * 1e3,
            e.z * 1e3
        );
        return Ok(ObjectSpec {
            name,
            family: Family::Everyday,
            description,
            material,
            mass: None,
            geometry: ObjectGeometry::Mesh {
                mesh,
                params: params(),
            },
        });
    }
    Err(ObjectError::OutsideEnvelope {
        name,
        what: "extents after scaling (m)",
        value: last.map_or(f64::NAN, |e| e.x.min(e.y)),
        limit: HAND_FIT.width[0],
    })
}

/// Member `name` built and decomposed through the on-disk cache (an unwritable cache only
/// costs the decomposition). `None` for other names.
pub fn irregular_object(name: &str) -> Option<Result<ObjectModel, ObjectError>> {
    let (collection, index) = member(name)?;
    Some(spec(collection, index).and_then(|spec| {
        let cache = DecompositionCache::default_location();
        build_light_enough(&spec, Some(&cache)).or_else(|_| build_light_enough(&spec, None))
    }))
}

/// The raw surface of one object of `kind`, in its own frame (not yet placed or scaled).
fn generate<R: Rng + ?Sized>(kind: Kind, rng: &mut R) -> TriangleMesh {
    match kind {
        Kind::Stone => {
            let axes = Vector3::new(
                1.0,
                rng.random_range(0.6..=1.0),
                rng.random_range(0.35..=0.8),
            );
            let waves = Waves::random(rng, 4, 0.10);
            radial(|d| ellipsoid_radius(&d, &axes) * waves.factor(&d))
        }
        Kind::Peanut => {
            let (s, r1) = (rng.random_range(0.45..=0.7), rng.random_range(0.75..=1.0));
            let r2 = r1 * rng.random_range(0.7..=1.0);
            let squash = Vector3::new(
                1.0,
                rng.random_range(0.7..=1.0),
                rng.random_range(0.6..=1.0),
            );
            let waves = Waves::random(rng, 3, 0.05);
            let lobes = [
                (Vector3::new(-s, 0.0, 0.0), r1),
                (Vector3::new(s, 0.0, 0.0), r2),
            ];
            let mut m = radial(|d| {
                let exit = |(c, r): (Vector3<f64>, f64)| {
                    let b = d.dot(&c);
                    b + (b * b - c.norm_squared() + r * r).max(0.0).sqrt()
                };
                exit(lobes[0]).max(exit(lobes[1])) * waves.factor(&d)
            });
            for v in &mut m.vertices {
                v.coords.component_mul_assign(&squash);
            }
            m
        }
        Kind::Superquadric => {
            let axes = Vector3::new(
                1.0,
                rng.random_range(0.5..=1.0),
                rng.random_range(0.35..=0.9),
            );
            let e1 = rng.random_range(0.3..=2.2);
            let e2 = rng.random_range(0.3..=2.2);
            radial(|d| {
                let p = |v: f64, a: f64, e: f64| (v / a).abs().powf(2.0 / e);
                let f =
                    (p(d.x, axes.x, e2) + p(d.y, axes.y, e2)).powf(e2 / e1) + p(d.z, axes.z, e1);
                f.max(1e-12).powf(-e1 / 2.0)
            })
        }
        Kind::Extrusion => {
            let lobes: Vec<(usize, f64, f64)> = (2..=5)
                .map(|k| (k, rng.random_range(0.0..=0.11), rng.random_range(0.0..=TAU)))
                .collect();
            let stretch = rng.random_range(1.0..=1.6);
            let height = rng.random_range(0.25..=1.2);
            let taper = rng.random_range(0.7..=1.0);
            let outline: Vec<(f64, f64)> = (0..OUTLINE_POINTS)
                .map(|i| {
                    let a = TAU * i as f64 / OUTLINE_POINTS as f64;
                    let r = 1.0
                        + lobes
                            .iter()
                            .map(|&(k, amp, ph)| amp * (k as f64 * a + ph).cos())
                            .sum::<f64>();
                    (stretch * r * a.cos(), r * a.sin())
                })
                .collect();
            extrude(&outline, height, taper)
        }
        Kind::Banana | Kind::Horseshoe => {
            let span = if kind == Kind::Banana {
                rng.random_range(0.35..=0.7) * PI
            } else {
                rng.random_range(1.2..=1.5) * PI
            };
            let thickness = if kind == Kind::Banana {
                rng.random_range(0.22..=0.38)
            } else {
                rng.random_range(0.3..=0.4)
            };
            let swell = (rng.random_range(0.0..=0.25), rng.random_range(0.0..=TAU));
            tube_along_arc(span, thickness, swell)
        }
    }
}

/// Outline points of an extrusion.
const OUTLINE_POINTS: usize = 48;

/// Smooth random waves over the unit sphere: `1 + sum a_k sin(w_k (d . u_k) + phi_k)`.
struct Waves(Vec<(Vector3<f64>, f64, f64, f64)>);

impl Waves {
    fn random<R: Rng + ?Sized>(rng: &mut R, count: usize, amplitude: f64) -> Self {
        Waves(
            (0..count)
                .map(|_| {
                    let z: f64 = rng.random_range(-1.0..=1.0);
                    let a: f64 = rng.random_range(0.0..=TAU);
                    let s = (1.0 - z * z).sqrt();
                    let u = Vector3::new(s * a.cos(), s * a.sin(), z);
                    let w = rng.random_range(1.5..=4.0);
                    let amp = amplitude * rng.random_range(0.3..=1.0);
                    (u, w, amp, rng.random_range(0.0..=TAU))
                })
                .collect(),
        )
    }

    /// The radius factor in direction `d` (a unit vector); at least 0.5, so the surface stays
    /// star-shaped about the centre.
    fn factor(&self, d: &Vector3<f64>) -> f64 {
        let sum: f64 = self
            .0
            .iter()
            .map(|(u, w, amp, phi)| amp * (w * d.dot(u) + phi).sin())
            .sum();
        (1.0 + sum).max(0.5)
    }
}

/// Radius of the ellipsoid of semi-axes `axes` along the unit direction `d`.
fn ellipsoid_radius(d: &Vector3<f64>, axes: &Vector3<f64>) -> f64 {
    let q = d.component_div(axes);
    1.0 / q.norm().max(1e-12)
}

/// Sphere resolution of the star-shaped kinds: segments around, rings from pole to pole.
const SPHERE_SEGMENTS: usize = 32;
const SPHERE_RINGS: usize = 16;

/// A closed surface star-shaped about the origin: a UV sphere's vertices moved along their
/// directions to `radius(direction)`.
fn radial(radius: impl Fn(Vector3<f64>) -> f64) -> TriangleMesh {
    let mut m = TriangleMesh::uv_sphere(1.0, SPHERE_SEGMENTS, SPHERE_RINGS);
    for v in &mut m.vertices {
        let d = v.coords.normalize();
        *v = Point3::from(d * radius(d));
    }
    m.orient_outward();
    m
}

/// A prism over the closed, star-shaped (about the origin) `outline` in the xy plane, from
/// z = 0 to `height`, its top scaled by `taper` about the axis.
fn extrude(outline: &[(f64, f64)], height: f64, taper: f64) -> TriangleMesh {
    let n = outline.len() as u32;
    let mut vertices: Vec<Point3<f64>> = Vec::with_capacity(2 * outline.len() + 2);
    vertices.extend(outline.iter().map(|&(x, y)| Point3::new(x, y, 0.0)));
    vertices.extend(
        outline
            .iter()
            .map(|&(x, y)| Point3::new(taper * x, taper * y, height)),
    );
    let (bottom, top) = (2 * n, 2 * n + 1);
    vertices.push(Point3::origin());
    vertices.push(Point3::new(0.0, 0.0, height));
    let mut triangles = Vec::with_capacity(4 * outline.len());
    for i in 0..n {
        let j = (i + 1) % n;
        // The outline runs counter-clockwise seen from above: these face outwards.
        triangles.push([i, j, n + j]);
        triangles.push([i, n + j, n + i]);
        triangles.push([bottom, j, i]);
        triangles.push([top, n + i, n + j]);
    }
    let mut m = TriangleMesh {
        vertices,
        triangles,
    };
    m.orient_outward();
    m
}

/// Rings along a tube's arc, rings of each rounded end, and points around each ring.
const TUBE_RINGS: usize = 36;
const CAP_RINGS: usize = 5;
const TUBE_SEGMENTS: usize = 16;

/// A tube along an arc of unit radius spanning `span` rad in the xy plane, of radius
/// `thickness` (swelling by `swell.0` with phase `swell.1` along it), closed by a half ball
/// at each end.
fn tube_along_arc(span: f64, thickness: f64, swell: (f64, f64)) -> TriangleMesh {
    let start = -span / 2.0;
    // Centre, tangent and radius at the fraction `s` of the arc.
    let at = |s: f64| {
        let a = start + span * s;
        let centre = Vector3::new(a.cos(), a.sin(), 0.0);
        let tangent = Vector3::new(-a.sin(), a.cos(), 0.0);
        let radius = thickness * (1.0 + swell.0 * (TAU * s + swell.1).sin());
        (centre, tangent, radius)
    };
    // Each ring: its centre, its radius and the arc's tangent there (the ring's normal).
    let mut rings: Vec<(Vector3<f64>, f64, Vector3<f64>)> = Vec::new();
    let (c0, t0, r0) = at(0.0);
    let (c1, t1, r1) = at(1.0);
    for k in 1..=CAP_RINGS {
        let beta = 0.5 * PI * k as f64 / (CAP_RINGS + 1) as f64;
        rings.push((c0 - t0 * r0 * beta.cos(), r0 * beta.sin(), t0));
    }
    for k in 0..TUBE_RINGS {
        let (c, t, r) = at(k as f64 / (TUBE_RINGS - 1) as f64);
        rings.push((c, r, t));
    }
    for k in (1..=CAP_RINGS).rev() {
        let beta = 0.5 * PI * k as f64 / (CAP_RINGS + 1) as f64;
        rings.push((c1 + t1 * r1 * beta.cos(), r1 * beta.sin(), t1));
    }
    let mut vertices = vec![Point3::from(c0 - t0 * r0), Point3::from(c1 + t1 * r1)];
    for (c, r, t) in &rings {
        let out = Vector3::new(t.y, -t.x, 0.0);
        for j in 0..TUBE_SEGMENTS {
            let a = TAU * j as f64 / TUBE_SEGMENTS as f64;
            vertices.push(Point3::from(
                c + (out * a.cos() + Vector3::z() * a.sin()) * *r,
            ));
        }
    }
    let last = rings.len() - 1;
    let ring = |k: usize, j: usize| (2 + k * TUBE_SEGMENTS + j % TUBE_SEGMENTS) as u32;
    let mut triangles = Vec::new();
    for k in 0..last {
        for j in 0..TUBE_SEGMENTS {
            triangles.push([ring(k, j), ring(k + 1, j), ring(k + 1, j + 1)]);
            triangles.push([ring(k, j), ring(k + 1, j + 1), ring(k, j + 1)]);
        }
    }
    for j in 0..TUBE_SEGMENTS {
        triangles.push([0, ring(0, j), ring(0, j + 1)]);
        triangles.push([1, ring(last, j + 1), ring(last, j)]);
    }
    let mut m = TriangleMesh {
        vertices,
        triangles,
    };
    m.orient_outward();
    m
}

/// `mesh` turned by a cyclic permutation of its axes (a proper rotation) so that its shortest
/// extent is vertical (`lying`) or its longest (standing).
fn place(mut mesh: TriangleMesh, lying: bool) -> TriangleMesh {
    let e = mesh.aabb().extents();
    let axis = if lying { e.imin() } else { e.imax() };
    // Cyclic shifts keep the handedness, so the winding stays outward.
    let shift = (axis + 1) % 3;
    for v in &mut mesh.vertices {
        let c = v.coords;
        *v = Point3::new(c[(shift) % 3], c[(shift + 1) % 3], c[(shift + 2) % 3]);
    }
    mesh
}

/// `mesh` scaled by `factor` about the origin.
fn scaled(mut mesh: TriangleMesh, factor: f64) -> TriangleMesh {
    for v in &mut mesh.vertices {
        v.coords *= factor;
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn member_names_round_trip_and_others_are_refused() {
        for c in Collection::ALL {
            for i in 0..c.len() {
                assert_eq!(member(&c.member_name(i)), Some((c, i)));
            }
            assert_eq!(member(&c.member_name(c.len())), None);
        }
        for bad in [
            "irregular",
            "irregular_",
            "irregular_7",
            "irregular_007",
            "irregular_heldout_x1",
            "mesh_vase",
        ] {
            assert_eq!(member(bad), None, "{bad}");
        }
        assert_eq!(
            Collection::from_name("irregular_heldout"),
            Some(Collection::HeldOut)
        );
    }

    #[test]
    fn every_member_is_watertight_and_fits_the_hand() {
        for c in Collection::ALL {
            for i in 0..c.len() {
                let s = spec(c, i).unwrap();
                let ObjectGeometry::Mesh { mesh, .. } = &s.geometry else {
                    panic!("{}: not a mesh", s.name);
                };
                assert!(mesh.is_watertight(), "{}", s.name);
                assert!(mesh.signed_volume() > 0.0, "{}", s.name);
                assert!(HAND_FIT.contains(&mesh.aabb().extents()), "{}", s.name);
            }
        }
    }

    #[test]
    fn the_collections_share_no_mesh_and_members_are_reproducible() {
        let meshes = |c: Collection| -> Vec<Vec<Point3<f64>>> {
            (0..c.len())
                .map(|i| match spec(c, i).unwrap().geometry {
                    ObjectGeometry::Mesh { mesh, .. } => mesh.vertices,
                    ObjectGeometry::Compound(_) => unreachable!(),
                })
                .collect()
        };
        let all: Vec<Vec<Vec<Point3<f64>>>> = Collection::ALL.into_iter().map(meshes).collect();
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                assert!(a.iter().all(|m| !b.contains(m)));
            }
        }
        let held = &all[2];
        assert_eq!(*held, meshes(Collection::HeldOut));
    }
}
