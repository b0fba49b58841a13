//! A Python object as a [`Controller`]: `update(dt, reference,
//! measurement) -> (tau_hip, tau_knee)`, with optional `reset()`,
//! `predict(dt, reference)` and `applied(tau)`, mirroring the Rust trait.
//! The interpreter is attached only for those calls.

use nalgebra::Vector2;
use pyo3::prelude::*;

use exo_testbed::control::{Controller, ControllerInfo, Requirements};
use exo_testbed::plant::Measurement;
use exo_testbed::reference::RefSample;

use crate::types::{PyMeasurement, PyReference};

/// The object and what it has of the optional methods.
pub struct PyController {
    obj: Py<PyAny>,
    name: String,
    has_reset: bool,
    has_predict: bool,
    has_applied: bool,
    interaction: bool,
    /// The first failure: one line for the stop.
    failure: Option<String>,
    /// Its full traceback, for the caller.
    pub traceback: Option<String>,
    /// The last command it gave, N·m (held by `predict` when it has none).
    held: Vector2<f64>,
}

impl PyController {
    /// Wraps `obj`, which must have `update`; its name is its `name`
    /// attribute if it has one, else `python`.
    pub fn new(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        if !obj.hasattr("update")? {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "a controller needs update(dt, reference, measurement) -> (tau_hip, tau_knee)",
            ));
        }
        let name = match obj.getattr_opt("name")? {
            Some(n) => n.extract::<String>()?,
            None => "python".to_string(),
        };
        if exo_testbed::scenario::ControllerName::new(&name).is_none() {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "controller name {name:?}: 1 to 40 of a-z, 0-9 and -, starting with a letter"
            )));
        }
        let interaction = match obj.getattr_opt("requires_interaction_torque")? {
            Some(v) => v.is_truthy()?,
            None => false,
        };
        Ok(Self {
            name,
            has_reset: obj.hasattr("reset")?,
            has_predict: obj.hasattr("predict")?,
            has_applied: obj.hasattr("applied")?,
            interaction,
            obj: obj.clone().unbind(),
            failure: None,
            traceback: None,
            held: Vector2::zeros(),
        })
    }

    /// Records the first failure: `what` and the exception's line, and the
    /// traceback.
    fn fail(&mut self, py: Python<'_>, what: &str, err: Option<PyErr>) {
        if self.failure.is_some() {
            return;
        }
        match err {
            Some(e) => {
                self.failure = Some(format!(
                    "{what}: {}",
                    e.value(py)
                        .repr()
                        .map_or_else(|_| e.to_string(), |r| r.to_string())
                ));
                self.traceback = Some(format_traceback(py, &e));
            }
            None => self.failure = Some(what.to_string()),
        }
    }

    /// A return as two finite numbers, N·m.
    fn torque(
        &mut self,
        py: Python<'_>,
        method: &str,
        v: PyResult<Bound<'_, PyAny>>,
    ) -> Vector2<f64> {
        let v = match v {
            Ok(v) => v,
            Err(e) => {
                self.fail(py, &format!("{method} raised"), Some(e));
                return Vector2::zeros();
            }
        };
        match v.extract::<Vec<f64>>() {
            Ok(t) if t.len() == 2 && t.iter().all(|x| x.is_finite()) => {
                self.held = Vector2::new(t[0], t[1]);
                self.held
            }
            Ok(t) if t.len() == 2 => {
                self.fail(
                    py,
                    &format!("{method} returned a non-finite torque {t:?}"),
                    None,
                );
                Vector2::zeros()
            }
            _ => {
                let shown = v.repr().map_or_else(|_| "?".into(), |r| r.to_string());
                self.fail(
                    py,
                    &format!(
                        "{method} returned {shown}, not two numbers (tau_hip, tau_knee) in N·m"
                    ),
                    None,
                );
                Vector2::zeros()
            }
        }
    }
}

/// The traceback as Python prints it.
fn format_traceback(py: Python<'_>, e: &PyErr) -> String {
    let lines = py
        .import("traceback")
        .and_then(|tb| {
            tb.call_method1(
                "format_exception",
                (e.get_type(py), e.value(py), e.traceback(py)),
            )
        })
        .and_then(|l| l.extract::<Vec<String>>());
    match lines {
        Ok(l) => l.concat(),
        Err(_) => e.to_string(),
    }
}

impl Controller for PyController {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.held = Vector2::zeros();
        if self.has_reset && self.failure.is_none() {
            Python::attach(|py| {
                if let Err(e) = self.obj.bind(py).call_method0("reset") {
                    self.fail(py, "reset raised", Some(e));
                }
            });
        }
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        if self.failure.is_some() {
            return Vector2::zeros();
        }
        Python::attach(|py| {
            let args = (dt, PyReference::from(r), PyMeasurement::from(m));
            let v = self.obj.bind(py).call_method1("update", args);
            self.torque(py, "update", v)
        })
    }

    fn predict(&mut self, dt: f64, r: &RefSample) -> Vector2<f64> {
        if self.failure.is_some() {
            return Vector2::zeros();
        }
        if !self.has_predict {
            // No model of its own: the last command, for the one period.
            return self.held;
        }
        Python::attach(|py| {
            let v = self
                .obj
                .bind(py)
                .call_method1("predict", (dt, PyReference::from(r)));
            self.torque(py, "predict", v)
        })
    }

    fn applied(&mut self, tau: Vector2<f64>) {
        if self.has_applied && self.failure.is_none() {
            Python::attach(|py| {
                if let Err(e) = self
                    .obj
                    .bind(py)
                    .call_method1("applied", ((tau[0], tau[1]),))
                {
                    self.fail(py, "applied raised", Some(e));
                }
            });
        }
    }

    fn failure(&self) -> Option<String> {
        self.failure.clone()
    }

    fn requires(&self) -> Requirements {
        Requirements {
            interaction_torque: self.interaction,
        }
    }

    fn info(&self) -> ControllerInfo {
        ControllerInfo::named(&self.name)
    }
}
