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
//!
//! The long runs have `_with_progress` variants that count their work in a
//! [`Progress`](grasp_core::progress::Progress) and stop when it is cancelled, returning
//! [`Stopped::Cancelled`] instead of a report.

#![warn(missing_docs)]

pub mod benchmark;
pub mod import_report;
pub mod validation;

use grasp_core::arm::KinematicsError;
use grasp_core::progress::Cancelled;
use grasp_core::sim::SimError;

/// Why a run that can be stopped returned no report: it was cancelled, or it failed.
#[derive(Debug, thiserror::Error)]
pub enum Stopped<E: std::error::Error + 'static> {
    /// [`Progress::cancel`](grasp_core::progress::Progress::cancel) was called before the
    /// run finished.
    #[error(transparent)]
    Cancelled(#[from] Cancelled),
    /// The run failed with its own error.
    #[error(transparent)]
    Failed(E),
}

impl From<SimError> for Stopped<SimError> {
    fn from(e: SimError) -> Self {
        Stopped::Failed(e)
    }
}

impl From<KinematicsError> for Stopped<KinematicsError> {
    fn from(e: KinematicsError) -> Self {
        Stopped::Failed(e)
    }
}
