//! Recording overhead (issue: Rerun recordings): the 30 s load-III run of
//! the default scenario (rapier, strapped subject, contact) with and
//! without writing its `.rrd` at the default 100 Hz, and the writing alone.
//! Target: ≤ 50 % extra wall time. Prints the file size.
#![allow(missing_docs)] // criterion's macros define undocumented public functions

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};

use exo_testbed::model::ExoModel;
use exo_testbed::record::{record_every, write_run, RunRecording};
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::Scenario;
use exo_testbed::setup::{run_scenario, run_scenario_with_poses};
use exo_testbed::summary::Summary;

fn benches(c: &mut Criterion) {
    let model = ExoModel::embedded().unwrap();
    let sc = Scenario::embedded_default().unwrap();
    let (_, reference) = sc.load_reference(None).unwrap();
    let every = record_every(sc.time.sample_time, 100.0).unwrap();
    let path = std::env::temp_dir().join(format!("exo-testbed-bench-{}.rrd", std::process::id()));
    let ctx = RunRecording {
        model: &model,
        scenario: &sc,
        every,
    };
    let controllers = [ControllerName::TSC_LADRC];

    let mut group = c.benchmark_group("recording");
    group.sample_size(10);
    group.bench_function("run_30s_load_iii_no_record", |b| {
        b.iter(|| black_box(run_scenario(&sc, &model, &reference, &controllers).unwrap()))
    });
    group.bench_function("run_30s_load_iii_record_100hz", |b| {
        b.iter(|| {
            let runs =
                run_scenario_with_poses(&sc, &model, &reference, &controllers, every).unwrap();
            let summary = Summary::new(&sc.name, "rapier", "III", &runs);
            let json = serde_json::to_string_pretty(&summary).unwrap();
            write_run(&path, &ctx, &runs[0], &json).unwrap();
            black_box(runs)
        })
    });
    // The writing alone, of a run made once.
    let runs = run_scenario_with_poses(&sc, &model, &reference, &controllers, every).unwrap();
    let summary = Summary::new(&sc.name, "rapier", "III", &runs);
    let json = serde_json::to_string_pretty(&summary).unwrap();
    group.bench_function("write_rrd_only_30s_100hz", |b| {
        b.iter(|| write_run(&path, &ctx, &runs[0], &json).unwrap())
    });
    group.finish();
    if let Ok(m) = std::fs::metadata(&path) {
        println!("recording: {} bytes for the 30 s run at 100 Hz", m.len());
    }
    let _ = std::fs::remove_file(&path);
}

criterion_group!(record, benches);
criterion_main!(record);
