//! TriGrasp tooling built on the simulation core (`grasp-core`): the benchmarks, the
//! validation reports and the object import report that the command line, the Python
//! bindings and `benches/` run.
//!
//! Nothing in `grasp-core` depends on this crate: the runtime never needs a benchmark or a
//! report to step an environment.

#![warn(missing_docs)]

pub mod validation;
