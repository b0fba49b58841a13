//! What a Python controller is given each period: the reference sample and
//! the measurement, as read-only objects with `(hip, knee)` tuples.

use pyo3::prelude::*;

use exo_testbed::plant::Measurement;
use exo_testbed::reference::RefSample;

type Pair = (f64, f64);

fn pair(v: &nalgebra::Vector2<f64>) -> Pair {
    (v[0], v[1])
}

/// The reference at this sample: angles (rad), velocities (rad/s) and
/// accelerations (rad/s²), each `(hip, knee)` in the model's joint
/// convention (docs/conventions.md).
#[pyclass(name = "Reference", module = "exo_testbed", frozen, get_all)]
#[derive(Clone)]
pub struct PyReference {
    /// θr, rad.
    pub theta: Pair,
    /// θ̇r, rad/s.
    pub theta_dot: Pair,
    /// θ̈r, rad/s².
    pub theta_ddot: Pair,
}

impl From<&RefSample> for PyReference {
    fn from(r: &RefSample) -> Self {
        Self {
            theta: pair(&r.theta),
            theta_dot: pair(&r.theta_dot),
            theta_ddot: pair(&r.theta_ddot),
        }
    }
}

#[pymethods]
impl PyReference {
    fn __repr__(&self) -> String {
        format!(
            "Reference(theta={:?}, theta_dot={:?}, theta_ddot={:?})",
            self.theta, self.theta_dot, self.theta_ddot
        )
    }
}

/// What the backend measured at this sample.
#[pyclass(name = "Measurement", module = "exo_testbed", frozen, get_all)]
#[derive(Clone)]
pub struct PyMeasurement {
    /// The backend's time of the sample, s.
    pub t: f64,
    /// Encoder angles, rad.
    pub theta: Pair,
    /// Joint velocities, rad/s, where the backend measures them (the
    /// simulated plants: the true velocity); `None` on a rig without them.
    pub theta_dot: Option<Pair>,
    /// Strap interaction torque τHR, N·m (NaN without strap sensors).
    pub tau_hr: Pair,
    /// The ground's normal force on the foot, N (0 without contact).
    pub foot_force: f64,
    /// Read in this period (a rig's lost sample repeats the last one with
    /// `fresh` false; `update` is then not called, `predict` is).
    pub fresh: bool,
}

impl From<&Measurement> for PyMeasurement {
    fn from(m: &Measurement) -> Self {
        Self {
            t: m.t,
            theta: pair(&m.theta),
            theta_dot: m.theta_dot.as_ref().map(pair),
            tau_hr: pair(&m.tau_hr),
            foot_force: m.foot_normal_force,
            fresh: m.fresh,
        }
    }
}

#[pymethods]
impl PyMeasurement {
    fn __repr__(&self) -> String {
        format!(
            "Measurement(t={}, theta={:?}, theta_dot={:?}, tau_hr={:?}, foot_force={}, fresh={})",
            self.t, self.theta, self.theta_dot, self.tau_hr, self.foot_force, self.fresh
        )
    }
}
