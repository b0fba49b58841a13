//! The library's top-level error.

use thiserror::Error;

use crate::control::ControllerKind;
use crate::model::ModelError;
use crate::plant::PlantError;
use crate::record::RecordError;
use crate::reference::ReferenceError;
use crate::scenario::ScenarioError;

/// Anything that can stop a `testbed` command.
#[derive(Debug, Error)]
pub enum Error {
    /// Bad URDF.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// Bad reference recording.
    #[error(transparent)]
    Reference(#[from] ReferenceError),
    /// Bad scenario.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The plant diverged under a controller.
    #[error("{controller}: {error}; nothing was written")]
    Plant {
        /// The controller that was running.
        controller: &'static str,
        /// What happened.
        error: PlantError,
    },
    /// A recording could not be written, or a file to inspect is not one.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// An output file could not be written.
    #[error("{path}: cannot write: {error}")]
    Output {
        /// File path.
        path: String,
        /// The I/O error.
        error: std::io::Error,
    },
}

impl Error {
    /// True for bad input (exit code 2); false for failures of a run or of
    /// the output (exit code 1).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            Error::Model(_)
                | Error::Reference(_)
                | Error::Scenario(_)
                | Error::Usage(_)
                | Error::Record(RecordError::Decode { .. } | RecordError::Read { .. })
        )
    }
}

impl From<(ControllerKind, PlantError)> for Error {
    fn from((kind, error): (ControllerKind, PlantError)) -> Self {
        Error::Plant {
            controller: kind.name(),
            error,
        }
    }
}
