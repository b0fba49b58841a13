//! Steps the default scenario's rapier plant (contact on, no human) under
//! TSC-LADRC for N physics steps; for profiling (`valgrind --tool=callgrind`).
//!
//!     cargo run --release --example rapier_steps -- 3000

use exo_testbed::model::ExoModel;
use exo_testbed::plant::Command;
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::Scenario;
use exo_testbed::setup::{build_controller, build_plant};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000);
    let model = ExoModel::embedded()?;
    let mut sc = Scenario::embedded_default()?;
    sc.human = None;
    let (_, reference) = sc.load_reference(None)?;
    let mut plant = build_plant(&sc, &model, &reference)?;
    plant.activate()?;
    let mut ctrl = build_controller(&ControllerName::TSC_LADRC, &sc, &model)?;
    let start = std::time::Instant::now();
    for k in 0..n {
        if k.is_multiple_of(10) {
            let m = plant.read()?;
            let tau = ctrl.update(sc.time.sample_time, &reference.sample(m.t), &m);
            plant.write(&Command::torque(tau))?;
        }
        plant.advance(sc.plant.physics_dt)?;
    }
    let dt = start.elapsed();
    println!(
        "{n} steps in {:?}: {:.2} µs/step",
        dt,
        dt.as_secs_f64() * 1e6 / n as f64
    );
    Ok(())
}
