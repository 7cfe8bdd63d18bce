//! The built-in object set and the object description -> physics model build.
//!
//! 24 objects after the thesis's set (section 4.6): 10 primitives and 14 everyday items, all
//! generated procedurally. Object frame: z up, resting pose with the lowest point on z = 0 and
//! the bounding box centred on the z axis. Sizes are bounding-box edges x × y × z in m; the
//! grasp width is the narrower horizontal edge (the gripper closes across it from above).
//!
//! | # | name | family | size (m) | mass (kg) | geometry |
//! |---|------|--------|----------|-----------|----------|
//! | 1 | `cube_40` | primitive | 0.040 × 0.040 × 0.040 | 0.045 | box |
//! | 2 | `cube_60` | primitive | 0.060 × 0.060 × 0.060 | 0.151 | box |
//! | 3 | `cube_80` | primitive | 0.080 × 0.080 × 0.080 | 0.358 | box |
//! | 4 | `flat_plate` | primitive | 0.120 × 0.080 × 0.010 | 0.067 | box (low) |
//! | 5 | `bar` | primitive | 0.200 × 0.030 × 0.030 | 0.126 | box (low) |
//! | 6 | `cylinder` | primitive | 0.060 × 0.060 × 0.100 | 0.198 | cylinder |
//! | 7 | `disc` | primitive | 0.080 × 0.080 × 0.020 | 0.070 | cylinder (low) |
//! | 8 | `sphere` | primitive | 0.050 × 0.050 × 0.050 | 0.069 | sphere |
//! | 9 | `capsule` | primitive | 0.130 × 0.050 × 0.050 | 0.137 | capsule, lying |
//! | 10 | `wedge` | primitive | 0.100 × 0.060 × 0.050 | 0.105 | convex hull |
//! | 11 | `book_paperback` | everyday | 0.180 × 0.110 × 0.025 | 0.300 | box (low) |
//! | 12 | `book_hardcover` | everyday | 0.200 × 0.130 × 0.030 | 0.550 | compound: boards, pages (low) |
//! | 13 | `bottle` | everyday | 0.066 × 0.066 × 0.205 | 0.520 | compound: cylinders, hull shoulder |
//! | 14 | `can` | everyday | 0.066 × 0.066 × 0.122 | 0.350 | cylinder |
//! | 15 | `mug` | everyday | 0.112 × 0.082 × 0.095 | 0.320 | compound: hollow wall, handle |
//! | 16 | `bowl` | everyday | 0.130 × 0.130 × 0.060 | 0.280 | revolved mesh, V-HACD (32 hulls) |
//! | 17 | `banana` | everyday | 0.155 × 0.048 × 0.036 | 0.120 | compound: curved hull chain (low) |
//! | 18 | `computer_mouse` | everyday | 0.110 × 0.062 × 0.037 | 0.090 | convex hull |
//! | 19 | `tennis_ball` | everyday | 0.067 × 0.067 × 0.067 | 0.058 | sphere |
//! | 20 | `glue_stick` | everyday | 0.110 × 0.029 × 0.029 | 0.040 | cylinders, lying (low) |
//! | 21 | `cup` | everyday | 0.080 × 0.080 × 0.095 | 0.030 | compound: tapered hollow wall |
//! | 22 | `remote_control` | everyday | 0.170 × 0.050 × 0.022 | 0.120 | chamfered convex hull (low) |
//! | 23 | `pen_holder` | everyday | 0.075 × 0.075 × 0.100 | 0.150 | compound: hollow wall |
//! | 24 | `smartphone` | everyday | 0.150 × 0.072 × 0.008 | 0.170 | chamfered convex hull (low) |
//!
//! Hollow items are built two ways: the bowl is a procedurally generated closed triangle mesh
//! (a revolved wall profile) decomposed by V-HACD through the cache, as the thesis did for
//! hollow shapes; the mug, cup and pen holder are compounds of convex wall segments built
//! directly (exact pieces, no decomposition cost). The banana is a chain of convex hulls along
//! a curved centre line. Masses are the documented figures; each object's density is the mass
//! over its collision volume (a filled bottle is not solid plastic), friction and restitution
//! come from the material preset.

use std::f64::consts::PI;
use std::path::Path;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use super::decompose::{
    decompose_within, CacheOutcome, DecompositionBudget, DecompositionCache, DecompositionError,
    Fallback, VhacdParams,
};
use super::io::load_mesh_with_repairs;
use super::mass::MassProperties;
use super::material::Material;
use super::mesh::{LoadOptions, MeshError, TriangleMesh};
use super::repair::RepairReport;
use super::shape::{Aabb, Compound, ConvexHull, ConvexShape, GeometryError, Piece, Primitive};
use crate::progress::Progress;

/// Widest grasp width (narrower horizontal extent) an object may have: the gripper opens to
/// about 0.155 m, less a margin for the approach.
pub const MAX_GRASP_WIDTH: f64 = 0.14;
/// Heaviest object: within the 15-60 N grip force at a friction coefficient near 0.4 with
/// margin for the lift acceleration.
pub const MAX_MASS: f64 = 1.5;
/// Objects at most this tall (m) count as low, which the thesis found hard to grasp.
pub const LOW_HEIGHT: f64 = 0.03;

/// Why an object could not be built or is outside the gripper's envelope.
#[derive(Debug, Error)]
pub enum ObjectError {
    /// Invalid primitive, hull, compound or material.
    #[error("{name}: {source}")]
    Geometry {
        /// The object.
        name: String,
        /// The cause.
        #[source]
        source: GeometryError,
    },
    /// The mesh could not be loaded or validated.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// Convex decomposition failed.
    #[error(transparent)]
    Decomposition(#[from] DecompositionError),
    /// The documented mass is not positive and finite.
    #[error("{name}: invalid mass {mass} kg")]
    InvalidMass {
        /// The object.
        name: String,
        /// The mass.
        mass: f64,
    },
    /// The collision geometry encloses no volume, so it cannot carry mass.
    #[error("{name}: collision geometry has no volume")]
    NoVolume {
        /// The object.
        name: String,
    },
    /// The object does not fit the gripper.
    #[error("{name}: {what} {value} exceeds the gripper envelope limit {limit}")]
    OutsideEnvelope {
        /// The object.
        name: String,
        /// Which figure.
        what: &'static str,
        /// Its value.
        value: f64,
        /// The limit.
        limit: f64,
    },
}

/// Coarse classification of objects, for sampling and reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Family {
    /// Geometric primitives (cubes, cylinders, spheres, ...).
    Primitive,
    /// Everyday items (books, bottles, mugs, fruit, ...).
    Everyday,
}

impl Family {
    /// Lower-case tag: `primitive` or `everyday`.
    pub fn tag(self) -> &'static str {
        match self {
            Self::Primitive => "primitive",
            Self::Everyday => "everyday",
        }
    }
}

/// Where an object's collision geometry comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectGeometry {
    /// Convex pieces given directly.
    Compound(Compound),
    /// A closed triangle mesh, decomposed into convex hulls by V-HACD when built.
    Mesh {
        /// The mesh in the object's frame (m).
        mesh: TriangleMesh,
        /// Decomposition parameters.
        params: VhacdParams,
    },
}

/// The description of an object, before any decomposition.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
    /// Unique snake_case name.
    pub name: String,
    /// Primitive or everyday item.
    pub family: Family,
    /// One line for listings.
    pub description: String,
    /// Surface and bulk material.
    pub material: Material,
    /// Documented mass (kg); `None` takes the material's density times the volume.
    pub mass: Option<f64>,
    /// Collision geometry.
    pub geometry: ObjectGeometry,
}

/// What the decomposition of a mesh object produced.
#[derive(Debug, Clone, PartialEq)]
pub struct DecompositionSummary {
    /// Convex hulls produced.
    pub pieces: usize,
    /// Relative volume error of the hulls against the mesh.
    pub volume_error: f64,
    /// Cache outcome, `None` when built without a cache.
    pub cache: Option<CacheOutcome>,
    /// Set when the decomposition is not the one asked for (the budget or V-HACD forced a
    /// cheaper one).
    pub fallback: Option<Fallback>,
}

/// A built object: convex collision pieces, mass properties and material, ready for the
/// physics engine.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectModel {
    /// Unique name.
    pub name: String,
    /// Primitive or everyday item.
    pub family: Family,
    /// Convex pieces in the object frame (z up, resting on z = 0, centred on the z axis).
    pub pieces: Vec<Piece>,
    /// Mass properties in the object frame.
    pub mass_properties: MassProperties,
    /// Material, with the density that gives the documented mass.
    pub material: Material,
    /// Collision volume, m^3.
    pub volume: f64,
    /// Bounding box in the object frame.
    pub aabb: Aabb,
    /// For mesh objects, what the decomposition produced.
    pub decomposition: Option<DecompositionSummary>,
}

impl ObjectModel {
    /// The narrower horizontal extent (m): the width the gripper closes across from above.
    pub fn grasp_width(&self) -> f64 {
        let e = self.aabb.extents();
        e.x.min(e.y)
    }

    /// Height in the resting pose (m).
    pub fn height(&self) -> f64 {
        self.aabb.extents().z
    }

    /// At most [`LOW_HEIGHT`] tall.
    pub fn is_low(&self) -> bool {
        self.height() <= LOW_HEIGHT + 1e-9
    }

    /// Checks grasp width and mass against [`MAX_GRASP_WIDTH`] and [`MAX_MASS`].
    pub fn check_envelope(&self) -> Result<(), ObjectError> {
        let out = |what, value, limit| ObjectError::OutsideEnvelope {
            name: self.name.clone(),
            what,
            value,
            limit,
        };
        if self.grasp_width() > MAX_GRASP_WIDTH {
            return Err(out("grasp width (m)", self.grasp_width(), MAX_GRASP_WIDTH));
        }
        if self.mass_properties.mass > MAX_MASS {
            return Err(out("mass (kg)", self.mass_properties.mass, MAX_MASS));
        }
        Ok(())
    }
}

impl ObjectSpec {
    /// An object from a mesh file: loaded with `options`, named after the file stem, massed
    /// from the material's density, decomposed with `params` when built.
    pub fn from_mesh_file(
        path: &Path,
        options: &LoadOptions,
        material: Material,
        params: VhacdParams,
    ) -> Result<Self, ObjectError> {
        Self::from_mesh_file_with_repairs(path, options, material, params).map(|(spec, _)| spec)
    }

    /// [`from_mesh_file`](Self::from_mesh_file), with what the repair on load changed.
    pub fn from_mesh_file_with_repairs(
        path: &Path,
        options: &LoadOptions,
        material: Material,
        params: VhacdParams,
    ) -> Result<(Self, RepairReport), ObjectError> {
        let (mesh, report) = load_mesh_with_repairs(path, options)?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "mesh".into());
        let spec = Self {
            description: format!("imported from {}", path.display()),
            name,
            family: Family::Everyday,
            material,
            mass: None,
            geometry: ObjectGeometry::Mesh { mesh, params },
        };
        Ok((spec, report))
    }

    /// Builds the physics model: decomposes mesh geometry (through `cache` when given, within
    /// the default [`DecompositionBudget`]), moves the pieces into the resting frame and
    /// computes the mass properties.
    pub fn build(&self, cache: Option<&DecompositionCache>) -> Result<ObjectModel, ObjectError> {
        self.build_with(cache, &DecompositionBudget::default(), None)
    }

    /// [`build`](Self::build) with the decomposition held to `budget` and stopped by
    /// `cancel` ([`decompose_within`]).
    pub fn build_with(
        &self,
        cache: Option<&DecompositionCache>,
        budget: &DecompositionBudget,
        cancel: Option<&Progress>,
    ) -> Result<ObjectModel, ObjectError> {
        let geometry_err = |source| ObjectError::Geometry {
            name: self.name.clone(),
            source,
        };
        self.material.validate().map_err(geometry_err)?;
        let (compound, decomposition) = match &self.geometry {
            ObjectGeometry::Compound(c) => (c.clone(), None),
            ObjectGeometry::Mesh { mesh, params } => {
                let (d, outcome) = match cache {
                    Some(cache) => {
                        let (d, o) = cache
                            .get_or_compute_within(&self.name, mesh, params, budget, cancel)?;
                        (d, Some(o))
                    }
                    None => (
                        decompose_within(&self.name, mesh, params, budget, cancel)?,
                        None,
                    ),
                };
                let summary = DecompositionSummary {
                    pieces: d.hulls.len(),
                    volume_error: d.volume_error,
                    cache: outcome,
                    fallback: d.fallback,
                };
                let pieces = d.hulls.into_iter().map(Piece::hull).collect();
                (Compound::new(pieces).map_err(geometry_err)?, Some(summary))
            }
        };
        // Rest on z = 0, centred on the z axis: the task places objects by this frame.
        let aabb = compound.aabb();
        let c = aabb.center();
        let shift = Translation3::new(-c.x, -c.y, -aabb.min.z);
        let pieces: Vec<Piece> = compound
            .pieces
            .into_iter()
            .map(|p| Piece::new(shift * p.pose, p.shape))
            .collect();
        let compound = Compound::new(pieces).map_err(geometry_err)?;
        let unit = compound.unit_mass_properties();
        let volume = unit.mass;
        if !(volume.is_finite() && volume > 0.0) {
            return Err(ObjectError::NoVolume {
                name: self.name.clone(),
            });
        }
        let density = match self.mass {
            Some(m) if m.is_finite() && m > 0.0 => m / volume,
            Some(m) => {
                return Err(ObjectError::InvalidMass {
                    name: self.name.clone(),
                    mass: m,
                })
            }
            None => self.material.density,
        };
        Ok(ObjectModel {
            name: self.name.clone(),
            family: self.family,
            aabb: compound.aabb(),
            pieces: compound.pieces,
            mass_properties: unit.scaled(density),
            material: self.material.with_density(density),
            volume,
            decomposition,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Builders. Dimensions are literals checked by the tests, so the constructors cannot fail on
// them; errors are still propagated rather than unwrapped.

type Built = Result<ObjectSpec, GeometryError>;

fn spec(
    name: &str,
    family: Family,
    description: &str,
    material: Material,
    mass: f64,
    pieces: Vec<Piece>,
) -> Built {
    Ok(ObjectSpec {
        name: name.into(),
        family,
        description: description.into(),
        material,
        mass: Some(mass),
        geometry: ObjectGeometry::Compound(Compound::new(pieces)?),
    })
}

fn at(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

/// A primitive rotated about `axis` by `angle` and placed at `at`.
fn rotated(primitive: Primitive, axis: Vector3<f64>, angle: f64, at: Vector3<f64>) -> Piece {
    let rot = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
    Piece::new(
        Isometry3::from_parts(Translation3::from(at), rot),
        ConvexShape::Primitive(primitive),
    )
}

/// One segment of a (possibly tapered) tube wall between angles `a0` and `a1`: the hull of
/// the inner and outer ring points at both angles and the mid angle. Convex, and with 16 or more
/// segments per turn its chords stay within a fraction of a millimetre of the true wall.
#[allow(clippy::too_many_arguments)]
fn wall_segment(
    inner_bottom: f64,
    outer_bottom: f64,
    inner_top: f64,
    outer_top: f64,
    z0: f64,
    z1: f64,
    a0: f64,
    a1: f64,
) -> Result<Piece, GeometryError> {
    let mut pts = Vec::with_capacity(12);
    for a in [a0, 0.5 * (a0 + a1), a1] {
        let (s, c) = a.sin_cos();
        for (r, z) in [
            (inner_bottom, z0),
            (outer_bottom, z0),
            (inner_top, z1),
            (outer_top, z1),
        ] {
            pts.push(Point3::new(r * c, r * s, z));
        }
    }
    Ok(Piece::hull(ConvexHull::from_points(&pts)?))
}

/// A hollow vessel: bottom disc plus `segments` wall pieces, radii at bottom and top.
fn vessel(
    outer_bottom: f64,
    outer_top: f64,
    wall: f64,
    height: f64,
    bottom: f64,
    segments: usize,
) -> Result<Vec<Piece>, GeometryError> {
    let mut pieces = vec![Piece::primitive_at(
        Primitive::cylinder(outer_bottom, bottom)?,
        at(0.0, 0.0, bottom / 2.0),
    )];
    // The wall rises from the top of the bottom disc, tapering linearly.
    let r_at = |z: f64| outer_bottom + (outer_top - outer_bottom) * z / height;
    let (ob, ot) = (r_at(bottom), outer_top);
    for s in 0..segments {
        let a0 = 2.0 * PI * s as f64 / segments as f64;
        let a1 = 2.0 * PI * (s + 1) as f64 / segments as f64;
        pieces.push(wall_segment(
            ob - wall,
            ob,
            ot - wall,
            ot,
            bottom,
            height,
            a0,
            a1,
        )?);
    }
    Ok(pieces)
}

/// A convex hull of a box with chamfered vertical and top/bottom edges.
fn chamfered_box(size: Vector3<f64>, chamfer: f64) -> Result<Piece, GeometryError> {
    let h = size / 2.0;
    let mut pts = Vec::new();
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                pts.push(Point3::new(
                    sx * (h.x - chamfer),
                    sy * h.y,
                    sz * (h.z - chamfer),
                ));
                pts.push(Point3::new(
                    sx * h.x,
                    sy * (h.y - chamfer),
                    sz * (h.z - chamfer),
                ));
                pts.push(Point3::new(
                    sx * (h.x - chamfer),
                    sy * (h.y - chamfer),
                    sz * h.z,
                ));
            }
        }
    }
    let pts: Vec<Point3<f64>> = pts
        .into_iter()
        .map(|p| p + Vector3::new(0.0, 0.0, h.z))
        .collect();
    Ok(Piece::hull(ConvexHull::from_points(&pts)?))
}

fn wedge() -> Result<Piece, GeometryError> {
    // Triangular prism: 0.10 long (x), 0.06 wide (y), rising from 0 to 0.05 along x.
    let mut pts = Vec::new();
    for y in [-0.03, 0.03] {
        pts.push(Point3::new(-0.05, y, 0.0));
        pts.push(Point3::new(0.05, y, 0.0));
        pts.push(Point3::new(0.05, y, 0.05));
    }
    Ok(Piece::hull(ConvexHull::from_points(&pts)?))
}

fn computer_mouse() -> Result<Piece, GeometryError> {
    // An elliptic footprint (0.110 x 0.062) with a dome peaking towards the rear at 0.037 m.
    let (a, b, top) = (0.055, 0.031, 0.037);
    let mut pts = Vec::new();
    let n = 24;
    for i in 0..n {
        let t = 2.0 * PI * i as f64 / n as f64;
        let (x, y) = (a * t.cos(), b * t.sin());
        pts.push(Point3::new(x, y, 0.0));
        pts.push(Point3::new(x, y, 0.008));
    }
    for i in 1..8 {
        for j in 0..n {
            let rho = i as f64 / 8.0;
            let t = 2.0 * PI * j as f64 / n as f64;
            let (u, v) = (rho * t.cos(), rho * t.sin());
            // Peak shifted 20 % towards -x (the palm rest).
            let du = u + 0.2;
            let dome = (1.0 - (du * du / 1.44 + v * v)).max(0.0).sqrt();
            pts.push(Point3::new(a * u, b * v, 0.008 + (top - 0.008) * dome));
        }
    }
    Ok(Piece::hull(ConvexHull::from_points(&pts)?))
}

fn banana() -> Result<Vec<Piece>, GeometryError> {
    // Centre line: an arc of radius 0.12 m over 76 degrees in the table plane; the cross
    // section swells from 6 mm radius at the tips to 18 mm mid-way.
    let (radius, span, n, ring) = (0.12, 76f64.to_radians(), 8usize, 12usize);
    let r_max = 0.018;
    let section = |t: f64| 0.006 + 0.012 * (PI * t).sin();
    let centre = |t: f64| {
        let a = -span / 2.0 + span * t;
        (
            Point3::new(radius * a.sin(), radius * (1.0 - a.cos()), r_max),
            a,
        )
    };
    let ring_points = |t: f64| {
        let (c, a) = centre(t);
        // Tangent of the arc is (cos a, sin a, 0); the ring spans the normal plane.
        let radial = Vector3::new(-a.sin(), a.cos(), 0.0);
        let up = Vector3::z();
        let r = section(t);
        (0..ring)
            .map(|k| {
                let phi = 2.0 * PI * k as f64 / ring as f64;
                c + (radial * phi.cos() + up * phi.sin()) * r
            })
            .collect::<Vec<_>>()
    };
    let mut pieces = Vec::with_capacity(n);
    for i in 0..n {
        let mut pts = ring_points(i as f64 / n as f64);
        pts.extend(ring_points((i + 1) as f64 / n as f64));
        pieces.push(Piece::hull(ConvexHull::from_points(&pts)?));
    }
    Ok(pieces)
}

/// The closed wall profile of the bowl in (r, z), counter-clockwise with the solid on the left.
fn bowl_mesh() -> TriangleMesh {
    let (foot, rim, height, wall, floor) = (0.030, 0.065, 0.060, 0.005, 0.008);
    let steps = 8;
    let mut profile = vec![(0.0, 0.0)];
    for s in 0..=steps {
        let phi = PI / 2.0 * s as f64 / steps as f64;
        profile.push((foot + (rim - foot) * phi.sin(), height * (1.0 - phi.cos())));
    }
    for s in (0..=steps).rev() {
        let phi = PI / 2.0 * s as f64 / steps as f64;
        profile.push((
            foot + (rim - wall - foot) * phi.sin(),
            floor + (height - floor) * (1.0 - phi.cos()),
        ));
    }
    profile.push((0.0, floor));
    TriangleMesh::revolve(&profile, 32)
}

/// V-HACD settings for the bowl: 2.7 mm voxels resolve its 5 mm wall.
///
/// Measured: 32 hulls, hull volume 34 % above the wall's (convex pieces bridge the chords of
/// the curved wall and neighbours overlap a little). Coarser
/// settings (resolution 32, concavity 0.05) give 10 hulls but double the volume; resolution 56
/// with concavity 0.0025 gives 47 hulls at 24 %; 32 pieces is the compromise for contact cost.
pub fn bowl_params() -> VhacdParams {
    VhacdParams {
        resolution: 48,
        concavity: 0.005,
        max_convex_hulls: 32,
        ..VhacdParams::default()
    }
}

fn all_specs() -> Result<Vec<ObjectSpec>, GeometryError> {
    use Family::{Everyday, Primitive as Prim};
    let y = Vector3::y();
    let half_pi = PI / 2.0;
    let mut v = vec![
        spec(
            "cube_40",
            Prim,
            "wooden cube, 40 mm",
            Material::wood(),
            0.045,
            vec![Piece::primitive_at(
                Primitive::cuboid(0.04, 0.04, 0.04)?,
                at(0.0, 0.0, 0.02),
            )],
        )?,
        spec(
            "cube_60",
            Prim,
            "wooden cube, 60 mm",
            Material::wood(),
            0.151,
            vec![Piece::primitive_at(
                Primitive::cuboid(0.06, 0.06, 0.06)?,
                at(0.0, 0.0, 0.03),
            )],
        )?,
        spec(
            "cube_80",
            Prim,
            "wooden cube, 80 mm",
            Material::wood(),
            0.358,
            vec![Piece::primitive_at(
                Primitive::cuboid(0.08, 0.08, 0.08)?,
                at(0.0, 0.0, 0.04),
            )],
        )?,
        spec(
            "flat_plate",
            Prim,
            "wooden plate 120 x 80 x 10 mm",
            Material::wood(),
            0.067,
            vec![Piece::primitive_at(
                Primitive::cuboid(0.12, 0.08, 0.01)?,
                at(0.0, 0.0, 0.005),
            )],
        )?,
        spec(
            "bar",
            Prim,
            "wooden bar 200 x 30 x 30 mm",
            Material::wood(),
            0.126,
            vec![Piece::primitive_at(
                Primitive::cuboid(0.20, 0.03, 0.03)?,
                at(0.0, 0.0, 0.015),
            )],
        )?,
        spec(
            "cylinder",
            Prim,
            "wooden cylinder, 60 mm diameter, 100 mm tall",
            Material::wood(),
            0.198,
            vec![Piece::primitive_at(
                Primitive::cylinder(0.03, 0.10)?,
                at(0.0, 0.0, 0.05),
            )],
        )?,
        spec(
            "disc",
            Prim,
            "wooden disc, 80 mm diameter, 20 mm thick",
            Material::wood(),
            0.070,
            vec![Piece::primitive_at(
                Primitive::cylinder(0.04, 0.02)?,
                at(0.0, 0.0, 0.01),
            )],
        )?,
        spec(
            "sphere",
            Prim,
            "plastic sphere, 50 mm",
            Material::plastic(),
            0.069,
            vec![Piece::primitive_at(
                Primitive::sphere(0.025)?,
                at(0.0, 0.0, 0.025),
            )],
        )?,
        spec(
            "capsule",
            Prim,
            "plastic capsule lying along x, 130 mm long, 50 mm thick",
            Material::plastic(),
            0.137,
            vec![rotated(
                Primitive::capsule(0.025, 0.08)?,
                y,
                half_pi,
                at(0.0, 0.0, 0.025),
            )],
        )?,
        spec(
            "wedge",
            Prim,
            "wooden wedge 100 x 60 mm rising to 50 mm",
            Material::wood(),
            0.105,
            vec![wedge()?],
        )?,
        spec(
            "book_paperback",
            Everyday,
            "paperback book lying flat, 180 x 110 x 25 mm",
            Material::cardboard(),
            0.300,
            vec![Piece::primitive_at(
                Primitive::cuboid(0.18, 0.11, 0.025)?,
                at(0.0, 0.0, 0.0125),
            )],
        )?,
        spec(
            "book_hardcover",
            Everyday,
            "hardcover book lying flat: 3 mm boards overhanging the pages, 200 x 130 x 30 mm",
            Material::cardboard(),
            0.550,
            vec![
                Piece::primitive_at(Primitive::cuboid(0.20, 0.13, 0.003)?, at(0.0, 0.0, 0.0015)),
                Piece::primitive_at(
                    Primitive::cuboid(0.194, 0.124, 0.024)?,
                    at(0.003, 0.0, 0.015),
                ),
                Piece::primitive_at(Primitive::cuboid(0.20, 0.13, 0.003)?, at(0.0, 0.0, 0.0285)),
                // Spine closing the -x side between the boards.
                Piece::primitive_at(
                    Primitive::cuboid(0.006, 0.13, 0.024)?,
                    at(-0.097, 0.0, 0.015),
                ),
            ],
        )?,
    ];
    // Bottle: 0.5 l water bottle; body, shoulder frustum (hull), neck and cap.
    let shoulder = {
        let mut pts = Vec::new();
        for k in 0..24 {
            let a = 2.0 * PI * k as f64 / 24.0;
            let (s, c) = a.sin_cos();
            pts.push(Point3::new(0.033 * c, 0.033 * s, 0.150));
            pts.push(Point3::new(0.0135 * c, 0.0135 * s, 0.185));
        }
        Piece::hull(ConvexHull::from_points(&pts)?)
    };
    v.push(spec(
        "bottle",
        Everyday,
        "0.5 l plastic water bottle, full, 66 mm diameter, 205 mm tall",
        Material::plastic(),
        0.520,
        vec![
            Piece::primitive_at(Primitive::cylinder(0.033, 0.150)?, at(0.0, 0.0, 0.075)),
            shoulder,
            Piece::primitive_at(Primitive::cylinder(0.0135, 0.008)?, at(0.0, 0.0, 0.189)),
            Piece::primitive_at(Primitive::cylinder(0.015, 0.012)?, at(0.0, 0.0, 0.199)),
        ],
    )?);
    v.push(spec(
        "can",
        Everyday,
        "full 330 ml aluminium can, 66 mm diameter, 122 mm tall",
        Material::metal(),
        0.350,
        vec![Piece::primitive_at(
            Primitive::cylinder(0.033, 0.122)?,
            at(0.0, 0.0, 0.061),
        )],
    )?);
    // Mug: 82 mm outer diameter, 4 mm wall, 95 mm tall, D handle on +x.
    let mut mug = vessel(0.041, 0.041, 0.004, 0.095, 0.008, 16)?;
    // Handle: two 20 mm arms from the wall and an upright, touching but not overlapping, so
    // no volume is counted twice.
    let arm = Primitive::cuboid(0.020, 0.012, 0.010)?;
    mug.push(Piece::primitive_at(arm, at(0.051, 0.0, 0.075)));
    mug.push(Piece::primitive_at(arm, at(0.051, 0.0, 0.025)));
    mug.push(Piece::primitive_at(
        Primitive::cuboid(0.010, 0.012, 0.060)?,
        at(0.066, 0.0, 0.050),
    ));
    v.push(spec(
        "mug",
        Everyday,
        "ceramic mug, 82 mm diameter, 95 mm tall, handle to 112 mm",
        Material::ceramic(),
        0.320,
        mug,
    )?);
    v.push(ObjectSpec {
        name: "bowl".into(),
        family: Everyday,
        description: "ceramic bowl, 130 mm diameter, 60 mm tall, 5 mm wall (V-HACD)".into(),
        material: Material::ceramic(),
        mass: Some(0.280),
        geometry: ObjectGeometry::Mesh {
            mesh: bowl_mesh(),
            params: bowl_params(),
        },
    });
    v.push(spec(
        "banana",
        Everyday,
        "banana lying on its side, curved, about 160 mm chord",
        Material::rubber().with_density(950.0),
        0.120,
        banana()?,
    )?);
    v.push(spec(
        "computer_mouse",
        Everyday,
        "computer mouse, 110 x 62 x 37 mm",
        Material::plastic(),
        0.090,
        vec![computer_mouse()?],
    )?);
    v.push(spec(
        "tennis_ball",
        Everyday,
        "tennis ball, 67 mm",
        Material::rubber(),
        0.058,
        vec![Piece::primitive_at(
            Primitive::sphere(0.0335)?,
            at(0.0, 0.0, 0.0335),
        )],
    )?);
    v.push(spec(
        "glue_stick",
        Everyday,
        "glue stick lying along x: 29 mm body and cap, 110 mm long",
        Material::plastic(),
        0.040,
        vec![
            rotated(
                Primitive::cylinder(0.0145, 0.080)?,
                y,
                half_pi,
                at(-0.015, 0.0, 0.0145),
            ),
            rotated(
                Primitive::cylinder(0.0145, 0.030)?,
                y,
                half_pi,
                at(0.040, 0.0, 0.0145),
            ),
        ],
    )?);
    v.push(spec(
        "cup",
        Everyday,
        "plastic drinking cup, 55 mm base to 80 mm rim, 95 mm tall",
        Material::plastic(),
        0.030,
        vessel(0.0275, 0.040, 0.003, 0.095, 0.004, 16)?,
    )?);
    v.push(spec(
        "remote_control",
        Everyday,
        "TV remote control lying flat, 170 x 50 x 22 mm",
        Material::plastic(),
        0.120,
        vec![chamfered_box(Vector3::new(0.17, 0.05, 0.022), 0.004)?],
    )?);
    v.push(spec(
        "pen_holder",
        Everyday,
        "metal pen holder, 75 mm diameter, 100 mm tall, 2 mm wall",
        Material::metal(),
        0.150,
        vessel(0.0375, 0.0375, 0.002, 0.100, 0.004, 16)?,
    )?);
    v.push(spec(
        "smartphone",
        Everyday,
        "smartphone lying flat, 150 x 72 x 8 mm",
        Material::glass(),
        0.170,
        vec![chamfered_box(Vector3::new(0.150, 0.072, 0.008), 0.002)?],
    )?);
    Ok(v)
}

/// The 24 built-in objects, in a stable order (primitives first).
///
/// Building them ([`ObjectSpec::build`]) is cheap except for the bowl, whose V-HACD run takes
/// a fraction of a second and is cached when a cache is given.
pub fn builtin_objects() -> Vec<ObjectSpec> {
    // The literals above are valid by construction and covered by the tests; an error here is
    // a programming mistake, so report it loudly in debug builds and skip nothing silently.
    match all_specs() {
        Ok(v) => v,
        Err(e) => panic!("built-in object table is invalid: {e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_has_24_unique_names_in_both_families() {
        let specs = builtin_objects();
        assert_eq!(specs.len(), 24);
        let mut names: Vec<&str> = specs.iter().map(|s| s.name.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), 24);
        assert_eq!(
            specs
                .iter()
                .filter(|s| s.family == Family::Primitive)
                .count(),
            10
        );
    }

    #[test]
    fn compound_objects_build_with_their_documented_mass() {
        for s in builtin_objects() {
            if matches!(s.geometry, ObjectGeometry::Mesh { .. }) {
                continue;
            }
            let m = s.build(None).unwrap();
            assert!(
                (m.mass_properties.mass - s.mass.unwrap()).abs() < 1e-12,
                "{}",
                s.name
            );
            assert!(m.mass_properties.is_physical(), "{}", s.name);
            assert!(m.aabb.min.z.abs() < 1e-12, "{} rests on z = 0", s.name);
        }
    }

    #[test]
    fn invalid_mass_is_rejected() {
        let mut s = builtin_objects().remove(0);
        s.mass = Some(-1.0);
        assert!(matches!(
            s.build(None),
            Err(ObjectError::InvalidMass { .. })
        ));
    }
}
