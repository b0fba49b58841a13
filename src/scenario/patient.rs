//! `[patient]`: the strapped limb's own torques — passive hypertonia, the
//! stretch reflex (spasticity) and the patient's voluntary effort — graded
//! by the clinical scales (presets), each key overridable.
//!
//! Angles here are **flexion** angles: hip flexion and knee flexion
//! positive, rad, whatever the URDF's joint signs (the knee's joint angle
//! is negative in flexion; `plant::patient` converts). The numbers of the
//! presets and their sources: docs/patients.md.

use serde::{Deserialize, Serialize};

/// One muscle group's stretch reflex (Lance 1980: a velocity-dependent
/// increase of the tonic stretch reflex): while the group is stretched
/// faster than `velocity_threshold` and further than `angle_threshold`, its
/// excitation is `gain` × (stretch velocity − threshold), seen `delay` s
/// later, through a first-order activation of `activation_time` s. The
/// reflex torque ends once the stretch slows: the clinical "catch".
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Reflex {
    /// Torque per stretch velocity over the threshold, N·m·s/rad (0: no
    /// reflex).
    pub gain: f64,
    /// Stretch velocity below which there is no reflex, rad/s (≥ 0).
    pub velocity_threshold: f64,
    /// Flexion angle past which the group counts as stretched, rad: the
    /// extensors beyond it (flexing), the flexors short of it (extending).
    pub angle_threshold: f64,
    /// Reflex loop delay, s (0 ≤ delay ≤ 0.2).
    pub delay: f64,
    /// Time constant of the muscle's activation, s (> 0).
    pub activation_time: f64,
    /// Largest reflex torque, N·m (> 0).
    pub max_torque: f64,
}

/// One joint's tone: the passive visco-elasticity and each group's reflex.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct JointTone {
    /// Passive stiffness about `rest_angle`, N·m/rad (≥ 0).
    pub stiffness: f64,
    /// Passive viscous damping, N·m·s/rad (≥ 0).
    pub damping: f64,
    /// Flexion angle where the passive torque is zero, rad.
    pub rest_angle: f64,
    /// The flexors' reflex (stretched by extension).
    pub flexor: Reflex,
    /// The extensors' reflex (stretched by flexion).
    pub extensor: Reflex,
}

/// The patient's own torque along the exercise: `level` × a healthy
/// person's joint torques for the same motion (the limb's inverse
/// dynamics along the reference), `delay` s behind it, fading with
/// `fatigue_time`; from one gait cycle to the next the level moves as
/// u_{k+1} = f·u_k + g·e_k (`retention` f, `error_gain` g, e_k the cycle's
/// RMS tracking error): a person who slacks when the robot does the work
/// (Emken, Benitez & Reinkensmeyer 2007's form of motor adaptation).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Effort {
    /// Fraction of the healthy torque, −1 ≤ level ≤ 1: 0 passive, 1 a
    /// healthy person's, negative a patient who resists.
    pub level: f64,
    /// How far the patient's torque lags the motion, s (0 ≤ delay ≤ 1).
    pub delay: f64,
    /// Time constant of fatigue, s: the level decays as exp(−t / fatigue_time)
    /// over the exercise; 0 for none.
    pub fatigue_time: f64,
    /// Trial-to-trial standard deviation of `level` (the cohort draws it),
    /// ≥ 0.
    pub variability: f64,
    /// f: the share of the level a gait cycle keeps, 0 < f ≤ 1 (1, with
    /// `error_gain` 0: no slacking, the level as set).
    pub retention: f64,
    /// g: the level a cycle adds per rad of its RMS tracking error
    /// (|θr − θ| over both joints), 1/rad, 0 ≤ g ≤ 100.
    pub error_gain: f64,
    /// With muscles: the most voluntary excitation a muscle group can
    /// take, 0 ≤ capacity ≤ 1 (1: a healthy person's; an MRC grade sets
    /// it from [`MRC_CAPACITY`]). The torque model has no excitation: 1
    /// there.
    #[serde(default = "full_capacity")]
    pub capacity: f64,
}

/// A healthy person's capacity.
fn full_capacity() -> f64 {
    1.0
}

impl Effort {
    /// The level moves from cycle to cycle (`retention` below 1 or an
    /// `error_gain`).
    pub fn slacks(&self) -> bool {
        self.retention < 1.0 || self.error_gain > 0.0
    }

    /// The next cycle's level after one at `level` with RMS tracking error
    /// `error` (rad): f·u + g·e, between 0 and `self.level`, what the
    /// person can give (a person asked to stay passive, at 0, stays so).
    pub fn next_level(&self, level: f64, error: f64) -> f64 {
        let (lo, hi) = (self.level.min(0.0), self.level.max(0.0));
        (self.retention * level + self.error_gain * error).clamp(lo, hi)
    }
}

/// What gives the patient's passive and reflex torques: `model` in
/// `[patient]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LimbModel {
    /// Joint torques: [`JointTone`]'s stiffness, damping and reflexes.
    #[default]
    Torques,
    /// The leg's muscles (`crate::muscle`): their passive curves and a
    /// stretch reflex on each fibre's length and speed ([`MuscleTone`]).
    Muscles,
}

/// `[patient.muscles]`: the muscles' tone when `model = "muscles"`. Each
/// muscle's excitation is the tonic part plus its stretch reflex, seen
/// `delay` s later: e = tonic + reflex_gain · max(0, l̃ − λ*), λ* = λ −
/// μ·v, the threshold of Feldman's tonic stretch reflex (Levin & Feldman
/// 1994) falling with the fibre's lengthening speed v (optimal lengths
/// per second); l̃ the fibre length over its optimal length.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleTone {
    /// Excitation per optimal length past the threshold (0: no reflex).
    pub reflex_gain: f64,
    /// λ, the threshold fibre length at rest, optimal lengths.
    pub threshold: f64,
    /// μ, how far the threshold falls per optimal length per second of
    /// lengthening, s.
    pub velocity_sensitivity: f64,
    /// Excitation at any length (resting tone), in [0, 1].
    pub tonic: f64,
    /// Reflex loop delay, s (0 ≤ delay ≤ 0.2).
    pub delay: f64,
    /// Each muscle's maximal force over a healthy person's of the same
    /// size (0.001 ≤ x ≤ 2).
    pub strength: f64,
}

/// `[patient]`, resolved: the preset with the file's keys over it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "toml::Table")]
pub struct PatientSpec {
    /// The preset it started from ([`PRESETS`]).
    pub preset: String,
    /// The hip's tone.
    pub hip: JointTone,
    /// The knee's tone.
    pub knee: JointTone,
    /// The voluntary effort.
    pub effort: Effort,
    /// Torques or muscles.
    pub model: LimbModel,
    /// The muscles' tone (used when `model` is [`LimbModel::Muscles`]).
    pub muscles: MuscleTone,
    /// `[patient.spasm]`: a scripted torque burst, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spasm: Option<Spasm>,
}

/// `[patient.spasm]`: a spasm, a half-sine torque burst of the patient's
/// against the motion, at a time of the exercise.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Spasm {
    /// When it begins, s of exercise time (≥ 0).
    pub at: f64,
    /// How long it lasts, s (0 < x ≤ 5).
    pub duration: f64,
    /// Its peak `[hip, knee]`, flexion coordinates, N·m (|x| ≤ 200).
    pub torque: [f64; 2],
}

/// The presets' names, graded by the Modified Ashworth Scale (Bohannon &
/// Smith 1987): `healthy` (= MAS 0), `mas-1`, `mas-1+`, `mas-2`, `mas-3`.
pub const PRESETS: [&str; 5] = ["healthy", "mas-1", "mas-1+", "mas-2", "mas-3"];

/// The effort presets by a Medical Research Council-style strength grade,
/// for the torque model: the fraction of a healthy person's torque each
/// grade can give (0 … 5).
pub const MRC_EFFORT: [(&str, f64); 6] = [
    ("mrc-0", 0.0),
    ("mrc-1", 0.05),
    ("mrc-2", 0.3),
    ("mrc-3", 0.6),
    ("mrc-4", 0.85),
    ("mrc-5", 1.0),
];

/// The same grades for a limb of muscles: the most voluntary excitation a
/// muscle group can take (`effort.capacity`), the person trying as a
/// healthy one does (`effort.level` 1). MRC 3, full range against
/// gravity: holding the leg still at every angle of the gait takes
/// 0.35–0.39 of the drive from 45 to 95 kg (the hip's extensors, the leg
/// behind the body, the binding case), so MRC 3 is 0.45, and the drive
/// holds it there (`tests/it/effort_muscles.rs`); MRC 2 falls short of it,
/// MRC 4 lies between it and MRC 5, a healthy person's 1; MRC 0 is no
/// effort (level 0). The others are set here, not taken from a study: no
/// published mapping from grades to drive was found.
pub const MRC_CAPACITY: [(&str, f64); 6] = [
    ("mrc-0", 0.0),
    ("mrc-1", 0.05),
    ("mrc-2", 0.2),
    ("mrc-3", 0.45),
    ("mrc-4", 0.7),
    ("mrc-5", 1.0),
];

impl PatientSpec {
    /// The preset `name` ([`PRESETS`]; `mas-0` is `healthy`), passive
    /// (effort 0).
    pub fn preset(name: &str) -> Option<Self> {
        let grade = match name {
            "healthy" | "mas-0" => 0,
            "mas-1" => 1,
            "mas-1+" => 2,
            "mas-2" => 3,
            "mas-3" => 4,
            _ => return None,
        };
        Some(graded(name, grade))
    }

    /// The preset `name` over `old` (a scenario's `[patient]`, whose effort
    /// and spasm it keeps); `Err` names the presets when `name` is none.
    pub fn regraded(name: &str, old: Option<&PatientSpec>) -> Result<Self, String> {
        let mut p = Self::preset(name)
            .ok_or_else(|| format!("not a preset; one of {}", PRESETS.join(", ")))?;
        if let Some(old) = old {
            p.effort = old.effort;
            p.spasm = old.spasm;
        }
        Ok(p)
    }

    /// The flexion sign of joint `i`: +1 at the hip, −1 at the knee (the
    /// URDF's knee angle is negative in flexion).
    pub const FLEXION_SIGN: [f64; 2] = [1.0, -1.0];

    /// The tone of joint `i` (0 hip, 1 knee).
    pub fn joint(&self, i: usize) -> &JointTone {
        if i == 0 {
            &self.hip
        } else {
            &self.knee
        }
    }

    /// Checks every number; `Err((dotted key, message))`.
    pub fn check(&self) -> Result<(), (String, String)> {
        let bad = |k: &str, m: &str| Err((format!("patient.{k}"), m.to_string()));
        for (j, tone) in [("hip", &self.hip), ("knee", &self.knee)] {
            for (k, x) in [("stiffness", tone.stiffness), ("damping", tone.damping)] {
                if !(x.is_finite() && (0.0..=1000.0).contains(&x)) {
                    return bad(&format!("{j}.{k}"), "must be finite, 0 <= x <= 1000");
                }
            }
            if !(tone.rest_angle.is_finite() && tone.rest_angle.abs() <= 3.0) {
                return bad(&format!("{j}.rest_angle"), "must be finite, |x| <= 3 rad");
            }
            for (g, r) in [("flexor", &tone.flexor), ("extensor", &tone.extensor)] {
                let key = |k: &str| format!("{j}.{g}.{k}");
                let checks = [
                    ("gain", r.gain, 0.0, 1000.0),
                    ("velocity_threshold", r.velocity_threshold, 0.0, 100.0),
                    ("angle_threshold", r.angle_threshold, -3.0, 3.0),
                    ("delay", r.delay, 0.0, 0.2),
                    ("activation_time", r.activation_time, 1e-3, 1.0),
                    ("max_torque", r.max_torque, 1e-3, 1000.0),
                ];
                for (k, x, lo, hi) in checks {
                    if !(x.is_finite() && x >= lo && x <= hi) {
                        return bad(&key(k), &format!("must be finite, {lo} <= x <= {hi}"));
                    }
                }
            }
        }
        if let Some(s) = &self.spasm {
            if !(s.at.is_finite() && s.at >= 0.0) {
                return bad("spasm.at", "must be finite, >= 0 s");
            }
            if !(s.duration.is_finite() && s.duration > 0.0 && s.duration <= 5.0) {
                return bad("spasm.duration", "must be finite, 0 < x <= 5 s");
            }
            for (i, x) in s.torque.iter().enumerate() {
                if !(x.is_finite() && x.abs() <= 200.0) {
                    return bad(
                        &format!("spasm.torque[{i}]"),
                        "must be finite, |x| <= 200 N·m",
                    );
                }
            }
        }
        let m = &self.muscles;
        let checks = [
            ("muscles.reflex_gain", m.reflex_gain, 0.0, 1000.0),
            ("muscles.threshold", m.threshold, 0.2, 3.0),
            (
                "muscles.velocity_sensitivity",
                m.velocity_sensitivity,
                0.0,
                1.0,
            ),
            ("muscles.tonic", m.tonic, 0.0, 1.0),
            ("muscles.delay", m.delay, 0.0, 0.2),
            ("muscles.strength", m.strength, 1e-3, 2.0),
        ];
        for (k, x, lo, hi) in checks {
            if !(x.is_finite() && x >= lo && x <= hi) {
                return bad(k, &format!("must be finite, {lo} <= x <= {hi}"));
            }
        }
        let e = &self.effort;
        if self.model == LimbModel::Torques && e.capacity != 1.0 {
            return bad(
                "effort.capacity",
                "needs `patient.model = \"muscles\"` (the torque model has no excitation to cap): leave it at 1",
            );
        }
        let checks = [
            ("effort.capacity", e.capacity, 0.0, 1.0),
            ("effort.level", e.level, -1.0, 1.0),
            ("effort.delay", e.delay, 0.0, 1.0),
            ("effort.fatigue_time", e.fatigue_time, 0.0, 1e6),
            ("effort.variability", e.variability, 0.0, 1.0),
            ("effort.retention", e.retention, 1e-3, 1.0),
            ("effort.error_gain", e.error_gain, 0.0, 100.0),
        ];
        for (k, x, lo, hi) in checks {
            if !(x.is_finite() && x >= lo && x <= hi) {
                return bad(k, &format!("must be finite, {lo} <= x <= {hi}"));
            }
        }
        Ok(())
    }
}

/// Merges `over` into `base` key by key (tables recursively); a key that
/// `base` lacks is an error naming its dotted path under `at`.
fn merge(base: &mut toml::Table, over: toml::Table, at: &str) -> Result<(), String> {
    for (k, v) in over {
        let path = format!("{at}.{k}");
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o, &path)?,
            (Some(toml::Value::Table(_)), _) => return Err(format!("`{path}` must be a table")),
            (Some(slot), v) => {
                let number =
                    |x: &toml::Value| matches!(x, toml::Value::Float(_) | toml::Value::Integer(_));
                if number(slot) && !number(&v) {
                    return Err(format!("`{path}` must be a number"));
                }
                *slot = match v {
                    toml::Value::Integer(i) => toml::Value::Float(i as f64),
                    v => v,
                };
            }
            (None, _) => return Err(format!("unknown key `{path}`")),
        }
    }
    Ok(())
}

impl TryFrom<toml::Table> for PatientSpec {
    type Error = String;

    /// `preset` (default `healthy`; an MRC grade in `effort.level` is
    /// a name from [`MRC_EFFORT`]), then every other key over it.
    fn try_from(mut t: toml::Table) -> Result<Self, String> {
        let name = match t.remove("preset") {
            None => "healthy".to_string(),
            Some(toml::Value::String(s)) => s,
            Some(_) => return Err("`patient.preset` must be a string".into()),
        };
        let base = Self::preset(&name).ok_or_else(|| {
            format!(
                "`patient.preset` = \"{name}\" is not a preset: one of {}",
                PRESETS.join(", ")
            )
        })?;
        let muscles = t.get("model").and_then(|m| m.as_str()) == Some("muscles");
        if let Some(toml::Value::Table(e)) = t.get_mut("effort") {
            if let Some(toml::Value::String(g)) = e.get("level").cloned() {
                let grade =
                    |table: &[(&str, f64); 6]| table.iter().find(|(n, _)| *n == g).map(|(_, x)| *x);
                let Some(level) = grade(&MRC_EFFORT) else {
                    return Err(format!(
                        "`patient.effort.level` = \"{g}\": a number in [-1, 1] or one of {}",
                        MRC_EFFORT.map(|(n, _)| n).join(", ")
                    ));
                };
                if muscles {
                    // Muscles: the person tries fully; the grade caps what
                    // their muscles can give. A capacity of 1 is the default
                    // a scenario written back holds (`--set`); any other is
                    // the user's.
                    if e.get("capacity")
                        .is_some_and(|c| c.as_float() != Some(1.0) && c.as_integer() != Some(1))
                    {
                        return Err(format!(
                            "`patient.effort.capacity` with `level` = \"{g}\": the grade sets the capacity; give one or the other"
                        ));
                    }
                    let capacity = grade(&MRC_CAPACITY).unwrap_or(1.0);
                    // MRC 0 is no contraction: no effort at all.
                    let level = if capacity > 0.0 { 1.0 } else { 0.0 };
                    e.insert("level".into(), toml::Value::Float(level));
                    e.insert("capacity".into(), toml::Value::Float(capacity));
                } else {
                    e.insert("level".into(), toml::Value::Float(level));
                }
            }
        }
        if let Some(m) = t.get("model") {
            if !matches!(m.as_str(), Some("torques" | "muscles")) {
                return Err(format!(
                    "`patient.model` = {m}: one of \"torques\", \"muscles\""
                ));
            }
        }
        let spasm = t.remove("spasm");
        let mut table = toml::Table::try_from(&base).map_err(|e| e.to_string())?;
        table.remove("preset");
        merge(&mut table, t, "patient")?;
        table.insert("preset".into(), toml::Value::String(name));
        if let Some(s) = spasm {
            table.insert("spasm".into(), s);
        }
        let spec: Raw = table
            .try_into()
            .map_err(|e: toml::de::Error| format!("[patient]: {}", e.message()))?;
        let spec = PatientSpec {
            preset: spec.preset,
            hip: spec.hip,
            knee: spec.knee,
            effort: spec.effort,
            model: spec.model,
            muscles: spec.muscles,
            spasm: spec.spasm,
        };
        spec.check().map_err(|(k, m)| format!("`{k}` {m}"))?;
        Ok(spec)
    }
}

/// [`PatientSpec`]'s fields, deserialized plainly (no preset logic).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Raw {
    preset: String,
    hip: JointTone,
    knee: JointTone,
    effort: Effort,
    model: LimbModel,
    muscles: MuscleTone,
    #[serde(default)]
    spasm: Option<Spasm>,
}

// The presets' numbers, by Modified Ashworth grade. Each column's source
// and the range it is the middle of: docs/patients.md.

/// Per grade (healthy, MAS 1, 1+, 2, 3): knee passive stiffness, N·m/rad.
const KNEE_STIFFNESS: [f64; 5] = [3.0, 3.5, 4.0, 5.0, 7.0];
/// Knee passive damping, N·m·s/rad.
const KNEE_DAMPING: [f64; 5] = [0.3, 0.3, 0.32, 0.35, 0.4];
/// Knee extensor (quadriceps) reflex gain, N·m·s/rad.
const KNEE_EXTENSOR_GAIN: [f64; 5] = [0.0, 1.5, 2.0, 2.5, 2.5];
/// Knee extensor reflex velocity threshold, rad/s.
const KNEE_EXTENSOR_THRESHOLD: [f64; 5] = [2.0, 2.0, 1.5, 1.0, 0.3];
/// Knee flexor (hamstrings) reflex gain, N·m·s/rad (assumed: no source
/// found; it acts on the return swings of the pendulum test, not on its
/// first swing, which R2 measures).
const KNEE_FLEXOR_GAIN: [f64; 5] = [0.0, 0.5, 1.0, 2.0, 4.0];
/// Hip passive stiffness, N·m/rad.
const HIP_STIFFNESS: [f64; 5] = [3.0, 3.5, 4.0, 5.0, 7.0];
/// Hip passive damping, N·m·s/rad.
const HIP_DAMPING: [f64; 5] = [0.3, 0.3, 0.32, 0.35, 0.4];
/// Hip flexor and extensor reflex gain, N·m·s/rad.
const HIP_GAIN: [f64; 5] = [0.0, 1.5, 2.0, 2.5, 2.5];

/// Stretch reflex loop delay, s: Falisse et al. 2018's feedback delay.
const REFLEX_DELAY: f64 = 0.03;
/// Activation time constant, s: between Falisse et al.'s activation (15 ms)
/// and deactivation (60 ms).
const ACTIVATION_TIME: f64 = 0.04;
/// Largest reflex torque, N·m.
const MAX_REFLEX_TORQUE: f64 = 40.0;

/// Per grade: the muscles' reflex gain, excitation per optimal length
/// (assumed; with the threshold, set so that the pendulum's R2 falls
/// inside the grade's published range, docs/patients.md).
const MUSCLE_REFLEX_GAIN: [f64; 5] = [0.0, 3.0, 3.0, 4.0, 6.0];
/// Per grade: the stretch reflex's threshold fibre length λ at rest,
/// optimal lengths (assumed; healthy: past any length the leg reaches).
const MUSCLE_THRESHOLD: [f64; 5] = [3.0, 1.4, 1.35, 1.3, 1.25];
/// Per grade: resting excitation (assumed).
const MUSCLE_TONIC: [f64; 5] = [0.0, 0.0, 0.005, 0.01, 0.02];
/// The threshold's fall with lengthening speed μ, s (assumed).
const MUSCLE_VELOCITY_SENSITIVITY: f64 = 0.1;

/// The preset of `grade` (0 healthy … 4 MAS 3), named `name`, passive.
fn graded(name: &str, grade: usize) -> PatientSpec {
    let reflex = |gain: f64, velocity_threshold: f64, angle_threshold: f64| Reflex {
        gain,
        velocity_threshold,
        angle_threshold,
        delay: REFLEX_DELAY,
        activation_time: ACTIVATION_TIME,
        max_torque: MAX_REFLEX_TORQUE,
    };
    let g = grade;
    // Both groups stretched at any angle (thresholds ±3 rad).
    let tone = |stiffness: f64, damping: f64, flexor_gain: f64, extensor_gain: f64| JointTone {
        stiffness,
        damping,
        rest_angle: 0.0,
        flexor: reflex(flexor_gain, KNEE_EXTENSOR_THRESHOLD[g], 3.0),
        extensor: reflex(extensor_gain, KNEE_EXTENSOR_THRESHOLD[g], -3.0),
    };
    PatientSpec {
        preset: name.to_string(),
        hip: tone(HIP_STIFFNESS[g], HIP_DAMPING[g], HIP_GAIN[g], HIP_GAIN[g]),
        knee: tone(
            KNEE_STIFFNESS[g],
            KNEE_DAMPING[g],
            KNEE_FLEXOR_GAIN[g],
            KNEE_EXTENSOR_GAIN[g],
        ),
        effort: Effort {
            level: 0.0,
            delay: 0.1,
            fatigue_time: 0.0,
            variability: 0.0,
            retention: 1.0,
            error_gain: 0.0,
            capacity: 1.0,
        },
        model: LimbModel::Torques,
        muscles: MuscleTone {
            reflex_gain: MUSCLE_REFLEX_GAIN[g],
            threshold: MUSCLE_THRESHOLD[g],
            velocity_sensitivity: MUSCLE_VELOCITY_SENSITIVITY,
            tonic: MUSCLE_TONIC[g],
            delay: REFLEX_DELAY,
            strength: 1.0,
        },
        spasm: None,
    }
}
