//! `exo_testbed.experiment`: the virtual cohort of `testbed study
//! experiment` with a Python controller in the pair: the same draws,
//! trials, statistics and files, run serially (the controller holds the
//! interpreter only for its calls, but one interpreter serves them all).

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use exo_testbed::control::Controller;
use exo_testbed::output::OutDir;
use exo_testbed::runtime::{OperatorStop, RunResult};
use exo_testbed::scenario::ControllerName;
use exo_testbed::study::cohort::{self, Outcome, TrialResult};

use crate::controller::PyController;
use crate::{py_err, PyScenario};

/// One side of the pair: a registered controller, rebuilt per run, or a
/// Python object, reset per run.
enum Side {
    Named(ControllerName),
    Python(Box<PyController>),
}

impl Side {
    fn of(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(match crate::controller::resolve(obj)? {
            (Some(c), _) => Side::Python(Box::new(c)),
            (None, name) => Side::Named(name),
        })
    }

    fn name(&self) -> ControllerName {
        match self {
            Side::Named(n) => n.clone(),
            Side::Python(c) => ControllerName::new(c.name()).unwrap_or(ControllerName::ZERO),
        }
    }
}

/// Runs the cohort of `scenario`'s `[cohort]` (`subjects` × `trials`,
/// drawn as `study experiment` draws) with controllers `a` and `b` (names
/// or Python controllers) on identical plants per trial; summarises as
/// `experiment.json` and, with `out`, writes `study experiment`'s files.
/// Returns a dict: `summary` (the JSON text), `table` (the console table),
/// `csv` (`experiment.csv`'s text).
#[pyfunction]
#[pyo3(signature = (scenario, a, b, subjects=6, trials=5, out=None))]
pub fn experiment<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    subjects: usize,
    trials: usize,
    out: Option<PathBuf>,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    if !(1..=1000).contains(&subjects) || !(1..=100).contains(&trials) || subjects * trials < 2 {
        return Err(PyValueError::new_err(format!(
            "subjects {subjects}, trials {trials}: 1 to 1000 subjects, 1 to 100 trials, at least 2 subject-trials for a paired t-test"
        )));
    }
    let base = &scenario.sc;
    let mut sides = [Side::of(a)?, Side::of(b)?];
    let pair = [sides[0].name(), sides[1].name()];
    if pair[0] == pair[1] {
        return Err(PyValueError::new_err(format!(
            "two controllers named `{}`: give them different names",
            pair[0]
        )));
    }
    let model = crate::model_of(None)?;
    let (_, reference) = base.load_reference(None).map_err(py_err)?;
    let dir = out.map(OutDir::create_probed).transpose().map_err(py_err)?;
    let drawn = cohort::draw(&base.cohort, subjects, trials);
    // Ctrl-C in a Python controller's call: no further trial begins, and
    // the interrupt is raised again.
    let never = OperatorStop::new();
    for side in sides.iter_mut() {
        if let Side::Python(c) = side {
            c.operator = never.clone();
        }
    }
    let results = py
        .detach(|| -> Result<Vec<TrialResult>, exo_testbed::Error> {
            let mut out = Vec::with_capacity(drawn.len());
            for t in &drawn {
                if never.request().is_some() {
                    break;
                }
                let sc = cohort::trial_scenario(base, t);
                let plan = exo_testbed::setup::check_run(&sc, &model, &reference)?;
                let one = |side: &mut Side| -> Result<RunResult, exo_testbed::Error> {
                    let name = side.name();
                    let mut built;
                    let ctrl: &mut dyn Controller = match side {
                        Side::Named(n) => {
                            built = exo_testbed::setup::build_controller(n, &sc, &model)?;
                            built.as_mut()
                        }
                        // The loop resets it as the run begins.
                        Side::Python(c) => c.as_mut(),
                    };
                    exo_testbed::setup::run_controller(
                        &sc,
                        &model,
                        &reference,
                        &plan,
                        (name, ctrl),
                        0,
                        &never,
                    )
                };
                let ra = one(&mut sides[0])?;
                let rb = one(&mut sides[1])?;
                out.push(TrialResult {
                    trial: *t,
                    a: Outcome::of(&ra),
                    b: Outcome::of(&rb),
                });
            }
            Ok(out)
        })
        .map_err(py_err)?;
    if never.request().is_some() {
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(format!(
            "the study stopped after {} of {} subject-trials",
            results.len(),
            drawn.len()
        )));
    }
    let summary = cohort::summarize(&base.cohort, subjects, trials, &pair, &results);
    let json =
        serde_json::to_string_pretty(&summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let csv = cohort::csv(&pair, &results);
    if let Some(dir) = &dir {
        dir.write("experiment.csv", csv.clone()).map_err(py_err)?;
        dir.write("experiment.json", json.clone() + "\n")
            .map_err(py_err)?;
        dir.write_with("experiment-bars.png", |png| {
            exo_testbed::study::report::experiment_bars(png, &summary)
        })
        .map_err(py_err)?;
    }
    let d = pyo3::types::PyDict::new(py);
    d.set_item("summary", json)?;
    d.set_item("table", cohort::table(&summary))?;
    d.set_item("csv", csv)?;
    Ok(d)
}
