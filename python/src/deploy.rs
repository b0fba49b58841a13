//! `exo_testbed.deploy`: a controller (a registered name or a Python
//! object) drives a rig over UDP through `testbed deploy`'s own path: the
//! same checks, real-time loop, safety monitor, stops and outputs. The
//! interpreter is released while the loop runs and attached only for a
//! Python controller's calls: a registered (Rust) controller's loop runs
//! on a thread of its own and never takes it, the caller's thread running
//! Python's signal handlers beside it.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use exo_testbed::control::Controller;
use exo_testbed::deploy::{DeployController, Deployment, Pacing};
use exo_testbed::output::OutDir;
use exo_testbed::record::{record_every, RunRecording};
use exo_testbed::runtime::OperatorStop;
use exo_testbed::summary::write_deploy;

use crate::{py_err, PyScenario};

/// Drives the rig at `rig` (`udp://HOST:PORT`) with `controller` on
/// `scenario`, writing `testbed deploy`'s files into `out`; the key from
/// `key_file` (else `[rig] key_file`), or none with `insecure_no_key` on
/// loopback only. The operator's stops are Python's signals: SIGINT (its
/// `KeyboardInterrupt`; twice: at once) and what the Python wrapper's
/// handlers raise for SIGTERM and SIGHUP, seen at the loop's next tick as
/// `testbed deploy` sees them; the process's own signal handling is left
/// as it was. Returns `run()`'s dict with `rig` (the JSON text of
/// `summary.json`'s `rig`: timing, link, real time, drives off) and
/// `written` (the files).
#[pyfunction]
#[pyo3(signature = (scenario, controller, rig, out, key_file=None, insecure_no_key=false, urdf=None))]
#[expect(
    clippy::too_many_arguments,
    reason = "each argument is one of the Python function's keyword arguments"
)]
pub fn deploy<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    controller: &Bound<'py, PyAny>,
    rig: &str,
    out: PathBuf,
    key_file: Option<PathBuf>,
    insecure_no_key: bool,
    urdf: Option<PathBuf>,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    let sc = &scenario.sc;
    let model = crate::model_of(urdf)?;
    let addr = exo_testbed::deploy::parse_rig_url(rig).map_err(py_err)?;
    exo_testbed::deploy::check_deployable(sc, &model).map_err(py_err)?;
    let (key, _) = exo_testbed::rig::key_file::choose_key(
        key_file.as_deref(),
        sc.rig_key_path().as_deref(),
        insecure_no_key,
        addr,
    )
    .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let (_, reference) = sc.load_reference(None).map_err(py_err)?;
    let (mut py_ctrl, name) = crate::controller::resolve(controller)?;
    let dir = OutDir::create(out).map_err(py_err)?;
    dir.probe().map_err(py_err)?;
    let log = dir.file(&format!("run-{name}.csv"));
    let rrd = dir.file(&format!("run-{name}.rrd"));
    let every = record_every(sc.time.sample_time, 100.0).map_err(PyValueError::new_err)?;
    let operator = OperatorStop::new();
    if let Some(c) = py_ctrl.as_mut() {
        c.operator = operator.clone();
    }
    // A registered controller: its loop on a thread of its own, the
    // operator's signals seen by this one (`watching_signals`). A Python
    // controller's calls check them, on the loop's thread (this one).
    let d = Deployment {
        scenario: sc,
        model: &model,
        reference: &reference,
        addr,
        pose_every: every,
    };
    let report = match py_ctrl.as_mut() {
        None => crate::controller::watching_signals(py, &operator, || {
            let pacing = Pacing::real_time(operator.clone(), Some(log), key);
            exo_testbed::deploy::deploy(&d, DeployController::Named(name.clone()), pacing)
        }),
        Some(c) => py.detach(|| {
            let pacing = Pacing::real_time(operator.clone(), Some(log), key);
            let controller = DeployController::Built(name.clone(), c as &mut dyn Controller);
            exo_testbed::deploy::deploy(&d, controller, pacing)
        }),
    }
    .map_err(py_err)?;
    let ctx = RunRecording {
        model: &model,
        scenario: sc,
        every,
    };
    let mut written = Vec::new();
    let mut failed = Vec::new();
    for w in write_deploy(&dir, &rrd, &ctx, &report) {
        match w {
            Ok(p) => written.push(p.display().to_string()),
            Err(e) => failed.push(e.to_string()),
        }
    }
    let traceback = py_ctrl.as_mut().and_then(|c| c.traceback.take());
    let d = crate::result_dict(py, sc, &report.run, traceback)?;
    d.set_item(
        "rig",
        serde_json::to_string(&report.rig).map_err(|e| PyValueError::new_err(e.to_string()))?,
    )?;
    d.set_item("written", written)?;
    d.set_item("failed", failed)?;
    Ok(d)
}
