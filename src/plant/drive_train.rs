//! The drive train between a drive's command and a joint: motor, gear and
//! drive ([`crate::scenario::Motor`]), one implementation for both plants.
//!
//! Per joint, with k_e = k_t (SI units), gear ratio N and efficiency η:
//! - winding: V = R i + L di/dt + k_e N θ̇ (voltage drive), or i commanded
//!   (current and torque drives, an ideal current loop);
//! - joint torque: τ = η N k_t i − f_gear(θ̇), f_gear = c tanh(θ̇ / 0.01) +
//!   b θ̇ (η applied in both directions of power flow: a simplification);
//! - reflected inertia N² J_r at the joint, added by the plants (rapier's
//!   per-DoF armature; the analytic plant's M diagonal).
//!
//! The current is integrated exactly over each physics step with V and θ̇
//! held (the solution of the linear ODE, i → i_ss + (i − i_ss) e^(−R h / L)),
//! so it is stable whatever L/R is against the step (L/R is 0.3-1.3 ms for
//! the shipped motors, the step 1 ms: forward Euler would ring or diverge),
//! and the torque applied over the step is the mean current's. A disabled
//! drive opens its bridge: no current, only the gear's friction.

use nalgebra::Vector2;

use crate::scenario::{CommandReading, DriveMode, Motor};

/// One joint's motor and its winding current.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorState {
    /// The motor, gear and drive.
    pub motor: Motor,
    /// Winding current, A.
    pub current: f64,
    /// Winding voltage over the last step, V: the applied one for a
    /// voltage drive; for current and torque drives the one the current
    /// loop must apply at steady current, R i + k_e N θ̇.
    pub voltage: f64,
    /// Electrical energy into the winding since the start, ∫ V i dt, J
    /// (negative while the motor regenerates).
    pub energy: f64,
}

impl MotorState {
    /// At rest, no current.
    pub fn new(motor: Motor) -> Self {
        Self {
            motor,
            current: 0.0,
            voltage: 0.0,
            energy: 0.0,
        }
    }

    /// Reflected rotor inertia N² J_r, kg·m².
    pub fn armature(&self) -> f64 {
        self.motor.armature()
    }

    /// The joint torque per ampere, η N k_t, N·m/A.
    pub fn torque_per_amp(&self) -> f64 {
        let m = &self.motor;
        m.efficiency * m.gear_ratio * m.torque_constant
    }

    /// The drive's command (A for a current drive, V for a voltage drive,
    /// N·m for a torque drive) for the controller's torque `tau` (N·m) at
    /// joint velocity `qd` (rad/s): through the drive model, or the number
    /// as it is ([`CommandReading::Raw`]).
    pub fn command_for(&self, tau: f64, qd: f64) -> f64 {
        let m = &self.motor;
        match (m.command, m.drive) {
            (CommandReading::Raw, _) | (_, DriveMode::Torque) => tau,
            (CommandReading::Converted, DriveMode::Current) => tau / self.torque_per_amp(),
            (CommandReading::Converted, DriveMode::Voltage) => {
                m.resistance * tau / self.torque_per_amp() + m.torque_constant * m.gear_ratio * qd
            }
        }
    }

    /// Steps the winding `h` s with the drive's `command` (see
    /// [`MotorState::command_for`]) at joint velocity `qd`, drives
    /// `enabled`; the mean joint torque over the step, N·m.
    pub fn step(&mut self, command: f64, qd: f64, enabled: bool, h: f64) -> f64 {
        let m = self.motor;
        let limit = m.current_limit;
        let mean = if !enabled {
            self.voltage = 0.0;
            self.current = 0.0;
            0.0
        } else {
            match m.drive {
                DriveMode::Torque | DriveMode::Current => {
                    let i = if m.drive == DriveMode::Torque {
                        command / self.torque_per_amp()
                    } else {
                        command
                    };
                    self.current = i.clamp(-limit, limit);
                    self.voltage =
                        m.resistance * self.current + m.torque_constant * m.gear_ratio * qd;
                    self.current
                }
                DriveMode::Voltage => {
                    let v = command.clamp(-m.supply_voltage, m.supply_voltage);
                    self.voltage = v;
                    let steady = (v - m.torque_constant * m.gear_ratio * qd) / m.resistance;
                    let i0 = self.current;
                    let (end, mean) = if m.inductance > 0.0 {
                        let tau_e = m.inductance / m.resistance;
                        let a = (-h / tau_e).exp();
                        (
                            steady + (i0 - steady) * a,
                            steady + (i0 - steady) * (1.0 - a) * tau_e / h,
                        )
                    } else {
                        (steady, steady)
                    };
                    // The drive holds the winding at its current limit.
                    self.current = end.clamp(-limit, limit);
                    mean.clamp(-limit, limit)
                }
            }
        };
        // V is held over the step: the step's energy is V times its mean
        // current.
        self.energy += self.voltage * mean * h;
        self.torque_per_amp() * mean - self.gear_friction(qd)
    }

    /// The gear's friction torque at joint velocity `qd`, N·m.
    pub fn gear_friction(&self, qd: f64) -> f64 {
        self.motor.gear_coulomb * (qd / 0.01).tanh() + self.motor.gear_viscous * qd
    }
}

/// Both joints' drive trains: `None` is an ideal torque source.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveTrain {
    /// `[hip, knee]`.
    pub joints: [Option<MotorState>; 2],
}

impl DriveTrain {
    /// From the scenario's resolved actuators.
    pub fn new(motors: [Option<Motor>; 2]) -> Self {
        Self {
            joints: motors.map(|m| m.map(MotorState::new)),
        }
    }

    /// True when both joints are ideal torque sources.
    pub fn is_ideal(&self) -> bool {
        self.joints.iter().all(Option::is_none)
    }

    /// Reflected inertia per joint, kg·m² (0 for an ideal joint).
    pub fn armature(&self) -> [f64; 2] {
        self.joints.map(|j| j.map_or(0.0, |m| m.armature()))
    }

    /// The joint torques over the next physics step of `h` s for the
    /// drives' torque command `tau` (N·m, already saturated at the effort
    /// limits; zero with the drives off) at joint velocities `qd`. An ideal
    /// joint returns its command.
    pub fn torque(
        &mut self,
        tau: Vector2<f64>,
        qd: Vector2<f64>,
        enabled: bool,
        h: f64,
    ) -> Vector2<f64> {
        Vector2::from_fn(|i, _| match &mut self.joints[i] {
            None => tau[i],
            Some(m) => {
                let command = m.command_for(tau[i], qd[i]);
                m.step(command, qd[i], enabled, h)
            }
        })
    }

    /// Electrical energy into each winding since the start, ∫ V i dt, J;
    /// `None` when both joints are ideal (0 for an ideal joint beside a
    /// motor).
    pub fn energy(&self) -> Option<[f64; 2]> {
        (!self.is_ideal()).then(|| self.joints.map(|j| j.map_or(0.0, |m| m.energy)))
    }
}
