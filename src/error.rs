//! The library's top-level error.

use thiserror::Error;

use crate::model::ModelError;
use crate::plant::ActuatorError;
use crate::reference::ReferenceError;
use crate::scenario::ControllerName;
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
    /// The muscle data does not read.
    #[error(transparent)]
    Muscle(#[from] crate::muscle::MuscleDataError),
    /// A backend failed outside a run (validation's open-loop drives).
    #[error("{controller}: {error}")]
    Plant {
        /// What was driving it.
        controller: String,
        /// What happened.
        error: ActuatorError,
    },
    /// One or more runs stopped early (a safety stop, a divergence, a
    /// backend error); what they recorded up to the stop was written.
    #[error("{}", .0.iter().map(|(c, why)| format!("{c}: stopped: {why}")).collect::<Vec<_>>().join("; "))]
    Stopped(Vec<(String, String)>),
    /// A recording could not be written, or a file to inspect is not one.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The rig link's key was refused (absent, readable by others, not a
    /// key): `rig::key_file::KeyError`'s message, which names the file.
    #[error("{0}")]
    Key(String),
    /// The rig link could not be set up.
    #[error("{url}: {message}")]
    Rig {
        /// `udp://HOST:PORT`.
        url: String,
        /// What failed.
        message: String,
    },
    /// Refused before anything moved: the backend lacks what the
    /// controller needs, or the leg is not where the plan starts.
    #[error("refused: {0}")]
    Refused(String),
    /// Logs that cannot be identified from.
    #[error(transparent)]
    Identify(#[from] crate::identify::IdentifyError),
    /// A bad command-line value.
    #[error("{0}")]
    Usage(String),
    /// A tune that cannot start or resume.
    #[error(transparent)]
    Tune(#[from] TuneError),
    /// The operator stopped the command with a signal; what finished was
    /// written. Exit code 128 + the signal's number (130 for SIGINT, 143
    /// for SIGTERM, 129 for SIGHUP), as a shell reports a command the
    /// signal ended.
    #[error("{message}")]
    Operator {
        /// The signal's number.
        signal: i32,
        /// What stopped and what was kept.
        message: String,
    },
    /// After a stop the rig never reported its drives disabled (exit code
    /// 3): the operator must check the rig by hand.
    #[error("{0}")]
    DrivesNotConfirmedOff(String),
    /// Several outputs could not be written; each is named (the others
    /// were).
    #[error("{}", .0.iter().map(|e| e.to_string()).collect::<Vec<_>>().join("; "))]
    Outputs(Vec<Error>),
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
    /// The command's exit code: 2 for bad input ([`Error::is_input_error`]),
    /// 3 for drives not confirmed off, 128 + the signal for an operator's
    /// stop, 1 for any other failure of a run or of the output.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::DrivesNotConfirmedOff(_) => 3,
            Error::Operator { signal, .. } => (128 + signal).clamp(0, 255) as u8,
            e if e.is_input_error() => 2,
            _ => 1,
        }
    }

    /// True for bad input (exit code 2); false for failures of a run or of
    /// the output (exit code 1).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            Error::Model(_)
                | Error::Reference(_)
                | Error::Scenario(_)
                | Error::Usage(_)
                | Error::Refused(_)
                | Error::Key(_)
                | Error::Identify(_)
                | Error::Tune(_)
                | Error::Record(RecordError::Decode { .. } | RecordError::Read { .. })
        )
    }
}

impl From<(ControllerName, ActuatorError)> for Error {
    fn from((kind, error): (ControllerName, ActuatorError)) -> Self {
        Error::Plant {
            controller: kind.name().to_string(),
            error,
        }
    }
}

/// Why a recording could not be written or read.
#[derive(Debug, Error)]
pub enum RecordError {
    /// The file is not a (complete) rerun recording.
    #[error("{path}: not a readable rerun recording: {message}")]
    Decode {
        /// File path.
        path: String,
        /// What the decoder said.
        message: String,
    },
    /// The file could not be opened.
    #[error("{path}: cannot read: {error}")]
    Read {
        /// File path.
        path: String,
        /// The I/O error.
        error: std::io::Error,
    },
    /// Rerun could not create or write the recording.
    #[error("{path}: cannot write the recording: {message}")]
    Write {
        /// File path.
        path: String,
        /// What rerun said.
        message: String,
    },
}

/// Why a tune cannot start (all bad input: exit code 2, nothing written).
#[derive(Debug, Error)]
pub enum TuneError {
    /// A command-line value or a scenario value the tune refuses.
    #[error("{field}: {message}")]
    Input {
        /// The flag or scenario field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A `--resume` directory that cannot be resumed.
    #[error("{path}: {message}")]
    Resume {
        /// The checkpoint file.
        path: String,
        /// What is wrong.
        message: String,
    },
}
