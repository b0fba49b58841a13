//! A Python object as a [`Controller`]: `update(dt, reference,
//! measurement) -> (tau_hip, tau_knee)`, with optional `reset()`,
//! `predict(dt, reference)` and `applied(tau)`, mirroring the Rust trait.
//! The interpreter is attached only for those calls.

use nalgebra::Vector2;
use pyo3::prelude::*;

use exo_testbed::control::{Controller, ControllerInfo, Registry, Requirements};
use exo_testbed::plant::Measurement;
use exo_testbed::reference::RefSample;
use exo_testbed::runtime::{OperatorStop, Signal};
use exo_testbed::scenario::ControllerName;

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
    /// Where the operator's signals go: a `KeyboardInterrupt` (SIGINT), or
    /// the deploy wrapper's `OperatorSignal` (SIGTERM, SIGHUP), raised in
    /// one of its calls is a stop the loop reads, not a failure.
    pub operator: OperatorStop,
}

/// The operator's signal an exception stands for, if it is one:
/// `KeyboardInterrupt` (Python's SIGINT), or an exception with an integer
/// `exo_testbed_signal` (the deploy wrapper's handlers for SIGTERM, SIGHUP).
pub fn operator_signal(py: Python<'_>, e: &PyErr) -> Option<Signal> {
    if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
        return Some(Signal::Int);
    }
    let n: i32 = e
        .value(py)
        .getattr("exo_testbed_signal")
        .ok()?
        .extract()
        .ok()?;
    match n {
        15 => Some(Signal::Term),
        1 => Some(Signal::Hup),
        2 => Some(Signal::Int),
        _ => None,
    }
}

/// `f`, with a Rust panic inside it caught (pyo3 resumes one that crossed
/// Python as a `PanicException`): `Err` with its message.
pub fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|p| {
        p.downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into())
    })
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
            operator: OperatorStop::new(),
        })
    }

    /// An exception of `what`: the operator's signal (raised to the loop,
    /// the command held), else the first failure, with its traceback.
    /// Whether it was the operator's.
    fn raised(&mut self, py: Python<'_>, what: &str, e: PyErr) -> bool {
        if let Some(signal) = operator_signal(py, &e) {
            self.operator.raise(signal);
            return true;
        }
        if self.failure.is_none() {
            let shown = e
                .value(py)
                .repr()
                .map_or_else(|_| e.to_string(), |r| r.to_string());
            self.failure = Some(format!("{what}: {shown}"));
            self.traceback = Some(format_traceback(py, &e));
        }
        false
    }

    /// A failure with no exception.
    fn fail(&mut self, what: String) {
        self.failure.get_or_insert(what);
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
                return if self.raised(py, &format!("{method} raised"), e) {
                    self.held
                } else {
                    Vector2::zeros()
                };
            }
        };
        match v.extract::<Vec<f64>>() {
            Ok(t) if t.len() == 2 && t.iter().all(|x| x.is_finite()) => {
                self.held = Vector2::new(t[0], t[1]);
                self.held
            }
            Ok(t) if t.len() == 2 => {
                self.fail(format!("{method} returned a non-finite torque {t:?}"));
                Vector2::zeros()
            }
            _ => {
                let shown = v.repr().map_or_else(|_| "?".into(), |r| r.to_string());
                self.fail(format!(
                    "{method} returned {shown}, not two numbers (tau_hip, tau_knee) in N·m"
                ));
                Vector2::zeros()
            }
        }
    }

    /// Calls `method` for a torque, a panic inside it a failure.
    fn command(
        &mut self,
        method: &str,
        args: impl for<'py> FnOnce(Python<'py>) -> Bound<'py, pyo3::types::PyTuple>,
    ) -> Vector2<f64> {
        let out = guarded(|| {
            Python::attach(|py| {
                let v = self.obj.bind(py).call_method1(method, args(py));
                self.torque(py, method, v)
            })
        });
        out.unwrap_or_else(|p| {
            self.fail(format!("{method} panicked: {p}"));
            Vector2::zeros()
        })
    }

    /// Calls `method` for its effect only.
    fn call(
        &mut self,
        method: &str,
        args: impl for<'py> FnOnce(Python<'py>) -> Bound<'py, pyo3::types::PyTuple>,
    ) {
        let r = guarded(|| {
            Python::attach(|py| {
                if let Err(e) = self.obj.bind(py).call_method1(method, args(py)) {
                    self.raised(py, &format!("{method} raised"), e);
                }
            })
        });
        if let Err(p) = r {
            self.fail(format!("{method} panicked: {p}"));
        }
    }
}

/// A `controller` argument: a registered name (`None` and the name), or a
/// Python object (wrapped, and the name it gives itself).
pub fn resolve(obj: &Bound<'_, PyAny>) -> PyResult<(Option<PyController>, ControllerName)> {
    match obj.extract::<String>() {
        Ok(n) => Ok((
            None,
            Registry::current()
                .lookup(&n)
                .map_err(pyo3::exceptions::PyValueError::new_err)?,
        )),
        Err(_) => {
            let c = PyController::new(obj)?;
            let name = ControllerName::new(&c.name)
                .ok_or_else(|| pyo3::exceptions::PyValueError::new_err("a controller name"))?;
            Ok((Some(c), name))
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

fn tuple<'py, const N: usize>(
    py: Python<'py>,
    items: [Bound<'py, PyAny>; N],
) -> Bound<'py, pyo3::types::PyTuple> {
    pyo3::types::PyTuple::new(py, items).expect("a tuple of objects")
}

impl Controller for PyController {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        // A new run: what failed in the last one is forgotten (the caller
        // took its traceback), and the object resets itself.
        self.held = Vector2::zeros();
        self.failure = None;
        self.traceback = None;
        if self.has_reset {
            self.call("reset", |py| tuple(py, []));
        }
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        if self.failure.is_some() {
            return Vector2::zeros();
        }
        let (r, m) = (PyReference::from(r), PyMeasurement::from(m));
        self.command("update", move |py| {
            let items = [
                dt.into_pyobject(py).expect("a float").into_any(),
                Bound::new(py, r).expect("a reference").into_any(),
                Bound::new(py, m).expect("a measurement").into_any(),
            ];
            tuple(py, items)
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
        let r = PyReference::from(r);
        self.command("predict", move |py| {
            let items = [
                dt.into_pyobject(py).expect("a float").into_any(),
                Bound::new(py, r).expect("a reference").into_any(),
            ];
            tuple(py, items)
        })
    }

    fn applied(&mut self, tau: Vector2<f64>) {
        if self.has_applied && self.failure.is_none() {
            self.call("applied", move |py| {
                let t = (tau[0], tau[1])
                    .into_pyobject(py)
                    .expect("a tuple")
                    .into_any();
                tuple(py, [t])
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

/// Runs `work` on a thread of its own, which never takes the interpreter,
/// while this thread (the caller's, the main one: only there does Python
/// run its signal handlers) wakes every [`SIGNAL_CHECK`] to run Python's
/// pending handlers and turns the operator's (`KeyboardInterrupt`, what
/// the wrapper's SIGTERM and SIGHUP handlers raise) into `operator`'s
/// requests, as a Python controller's own calls would; other exceptions of
/// a handler are dropped. A registered controller's loop then runs with
/// the interpreter free (no attach per tick on a SCHED_FIFO thread), and a
/// process's own signal handlers are left as they are.
pub(crate) fn watching_signals<T: Send>(
    py: Python<'_>,
    operator: &OperatorStop,
    work: impl FnOnce() -> T + Send,
) -> T {
    py.detach(|| {
        std::thread::scope(|s| {
            let loop_thread = std::thread::Builder::new()
                .name("exo-testbed loop".into())
                .spawn_scoped(s, work)
                .expect("a thread for the loop");
            while !loop_thread.is_finished() {
                let _ = guarded(|| {
                    Python::attach(|py| {
                        if let Err(e) = py.check_signals() {
                            if let Some(sig) = operator_signal(py, &e) {
                                operator.raise(sig);
                            }
                        }
                    })
                });
                std::thread::sleep(SIGNAL_CHECK);
            }
            match loop_thread.join() {
                Ok(t) => t,
                Err(panic) => std::panic::resume_unwind(panic),
            }
        })
    })
}

/// How often [`watching_signals`] runs Python's pending signal handlers.
const SIGNAL_CHECK: std::time::Duration = std::time::Duration::from_millis(10);
