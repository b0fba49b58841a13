//! `[actuator.hip]`, `[actuator.knee]`: what drives each joint. Absent (or
//! `kind = "ideal"`): the controller's torque acts on the joint as it is,
//! today's ideal torque source. `kind = "motor"`: a DC motor (brushless,
//! commutated: the same equations) behind a gear, from a drive that takes
//! a torque, a current or a voltage.
//!
//! Presets are shipped files (`actuators/*.toml`): `motor = "NAME"` and
//! `gear = "NAME"` read their keys first; a key written here overrides.

use serde::{Deserialize, Serialize};

/// Which model drives the joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActuatorKind {
    /// An ideal torque source (the paper's simulation).
    #[default]
    Ideal,
    /// Motor, gear and drive.
    Motor,
}

/// What the drive's command means.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum DriveMode {
    /// A joint torque, through an ideal current loop: i = τ / (η N k_t),
    /// held at the current limit.
    #[default]
    Torque,
    /// The motor current, A: τ = η N k_t i.
    Current,
    /// The winding's voltage, V (PWM duty × supply): V = R i + L di/dt +
    /// k_e N θ̇, held at the supply.
    Voltage,
}

/// How the controller's output (a torque, N·m) becomes the drive's
/// command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandReading {
    /// Through the drive model: τ → i = τ / (η N k_t) → V = R i + k_e N θ̇.
    #[default]
    Converted,
    /// As it is: the controller's number is the drive's command (A or V),
    /// unscaled; the paper's PWM path read literally.
    Raw,
}

/// One joint's `[actuator.<joint>]`. Every motor number may come from the
/// `motor` preset and every gear number from the `gear` preset.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorSpec {
    /// ideal or motor.
    pub kind: ActuatorKind,
    /// A motor preset (`actuators/<name>.toml`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor: Option<String>,
    /// A gear preset (`actuators/<name>.toml`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gear: Option<String>,
    /// What the drive's command means.
    pub drive: DriveMode,
    /// How the controller's torque becomes that command.
    pub command: CommandReading,
    /// The controllers' nominal model includes this joint's reflected
    /// rotor inertia N² J_r on M̂'s diagonal (off: the paper's controllers
    /// know no drive train).
    pub in_controller_model: bool,
    /// Torque constant k_t, N·m/A (= the back-EMF constant k_e, V·s/rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub torque_constant: Option<f64>,
    /// Terminal resistance R, Ω.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub resistance: Option<f64>,
    /// Terminal inductance L, H.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub inductance: Option<f64>,
    /// Rotor inertia J_r, kg·m².
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rotor_inertia: Option<f64>,
    /// Gear ratio N (motor turns per joint turn).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gear_ratio: Option<f64>,
    /// Gear efficiency η, 0..1.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub efficiency: Option<f64>,
    /// The gear's Coulomb friction at the joint, N·m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gear_coulomb: Option<f64>,
    /// The gear's viscous friction at the joint, N·m·s/rad.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gear_viscous: Option<f64>,
    /// The drive's current limit, A.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_limit: Option<f64>,
    /// The drive's supply voltage, V.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub supply_voltage: Option<f64>,
}

/// `[actuator]`: both joints' actuators.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorsSpec {
    /// `[actuator.hip]`
    pub hip: ActuatorSpec,
    /// `[actuator.knee]`
    pub knee: ActuatorSpec,
}

/// A motor, gear and drive with every number known: what the plants and
/// the drive model take.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Motor {
    /// What the drive's command means.
    pub drive: DriveMode,
    /// How the controller's torque becomes it.
    pub command: CommandReading,
    /// M̂ includes N² J_r ([`ActuatorSpec::in_controller_model`]).
    pub in_controller_model: bool,
    /// k_t = k_e, N·m/A.
    pub torque_constant: f64,
    /// R, Ω.
    pub resistance: f64,
    /// L, H.
    pub inductance: f64,
    /// J_r, kg·m².
    pub rotor_inertia: f64,
    /// N.
    pub gear_ratio: f64,
    /// η.
    pub efficiency: f64,
    /// N·m at the joint.
    pub gear_coulomb: f64,
    /// N·m·s/rad at the joint.
    pub gear_viscous: f64,
    /// A.
    pub current_limit: f64,
    /// V.
    pub supply_voltage: f64,
}

/// The shipped presets, embedded: (name, TOML text).
pub const PRESETS: [(&str, &str); 5] = [
    (
        "ec90-flat-90w-24v",
        include_str!("../../actuators/ec90-flat-90w-24v.toml"),
    ),
    (
        "ec90-flat-260w-48v",
        include_str!("../../actuators/ec90-flat-260w-48v.toml"),
    ),
    (
        "harmonic-drive-50",
        include_str!("../../actuators/harmonic-drive-50.toml"),
    ),
    (
        "harmonic-drive-100",
        include_str!("../../actuators/harmonic-drive-100.toml"),
    ),
    (
        "planetary-91",
        include_str!("../../actuators/planetary-91.toml"),
    ),
];

impl Motor {
    /// The rotor's inertia reflected to the joint, N² J_r, kg·m².
    pub fn armature(&self) -> f64 {
        self.gear_ratio.powi(2) * self.rotor_inertia
    }
}

impl ActuatorSpec {
    /// The spec with the `motor` and `gear` presets' keys filled in where
    /// this spec has none; `Err((field, message))`.
    fn with_presets(&self) -> Result<ActuatorSpec, (String, String)> {
        let mut s = self.clone();
        for (field, name) in [("motor", &self.motor), ("gear", &self.gear)] {
            let Some(name) = name else { continue };
            let text = PRESETS
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, t)| *t)
                .ok_or_else(|| {
                    // A motor preset has a winding (a torque constant); a
                    // gear preset has a ratio and an efficiency only.
                    let is_motor = |t: &str| t.contains("torque_constant");
                    let names: Vec<&str> = PRESETS
                        .iter()
                        .filter(|(_, t)| is_motor(t) == (field == "motor"))
                        .map(|(n, _)| *n)
                        .collect();
                    (
                        field.to_string(),
                        format!("no {field} preset `{name}` (shipped: {})", names.join(", ")),
                    )
                })?;
            let p: ActuatorSpec = toml::from_str(text).map_err(|e| {
                (
                    field.to_string(),
                    format!("preset `{name}` does not parse: {e}"),
                )
            })?;
            let fill = |mine: &mut Option<f64>, theirs: Option<f64>| {
                if mine.is_none() {
                    *mine = theirs;
                }
            };
            fill(&mut s.torque_constant, p.torque_constant);
            fill(&mut s.resistance, p.resistance);
            fill(&mut s.inductance, p.inductance);
            fill(&mut s.rotor_inertia, p.rotor_inertia);
            fill(&mut s.gear_ratio, p.gear_ratio);
            fill(&mut s.efficiency, p.efficiency);
            fill(&mut s.gear_coulomb, p.gear_coulomb);
            fill(&mut s.gear_viscous, p.gear_viscous);
            fill(&mut s.current_limit, p.current_limit);
            fill(&mut s.supply_voltage, p.supply_voltage);
        }
        Ok(s)
    }

    /// The joint's motor, `None` for an ideal actuator; `Err((field,
    /// message))` naming the key that is missing or out of range (relative
    /// to `[actuator.<joint>]`).
    pub fn resolve(&self) -> Result<Option<Motor>, (String, String)> {
        if self.kind == ActuatorKind::Ideal {
            return Ok(None);
        }
        let s = self.with_presets()?;
        let need = |field: &str, v: Option<f64>, lo: f64, hi: f64, unit: &str| {
            let v = v.ok_or_else(|| {
                (
                    field.to_string(),
                    "is required for kind = \"motor\" (or a preset that sets it)".to_string(),
                )
            })?;
            if v.is_finite() && v >= lo && v <= hi {
                Ok(v)
            } else {
                Err((
                    field.to_string(),
                    format!("must be a finite number in [{lo}, {hi}] {unit}, got {v}"),
                ))
            }
        };
        Ok(Some(Motor {
            drive: s.drive,
            command: s.command,
            in_controller_model: s.in_controller_model,
            torque_constant: need("torque_constant", s.torque_constant, 1e-4, 10.0, "N·m/A")?,
            resistance: need("resistance", s.resistance, 1e-3, 100.0, "Ω")?,
            inductance: need("inductance", s.inductance.or(Some(0.0)), 0.0, 1.0, "H")?,
            rotor_inertia: need("rotor_inertia", s.rotor_inertia, 0.0, 1.0, "kg·m²")?,
            gear_ratio: need("gear_ratio", s.gear_ratio, 1.0, 1000.0, "")?,
            efficiency: need("efficiency", s.efficiency.or(Some(1.0)), 0.05, 1.0, "")?,
            gear_coulomb: need(
                "gear_coulomb",
                s.gear_coulomb.or(Some(0.0)),
                0.0,
                100.0,
                "N·m",
            )?,
            gear_viscous: need(
                "gear_viscous",
                s.gear_viscous.or(Some(0.0)),
                0.0,
                1000.0,
                "N·m·s/rad",
            )?,
            current_limit: need("current_limit", s.current_limit, 0.01, 1000.0, "A")?,
            supply_voltage: need("supply_voltage", s.supply_voltage, 0.1, 1000.0, "V")?,
        }))
    }
}

impl ActuatorsSpec {
    /// Both joints' motors (`None`: ideal); `Err((dotted field, message))`.
    pub fn resolve(&self) -> Result<[Option<Motor>; 2], (String, String)> {
        let one = |joint: &str, a: &ActuatorSpec| {
            a.resolve()
                .map_err(|(f, m)| (format!("actuator.{joint}.{f}"), m))
        };
        Ok([one("hip", &self.hip)?, one("knee", &self.knee)?])
    }

    /// True when neither joint has a motor.
    pub fn is_ideal(&self) -> bool {
        self.hip.kind == ActuatorKind::Ideal && self.knee.kind == ActuatorKind::Ideal
    }
}
