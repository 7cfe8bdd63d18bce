//! TriGrasp tooling built on the simulation core (`grasp-core`): the benchmarks, the
//! validation reports and the object import report that the command line, the Python
//! bindings and `benches/` run.
//!
//! - [`benchmark`]: the IK, physics and camera timings behind `trigrasp bench ...` and the
//!   criterion benches;
//! - [`validation`]: reports that compare the models with the thesis's reference figures;
//! - [`import_report`]: object listings and the mesh import report of `trigrasp objects ...`.
//!
//! Nothing in `grasp-core` depends on this crate: the runtime never needs a benchmark or a
//! report to step an environment.

#![warn(missing_docs)]

pub mod benchmark;
pub mod import_report;
pub mod validation;
