//! Errors of the physics layer.

use thiserror::Error;

use crate::float_text::ErrorText;

/// What can go wrong in the simulation.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// A configuration or input value is out of its allowed range.
    #[error("invalid physics parameter: {field} = {value}; allowed: {allowed}")]
    InvalidParameter {
        /// Name of the offending field (dotted path).
        field: String,
        /// The value that was given, formatted.
        value: String,
        /// The allowed range or set of values.
        allowed: String,
    },
    /// The simulation state became non-finite or exploded, or the engine panicked; the world
    /// must be rebuilt (its state is no longer trustworthy).
    #[error("physics fault at t = {time_s} s: {reason}")]
    Fault {
        /// Simulated time at which the fault was detected, s.
        time_s: f64,
        /// What was detected.
        reason: String,
    },
    /// The robot model could not be built (URDF parse, chain or inertial problem).
    #[error("robot model: {0}")]
    Model(String),
    /// A handle does not name a body or joint of this world.
    #[error("unknown {what} handle")]
    UnknownHandle {
        /// Kind of handle (body, collider, joint).
        what: String,
    },
}

impl SimError {
    /// Shorthand for [`SimError::InvalidParameter`].
    pub(crate) fn invalid(
        field: impl Into<String>,
        value: impl ErrorText,
        allowed: impl Into<String>,
    ) -> Self {
        SimError::InvalidParameter {
            field: field.into(),
            value: value.error_text(),
            allowed: allowed.into(),
        }
    }
}
