//! Bring your own controller: implement `Controller`, run it on the
//! analytic plant of the paper's simulation through the same loop and
//! metrics the CLI uses.
//!
//!     cargo run --example custom_controller

use nalgebra::Vector2;

use exo_testbed::control::{saturate, Controller, Requirements};
use exo_testbed::metrics::RunMetrics;
use exo_testbed::model::{Dynamics, ExoModel, TwoLinkParams};
use exo_testbed::plant::Measurement;
use exo_testbed::reference::{GaitReference, Recording, RefSample, EMBEDDED_MOT};
use exo_testbed::runtime::{run_loop, Backend, SimClock};
use exo_testbed::scenario::LoadCase;
use exo_testbed::scenario::Scenario;
use exo_testbed::setup::{build_monitor, build_plan, build_plant};

/// Computed-torque PD: τ = M̂(θ̈r + Kp e + Kd ė) + Ĉθ̇ + Ĝ.
struct ComputedTorque {
    model: TwoLinkParams,
    effort: [f64; 2],
    last: Option<Vector2<f64>>,
    held: Vector2<f64>,
}

impl Controller for ComputedTorque {
    fn name(&self) -> &'static str {
        "computed-torque"
    }
    fn reset(&mut self) {
        self.last = None;
    }
    // It cancels the measured interaction torque: a backend without strap
    // force sensors is refused before anything moves.
    fn requires(&self) -> Requirements {
        Requirements {
            interaction_torque: true,
        }
    }
    // `dt`: the real time since the previous update (the loop's period).
    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let qd = self
            .last
            .map(|p| (m.theta - p) / dt)
            .unwrap_or_else(Vector2::zeros);
        self.last = Some(m.theta);
        let (kp, kd) = (950.0, 110.0);
        let a = r.theta_ddot + (r.theta - m.theta) * kp + (r.theta_dot - qd) * kd;
        let tau = self.model.mass_matrix(&m.theta) * a
            + self.model.coriolis_times(&m.theta, &qd, &qd)
            + self.model.gravity(&m.theta)
            + m.tau_hr;
        self.held = saturate(tau, &self.effort);
        self.held
    }
    // A period whose measurement was lost (a rig's link): no prediction
    // here, the last command is held.
    fn predict(&mut self, _dt: f64, _r: &RefSample) -> Vector2<f64> {
        self.held
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut sc = Scenario::embedded_default()?;
    sc.disturbance.load = LoadCase::II;
    let model = ExoModel::embedded()?;
    let rec = Recording::parse_mot(EMBEDDED_MOT, "embedded", &sc.reference.column_map())?;
    let reference = GaitReference::fit(
        &rec,
        sc.reference.fit,
        sc.reference.period,
        sc.reference.cycles,
        sc.reference.harmonics,
    )?;
    let mut ctrl = ComputedTorque {
        model: model.params,
        effort: model.limits.effort,
        last: None,
        held: Vector2::zeros(),
    };
    // The same pieces `testbed run` uses: the scenario's plant, its safety
    // monitor and time plan (soft start, trajectory, soft stop), and the
    // simulated clock.
    let mut plant = build_plant(&sc, &model, &reference)?;
    let mut monitor = build_monitor(&sc, &model);
    let out = run_loop(
        Backend::Simulated(plant.as_mut()),
        &mut ctrl,
        &mut monitor,
        &reference,
        &build_plan(&sc, &model, &reference),
        &mut SimClock,
        0,
    )?;
    if let Some(stop) = out.stop {
        return Err(format!("{}: stopped: {stop}", ctrl.name()).into());
    }
    let m = RunMetrics::of(&out.trace, sc.time.settle_window).ok_or("no trajectory sample ran")?;
    println!(
        "{} at load II: RMSE hip {:.5} rad, knee {:.5} rad; E {:.1} N·m·s",
        ctrl.name(),
        m.joints[0].rmse,
        m.joints[1].rmse,
        m.energy
    );
    Ok(())
}
