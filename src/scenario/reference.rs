//! `[reference]` parts: how a recording's columns map onto the model and how it is fitted.

use serde::{Deserialize, Serialize};

/// Units of the angle columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Units {
    /// `.mot`: from the header's `inDegrees`; CSV: radians.
    #[default]
    Auto,
    /// Degrees.
    Deg,
    /// Radians.
    Rad,
}

/// Which columns to read and how to map them to the model's convention.
#[derive(Debug, Clone)]
pub struct ColumnMap {
    /// Hip column name (default `hip_flexion_r`).
    pub hip: String,
    /// Knee column name (default `knee_angle_r`).
    pub knee: String,
    /// Multiplies the hip column (+1: positive is flexion, as the model).
    pub hip_sign: f64,
    /// Multiplies the knee column (+1: negative is flexion, as OpenSim and
    /// the model; use -1 for data with knee flexion positive).
    pub knee_sign: f64,
    /// Units of the angle columns.
    pub units: Units,
}

impl Default for ColumnMap {
    fn default() -> Self {
        Self {
            hip: "hip_flexion_r".into(),
            knee: "knee_angle_r".into(),
            hip_sign: 1.0,
            knee_sign: 1.0,
            units: Units::Auto,
        }
    }
}

/// How to fit the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FitKind {
    /// Periodic if the last row closes the cycle (within 5 % of each joint's
    /// range of the first row), otherwise span.
    #[default]
    Auto,
    /// Fourier series over one cycle; the last row is the cycle's end.
    Periodic,
    /// Natural cubic spline over the recording's own time span.
    Span,
}
