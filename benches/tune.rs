//! `testbed tune`'s speed: one evaluation (a set of gains on the three
//! training subjects, one 30 s run each) on each plant, a tune of
//! TSC-LADRC and TSC × 200 evaluations of one optimiser seed on the
//! analytic plant with 1 and 2 threads (3 training subjects), and the
//! defaults, five seeds on 6 training subjects, on 2 (target: ≤ 2 min on 2
//! cores). A report, not a criterion benchmark
//! (each measurement is seconds long).
//!
//! `cargo bench --features bench --bench tune`
#![allow(missing_docs)] // criterion's macros define undocumented public functions

use std::time::Instant;

use exo_testbed::control::Registry;
use exo_testbed::model::ExoModel;
use exo_testbed::runtime::OperatorStop;
use exo_testbed::scenario::{ControllerName, Scenario};
use exo_testbed::study::cohort;
use exo_testbed::study::tune::{self, Setup, Space, Weights};

fn scenario(file: &str) -> Scenario {
    let path = format!("{}/scenarios/{file}", env!("CARGO_MANIFEST_DIR"));
    let mut sc = Scenario::from_file(path.as_ref()).expect("scenario");
    Registry::current().resolve(&mut sc).expect("resolved");
    sc
}

/// A tune of `names` on `sc` with `budget` evaluations × `seeds`
/// optimiser seeds on `train` training subjects and `jobs` threads: its
/// wall time, s.
fn time_tune(
    sc: &Scenario,
    model: &ExoModel,
    names: &[ControllerName],
    (budget, seeds, train): (usize, usize, usize),
    jobs: usize,
) -> f64 {
    let reference = sc.load_reference(None).expect("reference").1;
    let drawn = cohort::draw(&sc.cohort, train + 3, 1);
    let setup = Setup {
        base: sc,
        model,
        reference: &reference,
        train: tune::robust::stratified(drawn[..train].to_vec(), &sc.cohort),
        test: drawn[train..].to_vec(),
        jobs,
    };
    let spaces = names
        .iter()
        .map(|n| {
            let tunables = Registry::current().tunables(n).unwrap();
            Space::new(n, tunables, &[], sc.time.sample_time).unwrap()
        })
        .collect();
    let mut cp =
        tune::start(&setup, spaces, (budget, seeds), 1, Weights::default()).expect("start");
    let t = Instant::now();
    tune::run(&setup, &mut cp, &OperatorStop::new(), |_| Ok(())).expect("tune");
    t.elapsed().as_secs_f64()
}

fn main() {
    if std::env::args()
        .skip(1)
        .any(|a| !a.starts_with('-') && !"tune".contains(&a))
    {
        return;
    }
    let model = ExoModel::embedded().expect("model");
    let pair = [ControllerName::TSC_LADRC, ControllerName::TSC];
    // One evaluation on each plant: the shipped gains on 3 subjects, one
    // thread (budget 1: evaluation 0 only).
    for (file, plant) in [
        ("paper-experiment.toml", "analytic"),
        (
            "ec90-flat-voltage.toml",
            "rapier, subject, EC 90 flat drive train",
        ),
    ] {
        let sc = scenario(file);
        let s = time_tune(&sc, &model, &pair[1..], (1, 1, 3), 1);
        println!(
            "one evaluation (3 subjects × one 30 s run), {plant}: {:.1} ms",
            s * 1e3
        );
    }
    let sc = scenario("paper-experiment.toml");
    let one = time_tune(&sc, &model, &pair, (200, 1, 3), 1);
    let two = time_tune(&sc, &model, &pair, (200, 1, 3), 2);
    println!(
        "tune of tsc-ladrc, tsc × 200 evaluations, one optimiser seed, analytic plant: {one:.1} s on 1 thread, {two:.1} s on 2 (speedup {:.2})",
        one / two
    );
    let five = time_tune(&sc, &model, &pair, (200, tune::DEFAULT_SEEDS, 6), 2);
    println!(
        "the same × {} optimiser seeds on 6 training subjects (the defaults) on 2 threads: {five:.1} s (target ≤ 120 s)",
        tune::DEFAULT_SEEDS
    );
}
