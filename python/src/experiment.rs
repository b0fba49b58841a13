//! `exo_testbed.experiment`: the virtual cohort of `testbed study
//! experiment`, with a Python controller in the pair if one is given:
//! the library's own cohort loop ([`cohort::run_trials_until`]) with a
//! [`PairSource`] that builds a registered controller per run or wraps the
//! Python object. Two registered controllers run on several threads; a
//! Python one on one (one interpreter serves its calls, and the object's
//! state is one).

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use exo_testbed::control::Controller;
use exo_testbed::model::ExoModel;
use exo_testbed::output::OutDir;
use exo_testbed::runtime::OperatorStop;
use exo_testbed::scenario::{ControllerName, Scenario};
use exo_testbed::study::cohort;
use exo_testbed::study::pair::{check_size, PairSource};

use crate::controller::PyController;
use crate::{py_err, PyScenario};

/// One side of the pair: a registered controller, built per run, or a
/// Python object, wrapped per run (the loop resets it as each run begins).
enum Side {
    Named(ControllerName),
    Python(Py<PyAny>, ControllerName),
}

impl Side {
    fn of(obj: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(match crate::controller::resolve(obj)? {
            (Some(_), name) => Side::Python(obj.clone().unbind(), name),
            (None, name) => Side::Named(name),
        })
    }

    fn name(&self) -> &ControllerName {
        match self {
            Side::Named(n) | Side::Python(_, n) => n,
        }
    }
}

/// The pair as a [`PairSource`]; a Python controller's operator signals
/// (Ctrl-C in one of its calls) go to `operator`.
struct PyPair {
    sides: [Side; 2],
    operator: OperatorStop,
}

impl PairSource for PyPair {
    fn names(&self) -> [ControllerName; 2] {
        [self.sides[0].name().clone(), self.sides[1].name().clone()]
    }
    fn build(
        &self,
        side: usize,
        sc: &Scenario,
        model: &ExoModel,
    ) -> Result<Box<dyn Controller>, exo_testbed::Error> {
        match &self.sides[side] {
            Side::Named(n) => Ok(exo_testbed::setup::build_controller(n, sc, model)?),
            Side::Python(obj, _) => Python::attach(|py| {
                let mut c = PyController::new(obj.bind(py))
                    .map_err(|e| exo_testbed::Error::Usage(e.to_string()))?;
                c.operator = self.operator.clone();
                Ok(Box::new(c) as Box<dyn Controller>)
            }),
        }
    }
    fn parallel(&self) -> bool {
        self.sides.iter().all(|s| matches!(s, Side::Named(_)))
    }
}

/// Runs the cohort of `scenario`'s `[cohort]` (`subjects` × `trials`,
/// drawn as `study experiment` draws) with controllers `a` and `b` (names
/// or Python controllers) on identical plants per trial, on `jobs` threads
/// (default: every core for two registered controllers, else 1; more than
/// one with a Python controller is refused); summarises as
/// `experiment.json` and, with `out`, writes `study experiment`'s files.
/// Ctrl-C (a `KeyboardInterrupt`) keeps further trials from beginning:
/// what finished is summarised and written, then the interrupt is raised
/// again. Returns a dict: `summary` (the JSON text), `table` (the console
/// table), `csv` (`experiment.csv`'s text), `interrupted` (None, or the
/// interrupt's words).
#[pyfunction]
#[pyo3(signature = (scenario, a, b, subjects=6, trials=5, out=None, jobs=None))]
#[expect(
    clippy::too_many_arguments,
    reason = "each argument is one of the Python function's keyword arguments"
)]
pub fn experiment<'py>(
    py: Python<'py>,
    scenario: &PyScenario,
    a: &Bound<'py, PyAny>,
    b: &Bound<'py, PyAny>,
    subjects: usize,
    trials: usize,
    out: Option<PathBuf>,
    jobs: Option<usize>,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    check_size(subjects, trials, ["subjects", "trials"]).map_err(py_err)?;
    let base = &scenario.sc;
    let never = OperatorStop::new();
    let pair = PyPair {
        sides: [Side::of(a)?, Side::of(b)?],
        operator: never.clone(),
    };
    let names = pair.names();
    if names[0] == names[1] {
        return Err(PyValueError::new_err(format!(
            "two controllers named `{}`: give them different names",
            names[0]
        )));
    }
    let jobs = crate::jobs(jobs, pair.parallel())?;
    let model = crate::model_of(None)?;
    let dir = out.map(OutDir::create_probed).transpose().map_err(py_err)?;
    let drawn = cohort::draw(&base.cohort, subjects, trials);
    let (results, not_run) = crate::controller::watching_signals(py, &never, || {
        cohort::run_trials_until(base, &model, &drawn, &pair, jobs, &never)
    })
    .map_err(py_err)?;
    let summary = cohort::summarize(&base.cohort, subjects, trials, &names, &results);
    let json =
        serde_json::to_string_pretty(&summary).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let csv = cohort::csv(&names, &results);
    if let Some(dir) = &dir {
        dir.write("experiment.csv", csv.clone()).map_err(py_err)?;
        dir.write("experiment.json", json.clone() + "\n")
            .map_err(py_err)?;
        dir.write_with("experiment-bars.png", |png| {
            exo_testbed::study::report::experiment_bars(png, &summary)
        })
        .map_err(py_err)?;
    }
    let interrupted = never.request().map(|_| {
        format!(
            "the study stopped after {} of {} subject-trials ({} did not run){}",
            results.len(),
            drawn.len(),
            not_run.len(),
            if dir.is_some() {
                "; what finished is summarised and written"
            } else {
                "; what finished is summarised"
            }
        )
    });
    let d = pyo3::types::PyDict::new(py);
    d.set_item("summary", json)?;
    d.set_item("table", cohort::table(&summary))?;
    d.set_item("csv", csv)?;
    d.set_item("interrupted", interrupted)?;
    Ok(d)
}
