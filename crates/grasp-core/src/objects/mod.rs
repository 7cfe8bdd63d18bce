//! Graspable objects: primitives, meshes, convex decomposition and the built-in set.
//!
//! Everything is in SI units (m, kg, s) and `f64`. The physics engine turns an
//! [`ObjectModel`]'s convex [`Piece`]s into colliders (primitives map to exact Rapier shapes,
//! hulls to convex polyhedra) and uses its [`MassProperties`] and [`Material`] as they are.
//!
//! - [`shape`]: primitives (box, cylinder, sphere, capsule) with closed-form mass properties,
//!   convex hulls and compounds of placed pieces;
//! - [`mesh`] and [`io`]: triangle meshes, OBJ/STL/PLY loading that turns hostile input into
//!   typed errors, divergence-theorem volume and watertightness;
//! - [`repair`]: welding, degenerate and duplicate triangles, orientation, holes, as real
//!   exports need;
//! - [`decompose`](mod@decompose): parry's V-HACD with exposed parameters, a time and memory
//!   budget with fallbacks, cancellation and an on-disk cache;
//! - [`builtin`]: the 24 built-in objects and the [`ObjectSpec`] -> [`ObjectModel`] build;
//! - [`procedural`]: the random training family; [`heldout`]: the disjoint held-out family
//!   and the held-out meshes (evaluation only);
//! - [`source`]: a user's files as objects (a mesh, a folder or dataset, a manifest, an
//!   object URDF read by [`urdf_object`]), resolved with content digests.

pub mod builtin;
pub mod decompose;
pub mod heldout;
pub mod io;
pub mod mass;
pub mod material;
pub mod mesh;
pub mod procedural;
pub mod repair;
pub mod shape;
pub mod source;
pub mod urdf_object;

pub use builtin::{
    builtin_objects, DecompositionSummary, Family, ObjectError, ObjectGeometry, ObjectModel,
    ObjectSpec,
};
pub use decompose::{
    decompose, decompose_within, estimate_cost, CacheOutcome, CostEstimate, Decomposition,
    DecompositionBudget, DecompositionCache, DecompositionError, Fallback, FallbackKind,
    VhacdParams, VoxelFill,
};
pub use io::{
    load_mesh, load_mesh_with_repairs, load_obj, load_ply, load_stl, parse_obj, parse_ply,
    parse_stl, parse_with_repairs, MeshFormat,
};
pub use mass::MassProperties;
pub use material::Material;
pub use mesh::{LoadOptions, MeshError, Topology, TriangleMesh};
pub use repair::RepairReport;
pub use shape::{Aabb, Compound, ConvexHull, ConvexShape, GeometryError, Piece, Primitive};
pub use source::{ObjectEntry, ObjectSource, ResolvedEntry, SourceError, SourceObject};
