//! The drives of a simulated backend: what `activate`, `deactivate` and
//! `write` do to the torque a simulation applies.

use nalgebra::Vector2;

use super::{Command, Status};

/// Enabled between `activate` and `deactivate`; while enabled, the last
/// command's torque saturated at the effort limits is applied (held), else
/// none.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct SimDrives {
    enabled: bool,
    /// The applied torque `[hip, knee]`, N·m.
    pub tau: Vector2<f64>,
    /// The command's damping, N·m·s/rad ([`Command::damping`]).
    damping: Vector2<f64>,
    /// The effort limits, N·m.
    effort: [f64; 2],
}

impl SimDrives {
    pub fn activate(&mut self) {
        self.enabled = true;
    }

    pub fn deactivate(&mut self) {
        self.enabled = false;
        self.tau = Vector2::zeros();
        self.damping = Vector2::zeros();
    }

    /// Applies `command`, saturated at `effort` (N·m), if the drives are on.
    pub fn write(&mut self, command: &Command, effort: &[f64; 2]) {
        self.tau = if self.enabled {
            crate::model::saturate(command.applied(), effort)
        } else {
            Vector2::zeros()
        };
        self.damping = if self.enabled && command.enable {
            command
                .damping
                .map(|d| if d.is_finite() { d.max(0.0) } else { 0.0 })
        } else {
            Vector2::zeros()
        };
        self.effort = *effort;
    }

    /// The torque the drives ask of the drive train at joint velocity
    /// `qd` (rad/s), N·m: the command's less its damping D θ̇, as a drive's
    /// velocity loop applies it every physics step, within the effort
    /// limits (the command alone without damping).
    pub fn at(&self, qd: &Vector2<f64>) -> Vector2<f64> {
        if self.damping == Vector2::zeros() {
            return self.tau;
        }
        crate::model::saturate(self.tau - self.damping.component_mul(qd), &self.effort)
    }

    /// True between `activate` and `deactivate`.
    pub fn enabled(&self) -> bool {
        self.enabled
    }

    /// A healthy status with the drives' enable state.
    pub fn status(&self) -> Status {
        Status {
            drives_enabled: self.enabled,
            ..Status::default()
        }
    }
}
