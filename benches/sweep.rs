//! Sweep throughput: runs per second with 1 and 2 threads, on the analytic
//! and the rapier plant (the paper's load-I scenario, 30 s runs, TSC-LADRC,
//! an ωo sweep). Target: a speedup of at least 1.8 on 2 cores. A report, not
//! a criterion benchmark (each measurement is seconds long).
//!
//! `cargo bench --features bench --bench sweep`
#![allow(missing_docs)] // criterion's macros define undocumented public functions

use std::time::Instant;

use exo_testbed::model::ExoModel;
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::{PlantKind, Scenario};
use exo_testbed::study::sweep::{points, run_points};
use exo_testbed::study::Param;

fn main() {
    if std::env::args()
        .skip(1)
        .any(|a| !a.starts_with('-') && !"sweep".contains(&a))
    {
        return;
    }
    let model = ExoModel::embedded().expect("model");
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/paper-sim-load-I.toml"
    );
    for (plant, spec) in [
        (
            PlantKind::Analytic,
            "controller.tsc-ladrc.omega_o=10:80:0.25",
        ),
        (PlantKind::Rapier, "controller.tsc-ladrc.omega_o=10:80:2"),
    ] {
        let mut sc = Scenario::from_file(path.as_ref()).expect("scenario");
        sc.plant.kind = plant;
        let param: Param = spec.parse().expect("param");
        let mut rates = Vec::new();
        for jobs in [1, 2] {
            // Three rounds; the median rate (the machine is shared).
            let mut round = Vec::new();
            let mut n = 0;
            for _ in 0..3 {
                let pts = points(&sc, std::slice::from_ref(&param)).expect("points");
                n = pts.len();
                let start = Instant::now();
                let res =
                    run_points(pts, &model, &[ControllerName::TSC_LADRC], jobs, 0).expect("runs");
                round.push(n as f64 / start.elapsed().as_secs_f64());
                assert_eq!(res.len(), n);
            }
            round.sort_by(f64::total_cmp);
            let rate = round[1];
            rates.push(rate);
            println!(
                "sweep {:<8} jobs {jobs}: {n} runs of 30 s; {:.1} / {:.1} / {:.1} runs/s over 3 rounds, median {rate:.1}",
                plant.name(),
                round[0],
                round[1],
                round[2]
            );
        }
        println!(
            "sweep {:<8} speedup 2 vs 1 thread: {:.2}x (target >= 1.8)",
            plant.name(),
            rates[1] / rates[0]
        );
    }
}
