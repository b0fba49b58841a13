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
}

impl SimDrives {
    pub fn activate(&mut self) {
        self.enabled = true;
    }

    pub fn deactivate(&mut self) {
        self.enabled = false;
        self.tau = Vector2::zeros();
    }

    /// Applies `command`, saturated at `effort` (N·m), if the drives are on.
    pub fn write(&mut self, command: &Command, effort: &[f64; 2]) {
        self.tau = if self.enabled {
            crate::model::saturate(command.applied(), effort)
        } else {
            Vector2::zeros()
        };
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
