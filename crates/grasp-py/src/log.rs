//! Episode logs (MCAP files): their summary as Python objects.

use grasp_core::log::EpisodeLog;
use pyo3::prelude::*;

use crate::errors::{compute, LogError};
use crate::to_python::to_python;

/// The summary of an episode log (MCAP file): channels, message counts, duration and
/// metadata. A missing, truncated, corrupt or non-MCAP file raises `LogError`.
#[pyfunction]
pub(crate) fn mcap_summary<'py>(py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
    let summary = compute(py, || {
        let log = EpisodeLog::open(path).map_err(|e| LogError::new_err(e.to_string()))?;
        Ok(log.summary())
    })?;
    to_python(py, &summary)
}
