//! The paper's simulation on the analytic plant (Section "Simulation
//! results", Fig. 3-5). Bounds are the paper's claims, not tuned values.

use crate::common;

use exo_testbed::control::LadrcGains;
use exo_testbed::scenario::ControllerName;

#[test]
fn tsc_ladrc_meets_the_paper_bounds_and_beats_tsc_under_every_load() {
    let mut tsc_max = vec![];
    for load in ["I", "II", "III"] {
        let sc = common::scenario(&format!("paper-sim-load-{load}"));
        let runs = common::run(&sc, &[ControllerName::TSC_LADRC, ControllerName::TSC]);
        let (ladrc, tsc) = (
            runs[0].metrics.expect("complete"),
            runs[1].metrics.expect("complete"),
        );
        let (hip, knee) = (ladrc.joints[0], ladrc.joints[1]);
        assert!(
            hip.max_abs_error_settled < 0.02,
            "load {load}: TSC-LADRC hip max|e| settled {}",
            hip.max_abs_error_settled
        );
        assert!(
            knee.max_abs_error_settled < 0.04,
            "load {load}: TSC-LADRC knee max|e| settled {}",
            knee.max_abs_error_settled
        );
        for j in 0..2 {
            assert!(
                ladrc.joints[j].rmse < tsc.joints[j].rmse,
                "load {load}, joint {j}: TSC-LADRC RMSE {} !< TSC {}",
                ladrc.joints[j].rmse,
                tsc.joints[j].rmse
            );
        }
        tsc_max.push([tsc.joints[0].max_abs_error, tsc.joints[1].max_abs_error]);
    }
    for j in 0..2 {
        assert!(
            tsc_max[0][j] < tsc_max[1][j] && tsc_max[1][j] < tsc_max[2][j],
            "TSC max|e| of joint {j} should grow from load I to III: {tsc_max:?}"
        );
    }
}

#[test]
fn larger_observer_bandwidth_gives_smaller_error() {
    // Fig. 5: ωo ∈ {10, …, 60} at load I, ωc = ωo / 3.
    let mut rmse = vec![];
    for wo in [10.0, 20.0, 30.0, 40.0, 50.0, 60.0] {
        let mut sc = common::scenario("paper-sim-load-I");
        sc.update_params(&ControllerName::TSC_LADRC, |g: &mut LadrcGains| {
            g.omega_o = [wo, wo];
            g.omega_c = [wo / 3.0, wo / 3.0];
        })
        .unwrap();
        let r = common::run(&sc, &[ControllerName::TSC_LADRC]);
        rmse.push([
            r[0].metrics.expect("a complete run").joints[0].rmse,
            r[0].metrics.expect("a complete run").joints[1].rmse,
        ]);
    }
    for w in rmse.windows(2) {
        assert!(
            w[1][0] < w[0][0] && w[1][1] < w[0][1],
            "RMSE should fall as ωo rises: {rmse:?}"
        );
    }
}
