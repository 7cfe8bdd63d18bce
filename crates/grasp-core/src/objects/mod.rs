//! Graspable objects: primitives, meshes, convex decomposition and the built-in set.
