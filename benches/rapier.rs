//! Rapier plant speed (issue: rapier plant): one 1 ms physics step of
//! `urdf/exo.urdf` with contact on, target ≤ 5 µs, while the leg is really
//! moving (TSC-LADRC tracking the gait, the foot loading the deck); and the
//! full 30 s load-III run of the default scenario.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};

use exo_testbed::model::ExoModel;
use exo_testbed::plant::Command;
use exo_testbed::scenario::ControllerKind;
use exo_testbed::scenario::Scenario;
use exo_testbed::setup::{build_controller, build_plant, run_scenario};

fn benches(c: &mut Criterion) {
    let model = ExoModel::embedded().unwrap();
    for (label, iterations, human) in [
        ("contact_solver4", 4, false),
        ("contact_solver2", 2, false),
        ("contact_solver1_default", 1, false),
        ("contact_strap_human_solver1", 1, true),
    ] {
        let mut sc = Scenario::embedded_default().unwrap();
        sc.plant.solver_iterations = iterations;
        if !human {
            sc.human = None;
        }
        let (_, reference) = sc.load_reference(None).unwrap();
        c.bench_function(&format!("rapier_step_{label}"), |b| {
            b.iter_custom(|iters| {
                let mut elapsed = Duration::ZERO;
                let mut done = 0;
                while done < iters {
                    // A fresh 30 s run, stepped until the budget is spent.
                    let mut plant = build_plant(&sc, &model, &reference).unwrap();
                    plant.activate().unwrap();
                    let mut ctrl = build_controller(ControllerKind::TscLadrc, &sc, &model);
                    let start = Instant::now();
                    let mut k = 0u64;
                    while done < iters && k < 30_000 {
                        if k.is_multiple_of(10) {
                            let m = plant.read().unwrap();
                            let tau = ctrl.update(sc.time.sample_time, &reference.sample(m.t), &m);
                            plant.write(&Command::torque(tau)).unwrap();
                        }
                        plant.advance(sc.plant.physics_dt).unwrap();
                        k += 1;
                        done += 1;
                    }
                    elapsed += start.elapsed();
                }
                elapsed
            })
        });
    }

    let sc = Scenario::embedded_default().unwrap();
    let (_, reference) = sc.load_reference(None).unwrap();
    let mut group = c.benchmark_group("rapier_full_run");
    group.sample_size(10);
    group.bench_function("default_scenario_load_iii_30s_tsc_ladrc", |b| {
        b.iter(|| {
            black_box(run_scenario(&sc, &model, &reference, &[ControllerKind::TscLadrc]).unwrap())
        })
    });
    group.finish();
}

criterion_group!(rapier, benches);
criterion_main!(rapier);
