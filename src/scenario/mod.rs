//! Scenario specs: TOML files in `scenarios/`.
//!
//! A leaf: these modules depend on serde and on each other only; every
//! module that runs a scenario imports them (ARCHITECTURE.md).
//!
//! Every key is optional; an omitted key takes its default (every key, its
//! unit, default and range: docs/scenarios.md). The model, the
//! disturbances and the gains default to the paper's simulation (Section
//! "Simulation setup"), except the load, which defaults to none, and
//! `[safety]`, whose monitor is on with a 1 s soft start and stop (the
//! paper's simulation had neither; its scenarios turn them off). Unknown
//! keys are errors, named with their file, line and dotted path.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

mod actuator;
mod check;
pub use check::{MAX_RUN_SAMPLES, MAX_RUN_SECONDS};
mod cohort;
mod control;
mod patient;
mod plant;
mod reference;
mod rig;
mod safety;

pub use actuator::{
    ActuatorKind, ActuatorSpec, ActuatorsSpec, CommandReading, DriveMode, Motor, PRESETS,
};
pub use cohort::CohortSpec;
pub use control::{
    check_pair, check_range, BadParam, ControllerName, ControllerParams, Lower, NoParams, Tunable,
};
pub use patient::{
    Effort, JointTone, LimbModel, MuscleTone, PatientSpec, Reflex, Spasm, MRC_CAPACITY, MRC_EFFORT,
    PRESETS as PATIENT_PRESETS,
};
pub use plant::{
    AnkleSpec, Attachment, ContactSpec, Friction, HumanSpec, LoadCase, PairedSinusoid, SensorConfig,
};
pub use reference::{ColumnMap, FitKind, Units};
pub use rig::{CurrentSpec, RigSpec};
pub use safety::{SafetySpec, DEFAULT_TORQUE_RISE};

/// The model's driven joints, in `[hip, knee]` order: the names of every
/// pair in a scenario, a log and a report.
pub const JOINTS: [&str; 2] = ["hip", "knee"];

/// The default scenario of `testbed run` with no arguments, embedded.
pub const EMBEDDED_DEFAULT: &str = include_str!("../../scenarios/default.toml");

/// A scenario that cannot be used, with the file and the field.
#[derive(Debug, Error)]
#[error("{source_name}{}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default(), field.as_ref().map(|f| format!(": field `{f}`")).unwrap_or_default())]
pub struct ScenarioError {
    /// File path or `embedded:...`.
    pub source_name: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted path of the offending key, e.g. `controller.tsc-ladrc.omega_o`.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

/// Which plant backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum PlantKind {
    /// The two-link model of eq. (1)-(5), RK4.
    #[default]
    Analytic,
    /// The URDF in rapier multibody joints: passive ankle, limb, contact.
    Rapier,
}

impl PlantKind {
    /// Name as in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Analytic => "analytic",
            PlantKind::Rapier => "rapier",
        }
    }
}

/// `[time]`
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct TimeSpec {
    /// Controller sample time, s (paper: 0.01).
    pub sample_time: f64,
    /// max |e| "settled" ignores the first this-many seconds.
    pub settle_window: f64,
    /// The run ends this many seconds into the reference, s; absent: the
    /// whole reference (period × cycles × time_scale).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration: Option<f64>,
}

impl Default for TimeSpec {
    fn default() -> Self {
        Self {
            sample_time: 0.01,
            settle_window: 0.5,
            duration: None,
        }
    }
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

/// `[plant]`
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// Backend.
    pub kind: PlantKind,
    /// Physics step, s; must divide the sample time.
    pub physics_dt: f64,
    /// "Actual" masses = nominal × this, `[thigh, shank]` (paper: 1.2).
    pub mass_scale: [f64; 2],
    /// "Actual" inertias I1, I2 = nominal × this (paper: masses only, 1.0).
    pub inertia_scale: [f64; 2],
    /// Joint friction (paper: none).
    pub friction: Friction,
    /// Rapier solver iterations (substeps) per physics step (rapier plant
    /// only). 1 gives the same tracking figures as rapier's default 4 to
    /// within 2e-4 rad here, at under half the cost.
    pub solver_iterations: usize,
    /// Rotor inertia reflected to each joint `[hip, knee]` beyond any
    /// `[actuator]` drive train's, kg·m² (on M's diagonal; rapier's
    /// per-DoF armature). Paper: none.
    #[serde(skip_serializing_if = "is_zero_pair")]
    pub armature: [f64; 2],
}

fn is_zero_pair(a: &[f64; 2]) -> bool {
    *a == [0.0, 0.0]
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            kind: PlantKind::Analytic,
            physics_dt: 0.001,
            mass_scale: [1.2, 1.2],
            inertia_scale: [1.0, 1.0],
            friction: Friction::default(),
            solver_iterations: 1,
            armature: [0.0, 0.0],
        }
    }
}

/// `[disturbance]`
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// Load case: "none", "I", "II", "III".
    pub load: LoadCase,
    /// τHR (paper: amplitude [2, 2] N·m at 0.1 Hz).
    pub interaction: PairedSinusoid,
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        Self {
            load: LoadCase::None,
            interaction: PairedSinusoid::PAPER_INTERACTION,
        }
    }
}

/// `[initial_state]`: where the run starts.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InitialState {
    /// Hip and knee angles, rad.
    pub theta: [f64; 2],
    /// Hip and knee velocities, rad/s.
    #[serde(default)]
    pub theta_dot: [f64; 2],
}

/// `[model]`: the two-link model the controllers are built on.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// A parameter file in the paper's keys (`testbed identify`'s
    /// `identified.toml`, or any `validate --params` file), relative to
    /// the scenario; absent, the URDF's two-link lumping (with the subject
    /// when `[human] in_controller_model`).
    pub params: Option<PathBuf>,
}

impl ModelSpec {
    /// No file: the URDF's parameters.
    pub fn is_urdf(&self) -> bool {
        self.params.is_none()
    }
}

/// A whole scenario file.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name, as in `summary.json`; defaults to the file stem.
    #[serde(default)]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Controllers that `testbed run` runs when `--controller` is not given.
    #[serde(default = "default_controllers")]
    pub controllers: Vec<ControllerName>,
    /// `[time]`
    #[serde(default)]
    pub time: TimeSpec,
    /// `[reference]`
    #[serde(default)]
    pub reference: ReferenceSpec,
    /// `[plant]`
    #[serde(default)]
    pub plant: PlantSpec,
    /// `[disturbance]`
    #[serde(default)]
    pub disturbance: DisturbanceSpec,
    /// `[sensors]`
    #[serde(default)]
    pub sensors: SensorConfig,
    /// `[controller.NAME]`: each controller's parameter table, by its name,
    /// as the file gives it (raw TOML). A controller registry
    /// (`control::Registry::resolve`) checks each table against the
    /// controller's own parameter type and writes every registered
    /// controller's table in full, defaults filled in; before that, a
    /// controller without a table runs with its defaults.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub controller: BTreeMap<String, toml::Table>,
    /// `[ankle]` (rapier plant)
    #[serde(default)]
    pub ankle: AnkleSpec,
    /// `[human]` (rapier plant); absent means no subject.
    #[serde(default)]
    pub human: Option<HumanSpec>,
    /// `[patient]`: the limb's own torques (tone, reflexes, effort) in
    /// either plant; absent, a limb that adds none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub patient: Option<PatientSpec>,
    /// `[contact]` (rapier plant)
    #[serde(default)]
    pub contact: ContactSpec,
    /// `[initial_state]`; absent: at rest on the reference's first pose.
    #[serde(default)]
    pub initial_state: Option<InitialState>,
    /// `[safety]`: the safety monitor, soft start and stop.
    #[serde(default)]
    pub safety: SafetySpec,
    /// `[rig]`: the link to a rig (`testbed deploy`, `testbed
    /// rig-emulator`).
    #[serde(default)]
    pub rig: RigSpec,
    /// `[cohort]`: the virtual subjects and trials of `testbed study
    /// experiment`.
    #[serde(default)]
    pub cohort: CohortSpec,
    /// `[model]`: the controllers' nominal model; absent, the URDF's.
    #[serde(default, skip_serializing_if = "ModelSpec::is_urdf")]
    pub model: ModelSpec,
    /// `[actuator.hip]`, `[actuator.knee]`: the drive trains; absent, ideal
    /// torque sources.
    #[serde(default, skip_serializing_if = "ActuatorsSpec::is_ideal")]
    pub actuator: ActuatorsSpec,
    /// Directory that relative paths in the file are resolved against.
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
    /// Where the scenario came from.
    #[serde(skip)]
    pub source_name: String,
    /// The text it was read from, for the line of an error found later
    /// ([`Scenario::located_err`]).
    #[serde(skip)]
    pub source_text: SourceText,
}

/// The text a scenario was read from. It is carried for the lines of
/// errors only and is no part of what the scenario is: two scenarios with
/// the same settings are equal whatever their files' comments and layout.
#[derive(Clone, Default)]
pub struct SourceText(Option<std::sync::Arc<str>>);

impl SourceText {
    /// The text, if the scenario was read from one.
    pub fn get(&self) -> Option<&str> {
        self.0.as_deref()
    }
}

impl PartialEq for SourceText {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for SourceText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.get() {
            Some(text) => write!(f, "SourceText({} bytes)", text.len()),
            None => f.write_str("SourceText(unset)"),
        }
    }
}

/// The 1-based line of the dotted key `field` (`a.b[1]` → key `b` under
/// `[a]`) in TOML text, found by its last key name after its table header;
/// `None` when it cannot be told.
fn key_line(text: &str, field: &str) -> Option<usize> {
    let path = field.split('[').next()?;
    let (table, key) = path.rsplit_once('.').unwrap_or(("", path));
    let mut in_table = table.is_empty();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with('[') {
            in_table = l.trim_matches(|c| c == '[' || c == ']').trim() == table;
            continue;
        }
        let name = l.split('=').next().map(str::trim);
        if in_table && l.contains('=') && name == Some(key) {
            return Some(i + 1);
        }
    }
    None
}

/// The 1-based line of the table header `[field]` in TOML text.
fn header_line(text: &str, field: &str) -> Option<usize> {
    text.lines()
        .position(|l| {
            l.trim().trim_matches(|c| c == '[' || c == ']').trim() == field
                && l.trim().starts_with('[')
        })
        .map(|i| i + 1)
}

/// How far a subject's thigh or shank length may be from the exo's link,
/// as a fraction of the link, for the straps to hold it.
pub const STRAP_LENGTH_MISMATCH: f64 = 0.3;

/// The scenarios shipped in the repository's `scenarios/` directory, as a
/// missing `--scenario` path lists them.
pub const SHIPPED: &[&str] = &[
    "contact.toml",
    "default.toml",
    "ec90-flat-voltage.toml",
    "human-rigid.toml",
    "human-strap.toml",
    "identify-rapier.toml",
    "identify-subject.toml",
    "paper-experiment.toml",
    "paper-sim-load-I.toml",
    "paper-sim-load-II.toml",
    "paper-sim-load-III.toml",
    "rapier-bare.toml",
    "rig-loopback.toml",
    "study-experiment.toml",
    "study-patients.toml",
    "study-slacking.toml",
];

/// The most polls `[rig] retries` may re-send in one period.
pub const MAX_RETRIES: u32 = 10;
/// The longest the host's watchdog may wait, s.
pub const MAX_HOST_WATCHDOG: f64 = 0.2;
/// The longest the rig's watchdog may be told to wait, s.
pub const MAX_RIG_WATCHDOG: f64 = 0.5;

fn default_controllers() -> Vec<ControllerName> {
    vec![ControllerName::TSC_LADRC, ControllerName::TSC]
}

impl Scenario {
    /// The embedded default scenario (`scenarios/default.toml`).
    pub fn embedded_default() -> Result<Self, ScenarioError> {
        Self::from_toml(
            EMBEDDED_DEFAULT,
            "embedded:scenarios/default.toml",
            None,
            "default",
        )
    }

    /// Reads and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let source_name = path.display().to_string();
        let err = |message: String| ScenarioError {
            source_name: source_name.clone(),
            line: None,
            field: None,
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| {
            err(if e.kind() == std::io::ErrorKind::NotFound {
                format!(
                    "no such file. The shipped scenarios are in the repository's scenarios/ directory ({}); without --scenario the embedded default (scenarios/default.toml) runs",
                    SHIPPED.join(", ")
                )
            } else {
                format!("cannot read: {e}")
            })
        })?;
        if text.trim_start().starts_with('<') {
            return Err(err(
                "is XML (a URDF?), not a scenario TOML: give a URDF with --urdf".into(),
            ));
        }
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::from_toml(
            &text,
            &source_name,
            path.parent().map(Path::to_path_buf),
            &stem,
        )
    }

    /// Parses and validates TOML text.
    pub fn from_toml(
        text: &str,
        source_name: &str,
        base_dir: Option<PathBuf>,
        default_name: &str,
    ) -> Result<Self, ScenarioError> {
        // A syntax error is found when the text is parsed, a wrong field
        // when it is read into the scenario: both name their line.
        let error = |path: String, inner: toml::de::Error| {
            let line = inner
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            // The gains' sections before they moved under `controller.`.
            let moved = match path.as_str() {
                "tsc_ladrc" => Some("tsc-ladrc"),
                "tsc" | "pid" => Some(path.as_str()),
                _ => None,
            }
            .map(|name| format!("; the controllers' parameters are `[controller.NAME]` tables: write `[controller.{name}]`"))
            .unwrap_or_default();
            ScenarioError {
                source_name: source_name.to_string(),
                line,
                message: format!("{}{moved}", inner.message().trim()),
                field: (path != ".").then_some(path),
            }
        };
        let de = toml::Deserializer::parse(text).map_err(|e| error(".".into(), e))?;
        let mut sc: Scenario = serde_path_to_error::deserialize(de)
            .map_err(|e| error(e.path().to_string(), e.into_inner()))?;
        if sc.name.is_empty() {
            sc.name = default_name.to_string();
        }
        sc.base_dir = base_dir;
        sc.source_name = source_name.to_string();
        sc.source_text = SourceText(Some(text.into()));
        sc.check_array_lengths(text)?;
        sc.validate()?;
        Ok(sc)
    }

    /// Every array in the file has the length the scenario holds at that
    /// key. serde reads a fixed-size `[hip, knee]` pair from the first two
    /// entries of a TOML array and drops the rest silently, so a file's
    /// `omega_o = [60, 60, 60]` is compared with the parsed scenario
    /// written back as TOML, key by key.
    fn check_array_lengths(&self, text: &str) -> Result<(), ScenarioError> {
        fn walk(
            file: &toml::Value,
            parsed: &toml::Value,
            path: &str,
        ) -> Option<(String, usize, usize)> {
            match (file, parsed) {
                (toml::Value::Table(f), toml::Value::Table(p)) => f.iter().find_map(|(k, v)| {
                    let sub = if path.is_empty() {
                        k.clone()
                    } else {
                        format!("{path}.{k}")
                    };
                    p.get(k).and_then(|pv| walk(v, pv, &sub))
                }),
                (toml::Value::Array(f), toml::Value::Array(p)) => {
                    if f.len() != p.len() {
                        return Some((path.to_string(), f.len(), p.len()));
                    }
                    f.iter()
                        .zip(p)
                        .enumerate()
                        .find_map(|(i, (a, b))| walk(a, b, &format!("{path}[{i}]")))
                }
                _ => None,
            }
        }
        // Both parse: the text just did, and a scenario always serializes.
        let (Ok(file), Ok(parsed)) = (text.parse::<toml::Table>(), toml::Value::try_from(self))
        else {
            return Ok(());
        };
        match walk(&toml::Value::Table(file), &parsed, "") {
            Some((field, found, expected)) => Err(ScenarioError {
                source_name: self.source_name.clone(),
                line: key_line(text, &field),
                field: Some(field),
                message: format!(
                    "has {found} values, expected {expected}{}",
                    if expected == 2 { " ([hip, knee])" } else { "" }
                ),
            }),
            None => Ok(()),
        }
    }

    /// The parameters of `[controller.NAME]` read as `P`: a key the table
    /// omits takes `P`'s default, and no table at all is `P::default()`.
    /// The table is not range-checked here (the registry's `resolve` does
    /// that for every controller it knows).
    pub fn params<P: ControllerParams>(&self, name: &ControllerName) -> Result<P, ScenarioError> {
        let Some(table) = self.controller.get(name.name()) else {
            return Ok(P::default());
        };
        toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| {
                self.field_err(
                    &format!("controller.{name}"),
                    e.message().trim().to_string(),
                )
            })
    }

    /// Writes `params` as the table `[controller.NAME]`, in full.
    pub fn set_params<P: ControllerParams>(&mut self, name: &ControllerName, params: &P) {
        // A controller's parameters are plain data: serialising them as a
        // TOML table cannot fail unless the type is not a struct.
        if let Ok(toml::Value::Table(t)) = toml::Value::try_from(params) {
            self.controller.insert(name.name().to_string(), t);
        }
    }

    /// Changes `[controller.NAME]` through `P`: reads it ([`Scenario::params`]),
    /// lets `change` edit it and writes it back in full.
    pub fn update_params<P: ControllerParams>(
        &mut self,
        name: &ControllerName,
        change: impl FnOnce(&mut P),
    ) -> Result<(), ScenarioError> {
        let mut p = self.params::<P>(name)?;
        change(&mut p);
        self.set_params(name, &p);
        Ok(())
    }

    /// The reference file, resolved against the scenario's directory.
    pub fn reference_path(&self) -> Option<PathBuf> {
        self.reference.file.as_ref().map(|f| match &self.base_dir {
            Some(dir) if f.is_relative() => dir.join(f),
            _ => f.clone(),
        })
    }

    /// `[rig] key_file`, resolved against the scenario's directory.
    pub fn rig_key_path(&self) -> Option<PathBuf> {
        self.rig.key_file.as_ref().map(|f| match &self.base_dir {
            Some(dir) if f.is_relative() => dir.join(f),
            _ => f.clone(),
        })
    }

    /// `[model] params`, resolved against the scenario's directory.
    pub fn model_params_path(&self) -> Option<PathBuf> {
        self.model.params.as_ref().map(|f| match &self.base_dir {
            Some(dir) if f.is_relative() => dir.join(f),
            _ => f.clone(),
        })
    }

    /// An error naming this scenario's file and the dotted `field`.
    pub fn field_err(&self, field: &str, message: String) -> ScenarioError {
        ScenarioError {
            source_name: self.source_name.clone(),
            line: None,
            field: Some(field.to_string()),
            message,
        }
    }

    /// [`Scenario::field_err`] with the line of `field` in the text the
    /// scenario was read from, where it is there.
    pub fn located_err(&self, field: &str, message: String) -> ScenarioError {
        ScenarioError {
            line: self
                .source_text
                .get()
                .and_then(|t| key_line(t, field).or_else(|| header_line(t, field))),
            ..self.field_err(field, message)
        }
    }

    /// Checks that the scenario's features exist on its plant: the analytic
    /// plant has no human limb, no contact and a locked ankle. Call after
    /// CLI overrides.
    pub fn check_plant(&self) -> Result<(), ScenarioError> {
        let limb = self.plant.kind == PlantKind::Rapier && self.human.is_some();
        if let (Some(p), false) = (&self.patient, limb) {
            for (key, x) in [
                ("patient.effort.level", p.effort.level),
                ("patient.effort.variability", p.effort.variability),
            ] {
                if x != 0.0 {
                    return Err(self.field_err(key, "the patient's effort moves their own limb, which this plant does not have: it needs [human] on the rapier plant (tone, reflexes and a spasm need neither)".into()));
                }
            }
        }
        if self.plant.kind == PlantKind::Analytic {
            if self.human.is_some() {
                return Err(self.field_err("human", "needs the rapier plant (the analytic plant has no limb); use --plant rapier or remove [human]".into()));
            }
            if self.contact.enabled {
                return Err(self.field_err(
                    "contact.enabled",
                    "needs the rapier plant (the analytic plant has no ground); use --plant rapier"
                        .into(),
                ));
            }
        }
        Ok(())
    }
}
