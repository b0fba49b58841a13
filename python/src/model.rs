//! `exo_testbed.model(...)`: the analytic two-link model of a scenario,
//! eq. (1)-(5), for Python: M(θ), C(θ, θ̇), G(θ), the joint limits and the
//! parameters (a PD with gravity, a residual policy, a model-based
//! controller of one's own).

use nalgebra::Vector2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use exo_testbed::model::{nominal_params, Dynamics, JointLimits, TwoLinkParams};

use crate::PyScenario;

/// The two-link model of a scenario. `of = "plant"`: the exo as the
/// scenario's plant has it (its mass and inertia multipliers, armature),
/// with the subject's limb lumped into the links where there is one;
/// `"controller"`: the nominal model the scenario's controllers are built
/// with. θ = (hip, knee) in rad, θ̇ in rad/s; torques in N·m.
#[pyclass(module = "exo_testbed", name = "Model")]
pub struct PyModel {
    params: TwoLinkParams,
    limits: JointLimits,
}

#[pymethods]
impl PyModel {
    #[new]
    #[pyo3(signature = (scenario, urdf=None, of="plant"))]
    fn new(scenario: &PyScenario, urdf: Option<std::path::PathBuf>, of: &str) -> PyResult<Self> {
        let sc = &scenario.sc;
        let model = crate::model_of(urdf)?;
        let params = match of {
            "plant" => {
                let (mut p, _) = exo_testbed::setup::plant_model(sc, &model);
                if let Some(h) = sc
                    .human
                    .filter(|h| h.attach == exo_testbed::scenario::Attachment::Strap)
                {
                    // The strapped limb is its own body in the plant; here
                    // it is lumped in, as a rigid one is.
                    let lumped = exo_testbed::scenario::HumanSpec {
                        in_controller_model: true,
                        ..h
                    };
                    p = nominal_params(p, Some(&lumped));
                }
                p
            }
            "controller" => exo_testbed::setup::nominal_model(sc, &model)
                .map_err(|e| PyValueError::new_err(e.to_string()))?,
            other => {
                return Err(PyValueError::new_err(format!(
                    "of = {other:?}: \"plant\" or \"controller\""
                )))
            }
        };
        Ok(Self {
            params,
            limits: model.limits,
        })
    }

    /// M(θ), eq. (3): 2 × 2, kg·m².
    fn mass_matrix(&self, theta: (f64, f64)) -> [[f64; 2]; 2] {
        let m = self.params.mass_matrix(&Vector2::new(theta.0, theta.1));
        [[m[(0, 0)], m[(0, 1)]], [m[(1, 0)], m[(1, 1)]]]
    }

    /// C(θ, θ̇), eq. (4): 2 × 2, N·m·s/rad (C θ̇ the Coriolis and
    /// centrifugal torque).
    fn coriolis_matrix(&self, theta: (f64, f64), theta_dot: (f64, f64)) -> [[f64; 2]; 2] {
        let c = self.params.coriolis_matrix(
            &Vector2::new(theta.0, theta.1),
            &Vector2::new(theta_dot.0, theta_dot.1),
        );
        [[c[(0, 0)], c[(0, 1)]], [c[(1, 0)], c[(1, 1)]]]
    }

    /// G(θ), eq. (5): the gravity torque, N·m.
    fn gravity(&self, theta: (f64, f64)) -> (f64, f64) {
        let g = self.params.gravity(&Vector2::new(theta.0, theta.1));
        (g[0], g[1])
    }

    /// θ̈ under joint torque τ with no disturbance, eq. (1), rad/s².
    fn forward_dynamics(
        &self,
        theta: (f64, f64),
        theta_dot: (f64, f64),
        tau: (f64, f64),
    ) -> (f64, f64) {
        let a = self.params.forward_dynamics(
            &Vector2::new(theta.0, theta.1),
            &Vector2::new(theta_dot.0, theta_dot.1),
            &Vector2::new(tau.0, tau.1),
        );
        (a[0], a[1])
    }

    /// The URDF's joint limits: `lower`, `upper` (rad), `velocity`
    /// (rad/s), `effort` (N·m), each `(hip, knee)`.
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        let l = &self.limits;
        d.set_item("lower", (l.lower[0], l.lower[1]))?;
        d.set_item("upper", (l.upper[0], l.upper[1]))?;
        d.set_item("velocity", (l.velocity[0], l.velocity[1]))?;
        d.set_item("effort", (l.effort[0], l.effort[1]))?;
        Ok(d)
    }

    /// The parameters: `m1, m2` (kg), `l1, l2, d1, d2, e1, e2` (m), `i1,
    /// i2` (kg·m², about the centres of mass), `g` (m/s²), `armature`
    /// (kg·m², hip, knee).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        let p = &self.params;
        for (k, v) in [
            ("m1", p.m1),
            ("m2", p.m2),
            ("l1", p.l1),
            ("l2", p.l2),
            ("d1", p.d1),
            ("d2", p.d2),
            ("e1", p.e1),
            ("e2", p.e2),
            ("i1", p.i1),
            ("i2", p.i2),
            ("g", p.g),
        ] {
            d.set_item(k, v)?;
        }
        d.set_item("armature", (p.armature[0], p.armature[1]))?;
        Ok(d)
    }
}
