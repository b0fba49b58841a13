//! `[reference]`: the gait recording, how its columns map onto the model and
//! how it is fitted.

use std::path::PathBuf;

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

/// `[reference]`
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceSpec {
    /// `.mot` or `.csv` file, relative to the scenario file; absent means
    /// the shipped `data/normal_gait.mot`.
    pub file: Option<PathBuf>,
    /// Hip column name.
    pub hip_column: String,
    /// Knee column name.
    pub knee_column: String,
    /// Multiplies the hip column to get the model's θ1 (+1 or −1).
    pub hip_sign: f64,
    /// Multiplies the knee column to get the model's θ2 (+1 or −1).
    pub knee_sign: f64,
    /// Angle units of the file.
    pub units: Units,
    /// Fit: auto, periodic or span.
    pub fit: FitKind,
    /// Fourier harmonics of the periodic fit.
    pub harmonics: usize,
    /// Gait period the cycle is rescaled to, s.
    pub period: f64,
    /// Number of cycles.
    pub cycles: u32,
    /// Stretches the reference's time axis (periodic and span fits): 2
    /// plays it at half speed and makes the run twice as long.
    pub time_scale: f64,
    /// Blends the first this-many seconds smoothly from rest at θr(0) into
    /// the trajectory (for a recording cut from the middle of a walk), s.
    pub lead_in: f64,
}

impl Default for ReferenceSpec {
    fn default() -> Self {
        let map = ColumnMap::default();
        Self {
            file: None,
            hip_column: map.hip,
            knee_column: map.knee,
            hip_sign: map.hip_sign,
            knee_sign: map.knee_sign,
            units: map.units,
            fit: FitKind::Auto,
            harmonics: 8,
            period: 10.0,
            cycles: 3,
            time_scale: 1.0,
            lead_in: 0.0,
        }
    }
}

impl ReferenceSpec {
    /// The column mapping for the recording reader.
    pub fn column_map(&self) -> ColumnMap {
        ColumnMap {
            hip: self.hip_column.clone(),
            knee: self.knee_column.clone(),
            hip_sign: self.hip_sign,
            knee_sign: self.knee_sign,
            units: self.units,
        }
    }
}
