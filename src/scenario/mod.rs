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
mod source;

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
    AnkleSpec, Attachment, ContactSpec, DisturbanceSpec, Friction, HumanSpec, InitialState,
    LoadCase, PairedSinusoid, PlantKind, PlantSpec, SensorConfig,
};
pub use reference::{ColumnMap, FitKind, ReferenceSpec, Units};
pub use rig::{CurrentSpec, RigSpec};
pub use safety::{SafetySpec, DEFAULT_TORQUE_RISE};
pub use source::SourceText;
use source::{header_line, key_line};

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
