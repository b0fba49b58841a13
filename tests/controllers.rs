//! Controller conventions that the paper leaves to the implementer.

mod common;

use exo_testbed::control::{ControllerKind, InteractionTerm};
use exo_testbed::plant::LoadCase;

#[test]
fn tsc_interaction_term_cancels_tau_hr_with_a_plus_sign() {
    // Exact model (no mass error), no load: the only disturbance is τHR,
    // entering the plant as part of T (subtracted), eq. (1)-(2).
    let mut sc = common::scenario("paper-sim-load-I");
    sc.plant.mass_scale = [1.0, 1.0];
    sc.disturbance.load = LoadCase::None;
    let rmse = |term: InteractionTerm| {
        let mut s = sc.clone();
        s.tsc.interaction_term = term;
        common::run(&s, &[ControllerKind::Tsc])[0]
            .metrics
            .joints
            .map(|j| j.rmse)
    };
    let cancel = rmse(InteractionTerm::Cancel);
    let none = rmse(InteractionTerm::None);
    let printed = rmse(InteractionTerm::AsPrinted);
    for j in 0..2 {
        assert!(
            cancel[j] < 0.2 * none[j],
            "joint {j}: +τHR {} vs none {}",
            cancel[j],
            none[j]
        );
        assert!(
            printed[j] > 1.5 * none[j],
            "joint {j}: −τHR {} vs none {}",
            printed[j],
            none[j]
        );
    }
}

#[test]
fn every_controller_respects_the_effort_limits() {
    let sc = common::scenario("paper-sim-load-III");
    let effort = common::model().limits.effort;
    for r in common::run(&sc, &ControllerKind::ALL) {
        for tau in &r.trace.tau {
            assert!(
                tau[0].abs() <= effort[0] && tau[1].abs() <= effort[1],
                "{:?}",
                r.controller
            );
        }
    }
}

#[test]
fn identical_disturbances_and_noise_for_every_controller() {
    let mut sc = common::scenario("paper-sim-load-II");
    sc.sensors.noise_std = [1e-4, 1e-4];
    sc.sensors.seed = 7;
    let a = common::run(&sc, &[ControllerKind::TscLadrc]);
    let b = common::run(&sc, &[ControllerKind::TscLadrc]);
    assert_eq!(a[0].trace.theta, b[0].trace.theta, "same seed, same run");
    sc.sensors.seed = 8;
    let c = common::run(&sc, &[ControllerKind::TscLadrc]);
    assert_ne!(a[0].trace.theta, c[0].trace.theta, "the seed matters");
}
