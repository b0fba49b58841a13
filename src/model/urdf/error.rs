//! Why a URDF could not be turned into an exoskeleton model: the file,
//! and the element and field at fault.

use thiserror::Error;

/// Why a URDF could not be turned into an exoskeleton model.
#[derive(Debug, Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{source_name}: cannot read: {error}")]
    Io {
        /// File path.
        source_name: String,
        /// The I/O error.
        error: std::io::Error,
    },
    /// urdf-rs could not parse the XML.
    #[error("{source_name}: not a valid URDF: {message}")]
    Parse {
        /// File path or "embedded".
        source_name: String,
        /// Parser message, on one line.
        message: String,
    },
    /// The URDF parses but does not describe a usable exoskeleton.
    #[error("{source_name}: {what}: {message}")]
    Invalid {
        /// File path or "embedded".
        source_name: String,
        /// The element, e.g. `joint "knee"` or `link "thigh" <mass>`.
        what: String,
        /// What is wrong with it.
        message: String,
    },
}

/// `s` on one line: a parser's message, its whitespace runs as one space.
pub(super) fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}
