//! Controller conventions that the paper leaves to the implementer.

use crate::common;

use exo_testbed::control::{
    Controller, InteractionTerm, LadrcGains, Leso, Pid, PidGains, TscGains, TscLadrc,
    VelocitySource,
};
use exo_testbed::model::Dynamics;
use exo_testbed::plant::Measurement;
use exo_testbed::reference::RefSample;
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::LoadCase;
use nalgebra::{Matrix2, Vector2};

#[test]
fn tsc_interaction_term_cancels_tau_hr_with_a_plus_sign() {
    // Exact model (no mass error), no load: the only disturbance is τHR,
    // entering the plant as part of T (subtracted), eq. (1)-(2).
    let mut sc = common::scenario("paper-sim-load-I");
    sc.plant.mass_scale = [1.0, 1.0];
    sc.disturbance.load = LoadCase::None;
    let rmse = |term: InteractionTerm| {
        let mut s = sc.clone();
        s.update_params(&ControllerName::TSC, |g: &mut TscGains| {
            g.interaction_term = term
        })
        .unwrap();
        common::run(&s, &[ControllerName::TSC])[0]
            .metrics
            .expect("a complete run")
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
    for r in common::run(&sc, &exo_testbed::control::Registry::shipped().tracking()) {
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
    let a = common::run(&sc, &[ControllerName::TSC_LADRC]);
    let b = common::run(&sc, &[ControllerName::TSC_LADRC]);
    assert_eq!(a[0].trace.theta, b[0].trace.theta, "same seed, same run");
    sc.sensors.seed = 8;
    let c = common::run(&sc, &[ControllerName::TSC_LADRC]);
    assert_ne!(a[0].trace.theta, c[0].trace.theta, "the seed matters");
}

/// A reference sample at rest at `theta`.
fn at_rest(theta: Vector2<f64>) -> RefSample {
    RefSample {
        theta,
        theta_dot: Vector2::zeros(),
        theta_ddot: Vector2::zeros(),
    }
}

fn measured(t: f64, theta: Vector2<f64>) -> Measurement {
    Measurement::at(t, theta)
}

/// TSC-LADRC against a replica of eq. (16)-(20) written here, over 300
/// samples of a scripted reference and measurement, with effort limits
/// `effort`; after each update the controller is told that `clip` times its
/// torque was applied (`Controller::applied`, as the safety monitor's
/// envelope does), unless `clip` is 1. The observer must be fed the input
/// the applied torque really applies, u = −(M̂ b)⁻¹(τ_applied − model
/// terms), not the unclipped −v. The replica uses the encoder velocity
/// (`velocity_source = "encoder"`) for Ĉ(θ,θ̇)θ̇, so that path is checked
/// too. Returns (samples where τ_applied ≠ −v's torque, the largest gap
/// between the controller's observer and one fed −v always).
fn leso_replica(effort: [f64; 2], clip: f64) -> (usize, f64) {
    let p = common::model().params;
    let gains = LadrcGains {
        velocity_source: VelocitySource::Encoder,
        ..LadrcGains::default()
    };
    let h = 0.01;
    let mut ctrl = TscLadrc::new(p, gains, h, effort);
    let new_leso =
        || [0, 1].map(|i| Leso::new(gains.omega_o[i], gains.b0[i], h, gains.discretisation));
    // `applied`: fed the applied torque's input; `naive`: fed −v always.
    let (mut applied, mut naive) = (new_leso(), new_leso());
    let (mut u_applied, mut u_naive) = (Vector2::zeros(), Vector2::zeros());
    let mut last_theta: Option<Vector2<f64>> = None;
    let (mut limited, mut naive_gap) = (0, 0.0f64);
    let b = Vector2::from(gains.b);
    for k in 0..300 {
        let t = k as f64 * h;
        let r = RefSample {
            theta: Vector2::new(0.3 * (1.3 * t).sin(), -0.5 + 0.4 * (0.9 * t).cos()),
            theta_dot: Vector2::new(0.39 * (1.3 * t).cos(), -0.36 * (0.9 * t).sin()),
            theta_ddot: Vector2::new(-0.507 * (1.3 * t).sin(), -0.324 * (0.9 * t).cos()),
        };
        let theta = Vector2::new(0.1 * (0.7 * t).cos(), -0.2 - 0.1 * t.sin());
        let tau = ctrl.update(h, &r, &measured(t, theta));

        let e = r.theta - theta;
        for i in 0..2 {
            applied[i].update(u_applied[i], e[i]);
            naive[i].update(u_naive[i], e[i]);
        }
        let z = [applied[0].z(), applied[1].z()];
        let theta_dot = last_theta.map_or(Vector2::zeros(), |q| (theta - q) / h);
        last_theta = Some(theta);
        let v = Vector2::from_fn(|i, _| {
            let wc = gains.omega_c[i];
            (wc * wc * z[i][0] + 2.0 * wc * z[i][1] + z[i][2]) / gains.b0[i]
        });
        let m: Matrix2<f64> = p.mass_matrix(&theta);
        let model_terms =
            m * r.theta_ddot + p.coriolis_times(&theta, &theta_dot, &theta_dot) + p.gravity(&theta);
        let raw = model_terms + m * b.component_mul(&v);
        let sat = Vector2::from_fn(|i, _| raw[i].clamp(-effort[i], effort[i]));
        assert!(
            (tau - sat).norm() < 1e-9,
            "t = {t}: τ {tau:?}, replica {sat:?}"
        );
        let really = sat * clip;
        if clip != 1.0 {
            ctrl.applied(really);
        }
        if really != raw {
            limited += 1;
        }
        let bv = m.try_inverse().unwrap() * (really - model_terms);
        u_applied = -bv.component_div(&b);
        u_naive = -v;
        for i in 0..2 {
            let dz = (ctrl.leso()[i].z() - applied[i].z()).norm();
            assert!(
                dz < 1e-6 * (1.0 + applied[i].z().norm()),
                "t = {t}, joint {i}: LESO state differs by {dz}"
            );
            naive_gap = naive_gap.max((ctrl.leso()[i].z() - naive[i].z()).norm());
        }
    }
    (limited, naive_gap)
}

/// Saturation at low effort limits (4 and 3 N·m).
#[test]
fn a_saturated_torque_feeds_the_applied_input_to_the_leso() {
    let (saturated, naive_gap) = leso_replica([4.0, 3.0], 1.0);
    assert!(saturated > 100, "only {saturated} of 300 samples saturated");
    // The replica can tell the two apart: fed −v, the observer winds up.
    assert!(
        naive_gap > 1.0,
        "feeding −v would make no difference: {naive_gap}"
    );
}

/// A torque clipped after the controller (half of it applied, as under the
/// soft-start envelope), reported through `Controller::applied`.
#[test]
fn a_torque_clipped_after_the_controller_feeds_the_applied_input_to_the_leso() {
    let (clipped, naive_gap) = leso_replica([60.0, 60.0], 0.5);
    assert_eq!(clipped, 300);
    assert!(
        naive_gap > 1.0,
        "feeding −v would make no difference: {naive_gap}"
    );
}

/// PID anti-windup: while the output saturates, the integral is held, so a
/// long saturated stretch leaves no wound-up integral behind. Without it the
/// integral reaches its clamp (0.2 rad·s) and Ki·0.2 = 40 N·m stays on the
/// output after the error has gone.
#[test]
fn pid_integral_is_held_while_the_output_saturates() {
    let gains = PidGains::default();
    let h = 0.01;
    let mut pid = Pid::new(gains, h, [10.0, 10.0]);
    let theta = Vector2::new(0.0, -0.3);
    // 2 s at a 0.1 rad error: Kp e = 40 / 15 N·m > 10, saturated all along.
    for k in 0..200 {
        let t = k as f64 * h;
        let tau = pid.update(
            h,
            &at_rest(theta + Vector2::new(0.1, 0.1)),
            &measured(t, theta),
        );
        assert_eq!(tau, Vector2::new(10.0, 10.0), "t = {t}");
    }
    // Then a 1 mrad error: only Kp e + Ki e h is left.
    let t = 2.0;
    let e = 1e-3;
    let tau = pid.update(h, &at_rest(theta + Vector2::new(e, e)), &measured(t, theta));
    for i in 0..2 {
        let expected = gains.kp[i] * e + gains.ki[i] * e * h;
        assert!(
            (tau[i] - expected).abs() < 1e-9,
            "joint {i}: τ {} N·m after saturation, expected {expected} (no wound-up integral)",
            tau[i]
        );
    }
}

/// `tsc-aan-rbf`'s law (Wolbrecht et al. 2008's form): held at one error
/// with the reference still, its assistance settles where learning and
/// forgetting balance, γ τf s Σ φ² (the basis fixed, each weight a
/// geometric series); with the error gone it decays as exp(−t / τf).
#[test]
fn the_rbf_assistance_learns_a_steady_error_and_forgets_it() {
    use exo_testbed::control::{AanRbfParams, Controller, TscAanRbf};
    use exo_testbed::reference::RefSample;
    use nalgebra::Vector2;
    let p = AanRbfParams::default();
    let h = 0.01;
    let mut c = TscAanRbf::new(common::model().params, p, h, [1e6, 1e6]);
    let r = RefSample {
        theta: Vector2::new(0.2, -0.5),
        theta_dot: Vector2::zeros(),
        theta_ddot: Vector2::zeros(),
    };
    let e = Vector2::new(0.01, -0.02);
    let at = |theta: Vector2<f64>| measured(0.0, theta);
    // 40 τf: the geometric series is within e^-40 of its limit.
    let steps = (40.0 * p.forgetting_time[0] / h) as usize;
    for _ in 0..steps {
        c.update(h, &r, &at(r.theta - e));
    }
    let learned = c.assistance();
    // The discrete law's fixed point: w = γ φ s h / (1 − e^{−h/τf}), so
    // Φᵀâ = γ s h / (1 − e^{−h/τf}) Σ φ² (s = Λ e: the measurement
    // still), Σ φ² of the documented basis: 7 × 7 Gaussians on hip
    // −0.6…0.8 and knee −1.4…0.2 rad, each a spacing wide, normalised.
    let phi: Vec<f64> = (0..49)
        .map(|n| {
            let (sh, sk) = (1.4 / 6.0, 1.6 / 6.0);
            let dh = (r.theta[0] - (-0.6 + (n / 7) as f64 * sh)) / sh;
            let dk = (r.theta[1] - (-1.4 + (n % 7) as f64 * sk)) / sk;
            (-0.5 * (dh * dh + dk * dk)).exp()
        })
        .collect();
    let sum: f64 = phi.iter().sum();
    let phi_sq: f64 = phi.iter().map(|x| (x / sum).powi(2)).sum();
    let keep = (-h / p.forgetting_time[0]).exp();
    let want = |i: usize| p.gain[i] * p.lambda[i] * e[i] * h / (1.0 - keep) * phi_sq;
    assert!(
        (learned[0] - want(0)).abs() < 1e-9 * want(0).abs(),
        "{learned:?} against {}",
        want(0)
    );
    assert!(
        (learned[1] - want(1)).abs() < 1e-9 * want(1).abs(),
        "{learned:?} against {}",
        want(1)
    );
    assert!(learned[0] > 0.0 && learned[1] < 0.0, "{learned:?}");
    // The error gone (its first step learns from the encoder velocity's
    // jump, −e/h): from then on, one τf later, e^-1 of it.
    c.update(h, &r, &at(r.theta));
    let jumped = c.assistance();
    let tf = (p.forgetting_time[0] / h).round() as usize;
    for _ in 0..tf {
        c.update(h, &r, &at(r.theta));
    }
    let left = c.assistance();
    for i in 0..2 {
        let ratio = left[i] / jumped[i];
        assert!((ratio - (-1.0f64).exp()).abs() < 1e-9, "joint {i}: {ratio}");
    }
}
