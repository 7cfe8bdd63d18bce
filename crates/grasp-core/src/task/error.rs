//! Errors of the grasping task.

use thiserror::Error;

use crate::arm::KinematicsError;
use crate::objects::source::SourceError;
use crate::objects::ObjectError;
use crate::sim::SimError;

/// What can go wrong when building or stepping the task.
#[derive(Debug, Error)]
pub enum TaskError {
    /// A configuration or input value is out of its allowed range.
    #[error("invalid task parameter: {field} = {value}; allowed: {allowed}")]
    InvalidParameter {
        /// Name of the offending field (dotted path; `env[i].action[j]` for actions).
        field: String,
        /// The value that was given, formatted.
        value: String,
        /// The allowed range or set of values.
        allowed: String,
    },
    /// The configuration text could not be parsed (unknown key, wrong type).
    #[error("task configuration: {0}")]
    Config(String),
    /// An object could not be built.
    #[error(transparent)]
    Object(#[from] ObjectError),
    /// An object source (a mesh file, a folder, a manifest, an object URDF) could not be
    /// resolved or loaded; the message names the entry and the file.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// The physics layer refused or faulted.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// An episode log could not be written or read.
    #[error(transparent)]
    Log(#[from] crate::log::LogError),
    /// A snapshot does not fit this batch or did not replay to the state it records.
    #[error("snapshot: {0}")]
    Snapshot(String),
    /// The kinematics has no answer where one is required (the home pose).
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
    /// A picture of an episode could not be rendered or written.
    #[error(transparent)]
    Camera(#[from] crate::camera::CameraError),
    /// The work was stopped by [`Progress::cancel`](crate::progress::Progress::cancel)
    /// before it finished (Ctrl-C in the command line); it returns no partial result.
    #[error(transparent)]
    Cancelled(#[from] crate::progress::Cancelled),
    /// A bug in the native core (a caught panic, a worker thread gone); the message says
    /// where. Never caused by input.
    #[error("internal error in the native core (please report): {0}")]
    Internal(String),
}

impl TaskError {
    /// A source error, with an out-of-range field reported as [`TaskError::InvalidParameter`]
    /// like every other field of the configuration.
    pub(crate) fn from_source(error: SourceError) -> Self {
        match error {
            SourceError::Invalid {
                field,
                value,
                allowed,
            } => TaskError::InvalidParameter {
                field,
                value,
                allowed,
            },
            other => TaskError::Source(other),
        }
    }

    /// Shorthand for [`TaskError::InvalidParameter`].
    pub(crate) fn invalid(
        field: impl Into<String>,
        value: impl ToString,
        allowed: impl Into<String>,
    ) -> Self {
        TaskError::InvalidParameter {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}
