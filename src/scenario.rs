//! Scenario specs: TOML files in `scenarios/`.
//!
//! Every key is optional; an omitted key takes the paper's simulation value
//! (Section "Simulation setup"), except the load, which defaults to none.
//! Unknown keys are errors, named with their file, line and dotted path.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::control::{ControllerKind, LadrcGains, PidGains, TscGains};
use crate::plant::{
    AnkleSpec, ContactSpec, Disturbances, Friction, HumanSpec, LoadCase, PairedSinusoid,
    SensorConfig,
};
use crate::reference::{
    ColumnMap, FitKind, GaitReference, Recording, ReferenceError, Units, EMBEDDED_MOT,
};
use crate::rig::RigSpec;
use crate::safety::SafetySpec;

/// The default scenario of `testbed run` with no arguments, embedded.
pub const EMBEDDED_DEFAULT: &str = include_str!("../scenarios/default.toml");

/// A scenario that cannot be used, with the file and the field.
#[derive(Debug, Error)]
#[error("{source_name}{}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default(), field.as_ref().map(|f| format!(": field `{f}`")).unwrap_or_default())]
pub struct ScenarioError {
    /// File path or `embedded:...`.
    pub source_name: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted path of the offending key, e.g. `tsc_ladrc.omega_o`.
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
            interaction: Disturbances::PAPER_INTERACTION,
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
    pub controllers: Vec<ControllerKind>,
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
    /// `[tsc_ladrc]`
    #[serde(default)]
    pub tsc_ladrc: LadrcGains,
    /// `[tsc]`
    #[serde(default)]
    pub tsc: TscGains,
    /// `[pid]`
    #[serde(default)]
    pub pid: PidGains,
    /// `[ankle]` (rapier plant)
    #[serde(default)]
    pub ankle: AnkleSpec,
    /// `[human]` (rapier plant); absent means no subject.
    #[serde(default)]
    pub human: Option<HumanSpec>,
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
    pub cohort: crate::study::CohortSpec,
    /// Directory that relative paths in the file are resolved against.
    #[serde(skip)]
    pub base_dir: Option<PathBuf>,
    /// Where the scenario came from.
    #[serde(skip)]
    pub source_name: String,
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

/// How far a subject's thigh or shank length may be from the exo's link,
/// as a fraction of the link, for the straps to hold it.
pub const STRAP_LENGTH_MISMATCH: f64 = 0.3;

/// The most polls `[rig] retries` may re-send in one period.
pub const MAX_RETRIES: u32 = 10;
/// The longest the host's watchdog may wait, s.
pub const MAX_HOST_WATCHDOG: f64 = 0.2;
/// The longest the rig's watchdog may be told to wait, s.
pub const MAX_RIG_WATCHDOG: f64 = 0.5;

fn default_controllers() -> Vec<ControllerKind> {
    vec![ControllerKind::TscLadrc, ControllerKind::Tsc]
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
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            source_name: source_name.clone(),
            line: None,
            field: None,
            message: format!("cannot read: {e}"),
        })?;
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
        let de = toml::Deserializer::new(text);
        let mut sc: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let line = inner
                .span()
                .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1);
            ScenarioError {
                source_name: source_name.to_string(),
                line,
                field: (path != ".").then_some(path),
                message: inner.message().trim().to_string(),
            }
        })?;
        if sc.name.is_empty() {
            sc.name = default_name.to_string();
        }
        sc.base_dir = base_dir;
        sc.source_name = source_name.to_string();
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

    /// Checks the scenario's durations against its fitted reference: the
    /// run (the reference's duration) must hold more than one control
    /// sample, and more than the settling window.
    pub fn check_run_length(&self, reference: &GaitReference) -> Result<(), ScenarioError> {
        let run = reference.duration();
        let what = if let Some(d) = self.time.duration {
            format!("time.duration = {d} s")
        } else if reference.is_periodic() {
            format!(
                "reference.period x reference.cycles = {} s x {}",
                self.reference.period, self.reference.cycles
            )
        } else {
            "the reference's own time span".to_string()
        };
        if self.time.sample_time >= run / 2.0 {
            return Err(self.field_err(
                "time.sample_time",
                format!(
                    "{} s leaves fewer than 2 control samples in the {run} s run ({what})",
                    self.time.sample_time
                ),
            ));
        }
        if self.reference.lead_in >= run {
            return Err(self.field_err(
                "reference.lead_in",
                format!(
                    "{} s is not shorter than the {run} s run ({what})",
                    self.reference.lead_in
                ),
            ));
        }
        if self.time.settle_window >= run {
            return Err(self.field_err(
                "time.settle_window",
                format!(
                    "{} s is not shorter than the {run} s run ({what}): no settled samples would remain",
                    self.time.settle_window
                ),
            ));
        }
        Ok(())
    }

    /// The reference file, resolved against the scenario's directory.
    pub fn reference_path(&self) -> Option<PathBuf> {
        self.reference.file.as_ref().map(|f| match &self.base_dir {
            Some(dir) if f.is_relative() => dir.join(f),
            _ => f.clone(),
        })
    }

    /// Reads the reference and fits it with the scenario's settings: the
    /// file `override_file` (the CLI's `--reference`), else `[reference]
    /// file`, else the shipped `data/normal_gait.mot`; ends it at `[time]
    /// duration` if set; then checks the
    /// scenario's durations against it ([`Scenario::check_run_length`]).
    pub fn load_reference(
        &self,
        override_file: Option<&Path>,
    ) -> Result<(Recording, GaitReference), crate::Error> {
        let (rec, fitted) = self.fit_reference(override_file)?;
        let fitted = match self.time.duration {
            Some(d) if d > fitted.duration() * (1.0 + 1e-9) => {
                return Err(self
                    .field_err(
                        "time.duration",
                        format!(
                            "{d} s is longer than the reference ({} s)",
                            fitted.duration()
                        ),
                    )
                    .into())
            }
            Some(d) => fitted.ended_at(d),
            None => fitted,
        };
        self.check_run_length(&fitted)?;
        Ok((rec, fitted))
    }

    fn fit_reference(
        &self,
        override_file: Option<&Path>,
    ) -> Result<(Recording, GaitReference), ReferenceError> {
        let map = self.reference.column_map();
        let path = override_file
            .map(Path::to_path_buf)
            .or_else(|| self.reference_path());
        let rec = match &path {
            Some(p) => Recording::from_file(p, &map)?,
            None => Recording::parse_mot(EMBEDDED_MOT, "embedded:data/normal_gait.mot", &map)?,
        };
        let r = &self.reference;
        let fitted = GaitReference::fit(&rec, r.fit, r.period, r.cycles, r.harmonics)?
            .stretched(r.time_scale)
            .with_lead_in(r.lead_in);
        Ok((rec, fitted))
    }

    fn field_err(&self, field: &str, message: String) -> ScenarioError {
        ScenarioError {
            source_name: self.source_name.clone(),
            line: None,
            field: Some(field.to_string()),
            message,
        }
    }

    /// Checks that the scenario's features exist on its plant: the analytic
    /// plant has no human limb, no contact and a locked ankle. Call after
    /// CLI overrides.
    pub fn check_plant(&self) -> Result<(), ScenarioError> {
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

    /// Checks what only the exo's model can tell: `[safety] rest` inside
    /// the URDF joint ranges, and a `[human]` subject whose thigh and shank
    /// (Winter's segment lengths from the height) are within
    /// [`STRAP_LENGTH_MISMATCH`] of the exo's links, so that the straps can
    /// hold them. Called before anything runs.
    pub fn check_against(&self, model: &crate::model::ExoModel) -> Result<(), ScenarioError> {
        let l = &model.limits;
        for (i, joint) in crate::safety::JOINTS.iter().enumerate() {
            let q = self.safety.rest[i];
            if !(q >= l.lower[i] && q <= l.upper[i]) {
                return Err(self.field_err(
                    &format!("safety.rest[{i}]"),
                    format!(
                        "the {joint} rest angle {q} rad is outside the URDF joint range [{:.4}, {:.4}] rad",
                        l.lower[i], l.upper[i]
                    ),
                ));
            }
        }
        if let Some(h) = &self.human {
            let links = [("thigh", model.params.l1), ("shank", model.params.l2)];
            for seg in crate::plant::winter_segments(h.mass_kg, h.height_m) {
                let Some((_, link)) = links.iter().find(|(n, _)| *n == seg.name) else {
                    continue;
                };
                let off = (seg.length - link) / link;
                if off.abs() > STRAP_LENGTH_MISMATCH {
                    return Err(self.field_err(
                        "human.height_m",
                        format!(
                            "a {} m subject's {} is {:.3} m, {:+.0} % of the exo's {:.3} m link (at most ±{:.0} %): the straps cannot hold it to the link",
                            h.height_m,
                            seg.name,
                            seg.length,
                            off * 100.0,
                            link,
                            STRAP_LENGTH_MISMATCH * 100.0
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// A finite number in [lo, hi], else an error naming the field, the
    /// range and its unit.
    fn within(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), ScenarioError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.field_err(
                field,
                format!("must be a finite number in [{lo}, {hi}] {unit}, got {v}"),
            ))
        }
    }

    /// The plausible ranges of numbers that parse and are finite but are
    /// absurd outside them (a 50 m person, 10⁸ retries per period); each
    /// also stands for the field's sign check in [`Scenario::validate`].
    fn check_plausible(&self) -> Result<(), ScenarioError> {
        let within =
            |f: &str, v: f64, lo: f64, hi: f64, unit: &str| self.within(f, v, lo, hi, unit);
        let pair_within = |f: &str, v: [f64; 2], lo: f64, hi: f64, unit: &str| {
            within(&format!("{f}[0]"), v[0], lo, hi, unit)?;
            within(&format!("{f}[1]"), v[1], lo, hi, unit)
        };
        let h = self.time.sample_time;
        within("time.sample_time", h, 1e-4, 0.1, "s")?;
        pair_within("plant.mass_scale", self.plant.mass_scale, 0.01, 10.0, "")?;
        pair_within(
            "plant.inertia_scale",
            self.plant.inertia_scale,
            0.01,
            10.0,
            "",
        )?;
        pair_within(
            "plant.friction.viscous",
            self.plant.friction.viscous,
            0.0,
            100.0,
            "N·m·s/rad",
        )?;
        pair_within(
            "plant.friction.coulomb",
            self.plant.friction.coulomb,
            0.0,
            60.0,
            "N·m",
        )?;
        pair_within("sensors.noise_std", self.sensors.noise_std, 0.0, 0.1, "rad")?;
        if self.sensors.counts_per_rev > 1 << 24 {
            return Err(self.field_err(
                "sensors.counts_per_rev",
                format!(
                    "must be 0 (continuous) or at most 2^24 counts, got {}",
                    self.sensors.counts_per_rev
                ),
            ));
        }
        within(
            "reference.time_scale",
            self.reference.time_scale,
            0.01,
            100.0,
            "",
        )?;
        within("reference.period", self.reference.period, 0.1, 600.0, "s")?;
        if self.reference.cycles > 1000 {
            return Err(self.field_err(
                "reference.cycles",
                format!("must be at most 1000, got {}", self.reference.cycles),
            ));
        }
        pair_within(
            "safety.rest",
            self.safety.rest,
            -std::f64::consts::PI,
            std::f64::consts::PI,
            "rad",
        )?;
        within(
            "safety.rest_tolerance",
            self.safety.rest_tolerance,
            1e-3,
            0.35,
            "rad",
        )?;
        within("safety.soft_start", self.safety.soft_start, 0.0, 60.0, "s")?;
        within("safety.soft_stop", self.safety.soft_stop, 0.0, 60.0, "s")?;
        within(
            "ankle.stiffness",
            self.ankle.stiffness,
            0.0,
            1000.0,
            "N·m/rad",
        )?;
        if let Some(hu) = &self.human {
            within("human.mass_kg", hu.mass_kg, 20.0, 200.0, "kg")?;
            within("human.height_m", hu.height_m, 1.0, 2.2, "m")?;
            within("human.strap_stiffness", hu.strap_stiffness, 1.0, 1e6, "N/m")?;
            within(
                "human.strap_rotational_stiffness",
                hu.strap_rotational_stiffness,
                0.01,
                1e4,
                "N·m/rad",
            )?;
            within("human.strap_damping", hu.strap_damping, 0.0, 1e4, "N·s/m")?;
            within(
                "human.strap_rotational_damping",
                hu.strap_rotational_damping,
                0.0,
                100.0,
                "N·m·s/rad",
            )?;
        }
        within("contact.friction", self.contact.friction, 0.0, 2.0, "")?;
        within(
            "contact.deck_stiffness",
            self.contact.deck_stiffness,
            0.0,
            1e7,
            "N/m",
        )?;
        within(
            "contact.deck_damping",
            self.contact.deck_damping,
            0.0,
            1e5,
            "N·s/m",
        )?;
        within(
            "contact.deck_mass",
            self.contact.deck_mass,
            0.01,
            1000.0,
            "kg",
        )?;
        let rig = &self.rig;
        if rig.retries > MAX_RETRIES {
            return Err(self.field_err(
                "rig.retries",
                format!(
                    "must be at most {MAX_RETRIES} re-sent polls per period, got {}",
                    rig.retries
                ),
            ));
        }
        for (field, n, max_s) in [
            (
                "rig.watchdog_periods",
                rig.watchdog_periods,
                MAX_HOST_WATCHDOG,
            ),
            (
                "rig.rig_watchdog_periods",
                rig.rig_watchdog_periods,
                MAX_RIG_WATCHDOG,
            ),
        ] {
            if n == 0 || n as f64 * h > max_s + 1e-12 {
                return Err(self.field_err(
                    field,
                    format!(
                        "must be at least 1 and at most {max_s} s of periods (at time.sample_time = {h} s: {}), got {n}",
                        (max_s / h + 1e-9).floor()
                    ),
                ));
            }
        }
        if let Some(c) = &rig.current {
            pair_within(
                "rig.current.torque_constant",
                c.torque_constant,
                1e-3,
                10.0,
                "N·m/A",
            )?;
            pair_within("rig.current.gear_ratio", c.gear_ratio, 0.1, 1000.0, "")?;
        }
        Ok(())
    }

    /// Checks values that parse but make no sense.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.field_err(field, format!("must be a finite number > 0, got {v}")))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(self.field_err(field, format!("must be a finite number >= 0, got {v}")))
            }
        };
        let pair =
            |field: &str, v: [f64; 2], check: &dyn Fn(&str, f64) -> Result<(), ScenarioError>| {
                check(&format!("{field}[0]"), v[0])?;
                check(&format!("{field}[1]"), v[1])
            };
        // Fields with a plausible range are checked there, sign included.
        self.check_plausible()?;
        if self.controllers.is_empty() {
            return Err(self.field_err("controllers", "must name at least one controller".into()));
        }
        non_negative("time.settle_window", self.time.settle_window)?;
        if let Some(d) = self.time.duration {
            positive("time.duration", d)?;
        }
        positive("plant.physics_dt", self.plant.physics_dt)?;
        let ratio = self.time.sample_time / self.plant.physics_dt;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(self.field_err(
                "plant.physics_dt",
                format!(
                    "must divide time.sample_time ({}) a whole number of times",
                    self.time.sample_time
                ),
            ));
        }
        non_negative("reference.lead_in", self.reference.lead_in)?;
        non_negative("safety.angle_margin", self.safety.angle_margin)?;
        non_negative("safety.velocity_margin", self.safety.velocity_margin)?;
        if self.reference.cycles == 0 {
            return Err(self.field_err("reference.cycles", "must be at least 1".into()));
        }
        if self.reference.harmonics == 0 {
            return Err(self.field_err("reference.harmonics", "must be at least 1".into()));
        }
        for (f, s) in [
            ("reference.hip_sign", self.reference.hip_sign),
            ("reference.knee_sign", self.reference.knee_sign),
        ] {
            if s != 1.0 && s != -1.0 {
                return Err(self.field_err(f, format!("must be 1 or -1, got {s}")));
            }
        }
        pair(
            "disturbance.interaction.amplitude",
            self.disturbance.interaction.amplitude,
            &|f, v| {
                if v.is_finite() {
                    Ok(())
                } else {
                    Err(self.field_err(f, "must be finite".into()))
                }
            },
        )?;
        non_negative(
            "disturbance.interaction.frequency_hz",
            self.disturbance.interaction.frequency_hz,
        )?;
        if self.plant.solver_iterations == 0 {
            return Err(self.field_err("plant.solver_iterations", "must be at least 1".into()));
        }
        if !self.ankle.rest_angle.is_finite() {
            return Err(self.field_err("ankle.rest_angle", "must be finite".into()));
        }
        if !self.contact.ground_height.is_finite() {
            return Err(self.field_err("contact.ground_height", "must be finite".into()));
        }
        if let Some(st) = &self.initial_state {
            for (f, v) in [
                ("initial_state.theta", st.theta),
                ("initial_state.theta_dot", st.theta_dot),
            ] {
                if !v.iter().all(|x| x.is_finite()) {
                    return Err(self.field_err(f, "must be finite".into()));
                }
            }
        }
        if let Err((field, message)) = self.cohort.check() {
            return Err(self.field_err(&field, message));
        }
        let rig = &self.rig;
        if !(rig.reply_timeout > 0.0 && rig.reply_timeout <= 0.8) {
            return Err(self.field_err(
                "rig.reply_timeout",
                format!(
                    "must be a fraction of the period in (0, 0.8], got {}",
                    rig.reply_timeout
                ),
            ));
        }
        if !(0..=99).contains(&rig.priority) {
            return Err(self.field_err(
                "rig.priority",
                format!(
                    "must be 0 (do not ask) or a SCHED_FIFO priority 1-99, got {}",
                    rig.priority
                ),
            ));
        }
        let l = &self.tsc_ladrc;
        pair("tsc_ladrc.omega_o", l.omega_o, &positive)?;
        pair("tsc_ladrc.omega_c", l.omega_c, &positive)?;
        pair("tsc_ladrc.b", l.b, &positive)?;
        pair("tsc_ladrc.b0", l.b0, &positive)?;
        for (name, g) in [("tsc", self.tsc.pid()), ("pid", self.pid)] {
            pair(&format!("{name}.kp"), g.kp, &non_negative)?;
            pair(&format!("{name}.ki"), g.ki, &non_negative)?;
            pair(&format!("{name}.kd"), g.kd, &non_negative)?;
            pair(
                &format!("{name}.integral_limit"),
                g.integral_limit,
                &non_negative,
            )?;
        }
        Ok(())
    }
}
