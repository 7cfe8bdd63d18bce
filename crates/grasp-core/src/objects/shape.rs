//! Convex collision pieces: primitives, convex hulls and compounds of them.
//!
//! Axis convention: cylinders and capsules run along their local z axis (the world is z-up and
//! upright bottles and cans are the common case). Rapier's cylinder runs along y, so the physics
//! engine rotates it by 90 degrees about x when it builds the collider; a capsule can be built
//! there directly from its two segment end points.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};
use parry3d_f64::math::Vector as PVector;
use thiserror::Error;

use super::mass::{surface_mass_properties, MassProperties};

/// Invalid geometry or parameters of a shape, a material or an object.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum GeometryError {
    /// A dimension, density or other figure is not finite or outside its range.
    #[error("invalid {what}: {value} ({reason})")]
    InvalidParameter {
        /// Which figure.
        what: &'static str,
        /// The offending value.
        value: f64,
        /// Why it is rejected.
        reason: &'static str,
    },
    /// A convex hull could not be built from the given points.
    #[error("convex hull of {points} points failed: {reason}")]
    DegenerateHull {
        /// How many points were given.
        points: usize,
        /// What the hull algorithm reported.
        reason: String,
    },
    /// A compound without pieces.
    #[error("a compound needs at least one piece")]
    EmptyCompound,
    /// A pose with non-finite entries.
    #[error("piece {index} has a non-finite pose")]
    NonFinitePose {
        /// Index of the piece in the compound.
        index: usize,
    },
}

fn positive(what: &'static str, value: f64) -> Result<f64, GeometryError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(GeometryError::InvalidParameter {
            what,
            value,
            reason: "must be finite and positive",
        })
    }
}

/// An axis-aligned bounding box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    /// Smallest corner.
    pub min: Point3<f64>,
    /// Largest corner.
    pub max: Point3<f64>,
}

impl Aabb {
    /// The empty box, neutral for [`Aabb::merged`].
    pub fn empty() -> Self {
        Self {
            min: Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
            max: Point3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
        }
    }

    /// The bounding box of points; [`Aabb::empty`] for none.
    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Point3<f64>>) -> Self {
        points.into_iter().fold(Self::empty(), |b, p| Self {
            min: b.min.inf(p),
            max: b.max.sup(p),
        })
    }

    /// The smallest box holding both.
    pub fn merged(&self, other: &Self) -> Self {
        Self {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }

    /// Edge lengths (zero for the empty box).
    pub fn extents(&self) -> Vector3<f64> {
        (self.max - self.min).map(|v| v.max(0.0))
    }

    /// Centre point.
    pub fn center(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }
}

/// A convex primitive with exact closed-form volume and inertia.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Primitive {
    /// A box centred on the origin.
    Cuboid {
        /// Half edge lengths along x, y, z (m).
        half_extents: Vector3<f64>,
    },
    /// A solid cylinder centred on the origin, axis along z.
    Cylinder {
        /// Radius (m).
        radius: f64,
        /// Half the height (m).
        half_height: f64,
    },
    /// A solid sphere centred on the origin.
    Sphere {
        /// Radius (m).
        radius: f64,
    },
    /// A capsule centred on the origin: a cylinder of height `2 half_height` along z with
    /// hemispherical caps of the same radius.
    Capsule {
        /// Radius of the cylinder and the caps (m).
        radius: f64,
        /// Half the length of the cylindrical part (m); the total length is
        /// `2 (half_height + radius)`.
        half_height: f64,
    },
}

impl Primitive {
    /// A box from its full edge lengths (m).
    pub fn cuboid(x: f64, y: f64, z: f64) -> Result<Self, GeometryError> {
        Ok(Self::Cuboid {
            half_extents: Vector3::new(
                positive("box size x", x)? / 2.0,
                positive("box size y", y)? / 2.0,
                positive("box size z", z)? / 2.0,
            ),
        })
    }

    /// A cylinder from its radius and full height (m).
    pub fn cylinder(radius: f64, height: f64) -> Result<Self, GeometryError> {
        Ok(Self::Cylinder {
            radius: positive("cylinder radius", radius)?,
            half_height: positive("cylinder height", height)? / 2.0,
        })
    }

    /// A sphere from its radius (m).
    pub fn sphere(radius: f64) -> Result<Self, GeometryError> {
        Ok(Self::Sphere {
            radius: positive("sphere radius", radius)?,
        })
    }

    /// A capsule from its radius and the length of its cylindrical part (m); a zero length
    /// gives a sphere-shaped capsule.
    pub fn capsule(radius: f64, cylinder_length: f64) -> Result<Self, GeometryError> {
        let radius = positive("capsule radius", radius)?;
        if !(cylinder_length.is_finite() && cylinder_length >= 0.0) {
            return Err(GeometryError::InvalidParameter {
                what: "capsule cylinder length",
                value: cylinder_length,
                reason: "must be finite and non-negative",
            });
        }
        Ok(Self::Capsule {
            radius,
            half_height: cylinder_length / 2.0,
        })
    }

    /// Checks the dimensions of a value built by hand rather than through the constructors.
    pub fn validate(&self) -> Result<(), GeometryError> {
        match *self {
            Self::Cuboid { half_extents } => {
                for v in half_extents.iter() {
                    positive("box half extent", *v)?;
                }
            }
            Self::Cylinder {
                radius,
                half_height,
            } => {
                positive("cylinder radius", radius)?;
                positive("cylinder half height", half_height)?;
            }
            Self::Sphere { radius } => {
                positive("sphere radius", radius)?;
            }
            Self::Capsule {
                radius,
                half_height,
            } => {
                positive("capsule radius", radius)?;
                if !(half_height.is_finite() && half_height >= 0.0) {
                    return Err(GeometryError::InvalidParameter {
                        what: "capsule half height",
                        value: half_height,
                        reason: "must be finite and non-negative",
                    });
                }
            }
        }
        Ok(())
    }

    /// Volume in m^3.
    pub fn volume(&self) -> f64 {
        match *self {
            Self::Cuboid { half_extents: h } => 8.0 * h.x * h.y * h.z,
            Self::Cylinder {
                radius: r,
                half_height: h,
            } => 2.0 * PI * r * r * h,
            Self::Sphere { radius: r } => 4.0 / 3.0 * PI * r * r * r,
            Self::Capsule {
                radius: r,
                half_height: h,
            } => PI * r * r * (2.0 * h + 4.0 / 3.0 * r),
        }
    }

    /// Mass properties for a density of 1 kg/m^3 (so the mass is the volume), centred on the
    /// origin of the primitive's frame.
    pub fn unit_mass_properties(&self) -> MassProperties {
        let m = self.volume();
        let diag = match *self {
            Self::Cuboid { half_extents: h } => {
                let (x2, y2, z2) = (h.x * h.x, h.y * h.y, h.z * h.z);
                Vector3::new(y2 + z2, x2 + z2, x2 + y2) * (m / 3.0)
            }
            Self::Cylinder {
                radius: r,
                half_height: h,
            } => {
                let side = m * (3.0 * r * r + 4.0 * h * h) / 12.0;
                Vector3::new(side, side, m * r * r / 2.0)
            }
            Self::Sphere { radius: r } => Vector3::repeat(0.4 * m * r * r),
            Self::Capsule {
                radius: r,
                half_height: h,
            } => {
                let mc = PI * r * r * 2.0 * h;
                let ms = 4.0 / 3.0 * PI * r * r * r;
                // Each hemisphere: 83/320 m r^2 about its own centre of mass, which sits 3r/8
                // from its flat face; summed and shifted this is ms (2r^2/5 + h^2 + 3hr/4).
                let side = mc * (3.0 * r * r + 4.0 * h * h) / 12.0
                    + ms * (0.4 * r * r + h * h + 0.75 * h * r);
                let axial = mc * r * r / 2.0 + ms * 0.4 * r * r;
                Vector3::new(side, side, axial)
            }
        };
        MassProperties {
            mass: m,
            center_of_mass: Point3::origin(),
            inertia: Matrix3::from_diagonal(&diag),
        }
    }

    /// Bounding box in the primitive's own frame.
    pub fn local_aabb(&self) -> Aabb {
        let h = match *self {
            Self::Cuboid { half_extents } => half_extents,
            Self::Cylinder {
                radius,
                half_height,
            } => Vector3::new(radius, radius, half_height),
            Self::Sphere { radius } => Vector3::repeat(radius),
            Self::Capsule {
                radius,
                half_height,
            } => Vector3::new(radius, radius, half_height + radius),
        };
        Aabb {
            min: Point3::from(-h),
            max: Point3::from(h),
        }
    }

    /// Bounding box after placing the primitive at `pose` (tight for boxes and spheres; for
    /// rotated round shapes the exact extreme along each world axis is used).
    pub fn aabb(&self, pose: &Isometry3<f64>) -> Aabb {
        let r = pose.rotation.to_rotation_matrix();
        let r = r.matrix();
        let c = pose.translation.vector;
        let half = match *self {
            Self::Cuboid { half_extents } => r.abs() * half_extents,
            Self::Sphere { radius } => Vector3::repeat(radius),
            Self::Cylinder {
                radius,
                half_height,
            } => {
                // Extent along world axis i of a disc of radius r with normal a: r sqrt(1-a_i^2).
                let a = r.column(2);
                Vector3::from_fn(|i, _| {
                    half_height * a[i].abs() + radius * (1.0 - a[i] * a[i]).max(0.0).sqrt()
                })
            }
            Self::Capsule {
                radius,
                half_height,
            } => {
                let a = r.column(2);
                Vector3::from_fn(|i, _| half_height * a[i].abs() + radius)
            }
        };
        Aabb {
            min: Point3::from(c - half),
            max: Point3::from(c + half),
        }
    }
}

/// A convex polyhedron: hull vertices and outward-oriented triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvexHull {
    /// Hull vertices (m).
    pub vertices: Vec<Point3<f64>>,
    /// Triangles as indices into `vertices`, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl ConvexHull {
    /// The convex hull of a point cloud (parry's quickhull).
    ///
    /// Fails on fewer than four points, non-finite points and flat or collinear clouds, which
    /// have no volume and cannot carry mass.
    pub fn from_points(points: &[Point3<f64>]) -> Result<Self, GeometryError> {
        let fail = |reason: String| GeometryError::DegenerateHull {
            points: points.len(),
            reason,
        };
        if points.len() < 4 {
            return Err(fail("fewer than 4 points".into()));
        }
        if !points
            .iter()
            .all(|p| p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(fail("non-finite point".into()));
        }
        let input: Vec<PVector> = points.iter().map(to_parry).collect();
        let (v, t) = parry3d_f64::transformation::try_convex_hull(&input)
            .map_err(|e| fail(format!("{e:?}")))?;
        let hull = Self {
            vertices: v.iter().map(from_parry).collect(),
            triangles: t,
        };
        let volume = hull.volume();
        let scale = Aabb::from_points(&hull.vertices).extents().max();
        // A flat cloud yields a hull of zero volume; reject it relative to its size so that
        // round-off thin slabs do not pass either.
        if volume.is_nan() || volume <= 1e-12 * scale * scale * scale {
            return Err(fail(format!("flat hull (volume {volume:e} m^3)")));
        }
        Ok(hull)
    }

    /// Enclosed volume in m^3 (divergence theorem over the hull's triangles).
    pub fn volume(&self) -> f64 {
        self.unit_mass_properties().mass
    }

    /// Mass properties for a density of 1 kg/m^3, in the hull's frame.
    pub fn unit_mass_properties(&self) -> MassProperties {
        surface_mass_properties(&self.vertices, &self.triangles)
    }

    /// Bounding box after placing the hull at `pose`.
    pub fn aabb(&self, pose: &Isometry3<f64>) -> Aabb {
        Aabb::from_points(&self.vertices.iter().map(|p| pose * p).collect::<Vec<_>>())
    }
}

pub(crate) fn to_parry(p: &Point3<f64>) -> PVector {
    PVector::new(p.x, p.y, p.z)
}

pub(crate) fn from_parry(p: &PVector) -> Point3<f64> {
    Point3::new(p.x, p.y, p.z)
}

/// The geometry of one convex collision piece.
#[derive(Debug, Clone, PartialEq)]
pub enum ConvexShape {
    /// A primitive with an exact collision shape in the physics engine.
    Primitive(Primitive),
    /// A convex polyhedron.
    Hull(ConvexHull),
}

impl ConvexShape {
    /// Volume in m^3.
    pub fn volume(&self) -> f64 {
        match self {
            Self::Primitive(p) => p.volume(),
            Self::Hull(h) => h.volume(),
        }
    }

    /// Unit-density mass properties in the shape's frame.
    pub fn unit_mass_properties(&self) -> MassProperties {
        match self {
            Self::Primitive(p) => p.unit_mass_properties(),
            Self::Hull(h) => h.unit_mass_properties(),
        }
    }

    /// Bounding box after placing the shape at `pose`.
    pub fn aabb(&self, pose: &Isometry3<f64>) -> Aabb {
        match self {
            Self::Primitive(p) => p.aabb(pose),
            Self::Hull(h) => h.aabb(pose),
        }
    }
}

/// A convex piece placed in an object's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece {
    /// Pose of the piece's frame in the object's frame.
    pub pose: Isometry3<f64>,
    /// The piece's geometry in its own frame.
    pub shape: ConvexShape,
}

impl Piece {
    /// A piece at a pose.
    pub fn new(pose: Isometry3<f64>, shape: ConvexShape) -> Self {
        Self { pose, shape }
    }

    /// A primitive translated (not rotated) to `at`.
    pub fn primitive_at(primitive: Primitive, at: Vector3<f64>) -> Self {
        Self::new(
            Isometry3::translation(at.x, at.y, at.z),
            ConvexShape::Primitive(primitive),
        )
    }

    /// A hull whose vertices are already in the object's frame.
    pub fn hull(hull: ConvexHull) -> Self {
        Self::new(Isometry3::identity(), ConvexShape::Hull(hull))
    }
}

/// Several convex pieces forming one rigid body.
///
/// Pieces are assumed not to overlap: overlapping volume would be counted twice in the mass.
/// Built-in objects are built that way; decomposition hulls may overlap slightly, which the
/// volume error of the decomposition reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Compound {
    /// The pieces, in a stable order.
    pub pieces: Vec<Piece>,
}

impl Compound {
    /// A compound of at least one piece with finite poses.
    pub fn new(pieces: Vec<Piece>) -> Result<Self, GeometryError> {
        if pieces.is_empty() {
            return Err(GeometryError::EmptyCompound);
        }
        for (index, p) in pieces.iter().enumerate() {
            let finite = p.pose.translation.vector.iter().all(|v| v.is_finite())
                && p.pose.rotation.coords.iter().all(|v| v.is_finite());
            if !finite {
                return Err(GeometryError::NonFinitePose { index });
            }
            if let ConvexShape::Primitive(prim) = &p.shape {
                prim.validate()?;
            }
        }
        Ok(Self { pieces })
    }

    /// Total volume in m^3 (sum over pieces).
    pub fn volume(&self) -> f64 {
        self.pieces.iter().map(|p| p.shape.volume()).sum()
    }

    /// Unit-density mass properties of the whole, combined by the parallel-axis theorem.
    pub fn unit_mass_properties(&self) -> MassProperties {
        let parts: Vec<MassProperties> = self
            .pieces
            .iter()
            .map(|p| p.shape.unit_mass_properties().transformed(&p.pose))
            .collect();
        MassProperties::sum(&parts)
    }

    /// Bounding box of all pieces in the object's frame.
    pub fn aabb(&self) -> Aabb {
        self.pieces
            .iter()
            .fold(Aabb::empty(), |b, p| b.merged(&p.shape.aabb(&p.pose)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::UnitQuaternion;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-300)
    }

    #[test]
    fn primitive_volumes_match_closed_forms() {
        let b = Primitive::cuboid(0.1, 0.2, 0.3).unwrap();
        assert!(close(b.volume(), 0.006, 1e-14));
        let c = Primitive::cylinder(0.05, 0.2).unwrap();
        assert!(close(c.volume(), PI * 0.0025 * 0.2, 1e-14));
        let s = Primitive::sphere(0.1).unwrap();
        assert!(close(s.volume(), 4.0 / 3.0 * PI * 1e-3, 1e-14));
        let k = Primitive::capsule(0.1, 0.2).unwrap();
        assert!(close(
            k.volume(),
            PI * 0.01 * 0.2 + 4.0 / 3.0 * PI * 1e-3,
            1e-14
        ));
    }

    #[test]
    fn primitive_inertias_match_closed_forms() {
        let b = Primitive::cuboid(0.1, 0.2, 0.3)
            .unwrap()
            .unit_mass_properties();
        let m = 0.006;
        assert!(close(b.inertia[(0, 0)], m * (0.04 + 0.09) / 12.0, 1e-13));
        assert!(close(b.inertia[(1, 1)], m * (0.01 + 0.09) / 12.0, 1e-13));
        assert!(close(b.inertia[(2, 2)], m * (0.01 + 0.04) / 12.0, 1e-13));
        let c = Primitive::cylinder(0.05, 0.2)
            .unwrap()
            .unit_mass_properties();
        assert!(close(c.inertia[(2, 2)], c.mass * 0.0025 / 2.0, 1e-13));
        assert!(close(
            c.inertia[(0, 0)],
            c.mass * (3.0 * 0.0025 + 0.04) / 12.0,
            1e-13
        ));
        let s = Primitive::sphere(0.1).unwrap().unit_mass_properties();
        assert!(close(s.inertia[(1, 1)], 0.4 * s.mass * 0.01, 1e-13));
    }

    #[test]
    fn capsule_without_cylinder_is_a_sphere_and_with_one_exceeds_the_parts() {
        let k = Primitive::capsule(0.1, 0.0).unwrap().unit_mass_properties();
        let s = Primitive::sphere(0.1).unwrap().unit_mass_properties();
        assert!((k.inertia - s.inertia).abs().max() < 1e-18);
        // A capsule's transverse inertia equals the cylinder plus two hemispheres placed by
        // the parallel-axis theorem; check against a direct numeric integration over z slices.
        let (r, h) = (0.03, 0.05);
        let cap = Primitive::capsule(r, 2.0 * h)
            .unwrap()
            .unit_mass_properties();
        let n = 200_000;
        let (lo, hi) = (-(h + r), h + r);
        let dz = (hi - lo) / n as f64;
        let mut ixx = 0.0;
        for i in 0..n {
            let z: f64 = lo + (i as f64 + 0.5) * dz;
            let excess = (z.abs() - h).max(0.0);
            let rho2 = (r * r - excess * excess).max(0.0);
            let area = PI * rho2;
            // Thin disc about a diameter plus the shift to the centre plane.
            ixx += (area * rho2 / 4.0 + area * z * z) * dz;
        }
        assert!(
            close(cap.inertia[(0, 0)], ixx, 1e-6),
            "{} vs {ixx}",
            cap.inertia[(0, 0)]
        );
    }

    #[test]
    fn invalid_dimensions_are_typed_errors() {
        assert!(matches!(
            Primitive::cuboid(0.1, -1.0, 0.1),
            Err(GeometryError::InvalidParameter {
                what: "box size y",
                ..
            })
        ));
        assert!(Primitive::sphere(f64::NAN).is_err());
        assert!(Primitive::cylinder(0.1, f64::INFINITY).is_err());
        assert!(Primitive::capsule(0.1, -0.1).is_err());
        assert!(matches!(
            Compound::new(vec![]),
            Err(GeometryError::EmptyCompound)
        ));
    }

    #[test]
    fn hull_of_box_corners_matches_the_box() {
        let pts: Vec<Point3<f64>> = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 1 == 0 { -0.05 } else { 0.05 },
                    if i & 2 == 0 { -0.1 } else { 0.1 },
                    if i & 4 == 0 { -0.15 } else { 0.15 },
                )
            })
            .collect();
        let hull = ConvexHull::from_points(&pts).unwrap();
        let mp = hull.unit_mass_properties();
        let exact = Primitive::cuboid(0.1, 0.2, 0.3)
            .unwrap()
            .unit_mass_properties();
        assert!(close(mp.mass, exact.mass, 1e-12));
        assert!(mp.center_of_mass.coords.norm() < 1e-15);
        assert!((mp.inertia - exact.inertia).abs().max() < 1e-14);
        let flat: Vec<Point3<f64>> = pts.iter().map(|p| Point3::new(p.x, p.y, 0.0)).collect();
        assert!(matches!(
            ConvexHull::from_points(&flat),
            Err(GeometryError::DegenerateHull { .. })
        ));
        let mut nan = pts.clone();
        nan[3].x = f64::NAN;
        assert!(ConvexHull::from_points(&nan).is_err());
    }

    #[test]
    fn compound_of_two_boxes_equals_the_long_box() {
        let half = Primitive::cuboid(0.1, 0.1, 0.2).unwrap();
        let compound = Compound::new(vec![
            Piece::primitive_at(half, Vector3::new(0.0, 0.0, 0.1)),
            Piece::primitive_at(half, Vector3::new(0.0, 0.0, -0.1)),
        ])
        .unwrap();
        let whole = Primitive::cuboid(0.1, 0.1, 0.4)
            .unwrap()
            .unit_mass_properties();
        let mp = compound.unit_mass_properties();
        assert!(close(mp.mass, whole.mass, 1e-14));
        assert!((mp.inertia - whole.inertia).abs().max() < 1e-16);
        let b = compound.aabb();
        assert!((b.extents() - Vector3::new(0.1, 0.1, 0.4)).norm() < 1e-15);
    }

    #[test]
    fn rotated_cylinder_aabb_is_tight() {
        let c = Primitive::cylinder(0.03, 0.1).unwrap();
        let lying = Isometry3::from_parts(
            nalgebra::Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI / 2.0),
        );
        let b = c.aabb(&lying);
        assert!((b.extents() - Vector3::new(0.06, 0.1, 0.06)).norm() < 1e-12);
    }
}
