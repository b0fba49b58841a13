//! `exo_testbed.deploy`: a controller (a registered name or a Python
//! object) drives a rig over UDP through `testbed deploy`'s own path: the
//! same checks, real-time loop, safety monitor, stops and outputs. The
//! interpreter is released while the loop runs and attached only for a
//! Python controller's calls.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use exo_testbed::control::Registry;
use exo_testbed::output::OutDir;
use exo_testbed::record::{record_every, RunRecording};
use exo_testbed::rig::deploy::{deploy_controller, Pacing};
use exo_testbed::rig::time::RealTime;
use exo_testbed::runtime::{OperatorStop, WallClock};
use exo_testbed::scenario::ControllerName;
use exo_testbed::summary::write_deploy;

use crate::controller::PyController;
use crate::{py_err, PyScenario};

/// Drives the rig at `rig` (`udp://HOST:PORT`) with `controller` on
/// `scenario`, writing `testbed deploy`'s files into `out`; the key from
/// `key_file` (else `[rig] key_file`), or none with `insecure_no_key` on
/// loopback only. SIGINT, SIGTERM and SIGHUP are the operator's stops, as
/// in `testbed deploy`. Returns `run()`'s dict with `rig` (the JSON text of
/// `summary.json`'s `rig`: timing, link, real time, drives off) and
/// `written` (the files).
#[pyfunction]
#[pyo3(signature = (scenario, controller, rig, out, key_file=None, insecure_no_key=false, urdf=None))]
#[allow(clippy::too_many_arguments)]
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
    let addr = exo_testbed::rig::parse_rig_url(rig).map_err(py_err)?;
    exo_testbed::rig::deploy::check_deployable(sc, &model).map_err(py_err)?;
    let (key, _) = exo_testbed::rig::auth::choose_key(
        key_file.as_deref(),
        sc.rig_key_path().as_deref(),
        insecure_no_key,
        addr,
    )
    .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let (_, reference) = sc.load_reference(None).map_err(py_err)?;
    let mut py_ctrl = match controller.extract::<String>() {
        Ok(_) => None,
        Err(_) => Some(PyController::new(controller)?),
    };
    let name: ControllerName = match (&py_ctrl, controller.extract::<String>()) {
        (Some(c), _) => ControllerName::new(exo_testbed::control::Controller::name(c))
            .ok_or_else(|| PyValueError::new_err("a controller name"))?,
        (None, Ok(n)) => Registry::current()
            .lookup(&n)
            .map_err(PyValueError::new_err)?,
        (None, Err(e)) => return Err(e),
    };
    let dir = OutDir::create(out).map_err(py_err)?;
    dir.probe().map_err(py_err)?;
    let log = dir.file(&format!("run-{name}.csv"));
    let rrd = dir.file(&format!("run-{name}.rrd"));
    let every = record_every(sc.time.sample_time, 100.0).map_err(PyValueError::new_err)?;
    let operator = OperatorStop::new();
    operator
        .register_signals()
        .map_err(|e| PyValueError::new_err(format!("cannot route the stop signals: {e}")))?;
    let report = py
        .detach(|| {
            let mut clock = WallClock::new(sc.time.sample_time);
            let pacing = Pacing {
                time: Box::new(RealTime::new()),
                clock: &mut clock,
                realtime: true,
                operator,
                log: Some(log),
                key,
            };
            match py_ctrl.as_mut() {
                Some(c) => deploy_controller(
                    sc,
                    &model,
                    &reference,
                    (name.clone(), c),
                    addr,
                    every,
                    pacing,
                ),
                None => {
                    let mut c = exo_testbed::setup::build_controller(&name, sc, &model)?;
                    deploy_controller(
                        sc,
                        &model,
                        &reference,
                        (name.clone(), c.as_mut()),
                        addr,
                        every,
                        pacing,
                    )
                }
            }
        })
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
