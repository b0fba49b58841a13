//! Controllers: TSC-LADRC (the paper's), TSC (its baseline) and a plain PID,
//! and the [`Registry`] that names them (and a user's) for every command.
//!
//! A controller sees only the reference sample and the measurement that an
//! [`crate::plant::Actuator`] reports; never the plant's internals.
//!
//! Error convention (paper, after eq. 8): e = θr − θ.

mod aan;
mod aan_rbf;
mod gains;
mod leso;
mod pid;
mod registry;
mod tsc;
mod tsc_ladrc;
mod velocity;

use nalgebra::Vector2;
use serde::Serialize;

pub use aan::TscLadrcAan;
pub use aan_rbf::{AanRbfParams, TscAanRbf};
pub use gains::{
    AanGains, Discretisation, InteractionTerm, LadrcGains, PidGains, TscGains, VelocitySource,
};
pub use leso::Leso;
pub use pid::Pid;
pub use registry::{BuildContext, Registry, RegistryError};
pub use tsc::Tsc;
pub use tsc_ladrc::TscLadrc;
pub use velocity::EncoderVelocity;

pub use crate::model::saturate;
use crate::model::TwoLinkParams;
use crate::plant::Measurement;
use crate::reference::RefSample;

/// A joint-torque controller run at a fixed sample time.
pub trait Controller {
    /// Short name: its own, in its messages. A run reports the name it is
    /// registered under ([`Registry`]), in `summary.json` and in its info,
    /// whatever this says.
    fn name(&self) -> &str;
    /// Forgets all internal state (observer, integrators, last samples).
    fn reset(&mut self);
    /// One control update, `dt` s after the previous call of `update` or
    /// [`Controller::predict`] (the sample time normally; the time that
    /// really passed after a late sample or ticks the loop's clock dropped,
    /// any length, not always a whole number of periods; the sample time on
    /// the first call): returns the hip and knee torque commands in N·m,
    /// already saturated at the effort limits.
    fn update(&mut self, dt: f64, reference: &RefSample, measurement: &Measurement)
        -> Vector2<f64>;
    /// The torque that was really applied after this sample's update (the
    /// safety monitor may clip or zero it), N·m. Controllers with an
    /// observer or an integrator use it so that neither winds up on torque
    /// that never reached the joints. Default: ignored.
    fn applied(&mut self, tau: Vector2<f64>) {
        let _ = tau;
    }
    /// A period of `dt` s passed without a measurement (a rig's lost
    /// sample): returns the command for it from the controller's own
    /// prediction, what `update` would have given (TSC-LADRC's observer
    /// steps its model without the correction; the PIDs, with no model,
    /// carry the applied torque on along its last step), and the next
    /// velocity estimate spans both periods. Before any measurement: zero.
    fn predict(&mut self, dt: f64, reference: &RefSample) -> Vector2<f64>;
    /// Why it cannot go on, once it cannot (a Python controller's
    /// exception with its traceback, a return that is not two numbers):
    /// the loop asks after every `update` and `predict`, and a reason
    /// latches the monitor's `controller` fault (zero torque, drives off,
    /// the reason in the stop). Default: never.
    fn failure(&self) -> Option<String> {
        None
    }
    /// The interfaces it needs of a backend beyond the encoders; the loop
    /// refuses, before anything moves, a backend that lacks one. Default:
    /// none.
    fn requires(&self) -> Requirements {
        Requirements::default()
    }
    /// The current total-disturbance estimate (LESO z3, rad/s²), if the
    /// controller has one.
    fn disturbance_estimate(&self) -> Option<Vector2<f64>> {
        None
    }
    /// The observer bandwidth ωo `[hip, knee]` it runs with now, rad/s, if
    /// it adapts it (`tsc-ladrc-aan`): logged and plotted. Default: none.
    fn bandwidth(&self) -> Option<Vector2<f64>> {
        None
    }
    /// The parameters this controller runs with, for records (a
    /// recording's `info/controller`). Default: its name only.
    fn info(&self) -> ControllerInfo {
        ControllerInfo::named(self.name())
    }
}

/// What a controller needs a backend to measure, beyond the joint angles
/// ([`crate::plant::Interfaces`] is what a backend offers).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Requirements {
    /// The measured interaction torque τHR (strap force sensors).
    pub interaction_torque: bool,
}

/// A controller's parameters as the built controller holds them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ControllerInfo {
    /// The controller's name: [`Controller::name`] as it makes its info,
    /// and in a run's result the name it ran under (the registered one:
    /// `setup::run_controller` and deploy set it).
    pub controller: String,
    /// Sample time h, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sample_time: Option<f64>,
    /// Torque saturation `[hip, knee]`, N·m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub effort_limits: Option<[f64; 2]>,
    /// Its gains.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gains: Option<Gains>,
    /// The nominal two-link model of its model terms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nominal_model: Option<TwoLinkParams>,
}

impl ControllerInfo {
    /// A controller with no parameters to tell.
    pub fn named(controller: &str) -> Self {
        Self {
            controller: controller.to_string(),
            sample_time: None,
            effort_limits: None,
            gains: None,
            nominal_model: None,
        }
    }
}

/// A controller's gains as it reports them: a table of its own (numbers,
/// `[hip, knee]` pairs, words), so that a user's controller tells its
/// gains as the shipped ones do ([`gains_of`]).
pub type Gains = toml::Table;

/// `params` (a controller's parameters: a struct of numbers, pairs and
/// words, as its `[controller.NAME]` table reads) as its [`Gains`];
/// `None` for a value that is not a table.
pub fn gains_of<P: Serialize>(params: &P) -> Option<Gains> {
    toml::Table::try_from(params).ok()
}

/// A lost sample's command for a controller without a model to predict
/// with: the applied torque `last` carried on along its last step (from
/// `before`), `last` alone after one sample, zero before any.
pub(crate) fn carried_on(last: Option<Vector2<f64>>, before: Option<Vector2<f64>>) -> Vector2<f64> {
    match (last, before) {
        (Some(last), Some(before)) => last * 2.0 - before,
        (Some(last), None) => last,
        _ => Vector2::zeros(),
    }
}

/// Commands zero torque: the leg swings passively.
#[derive(Debug, Clone, Copy, Default)]
pub struct ZeroTorque;

impl Controller for ZeroTorque {
    fn name(&self) -> &str {
        "zero"
    }

    fn reset(&mut self) {}

    fn update(&mut self, _dt: f64, _r: &RefSample, _m: &Measurement) -> Vector2<f64> {
        Vector2::zeros()
    }

    fn predict(&mut self, _dt: f64, _r: &RefSample) -> Vector2<f64> {
        Vector2::zeros()
    }
}
