//! The LESO, eq. (12)-(15), on a double integrator.

use exo_testbed::control::Discretisation;
use exo_testbed::control::Leso;

/// Simulates ë = d + b0·u exactly between samples (u held), with the
/// LADRC law u = −(kLp z1 + kLd z2 + z3)/b0 closing the loop. Returns
/// (t, z3) at every sample.
fn run(disc: Discretisation, h: f64, omega_o: f64, d: f64, t_end: f64) -> Vec<(f64, f64)> {
    let b0 = 5.0;
    let wc = omega_o / 3.0;
    let mut leso = Leso::new(omega_o, b0, h, disc);
    let (mut e, mut ed) = (0.05, 0.0);
    let mut u = 0.0;
    let mut out = vec![];
    let n = (t_end / h).round() as usize;
    for k in 0..n {
        leso.update(u, e);
        let z = leso.z();
        out.push((k as f64 * h, z[2]));
        u = -(wc * wc * z[0] + 2.0 * wc * z[1] + z[2]) / b0;
        let acc = d + b0 * u;
        e += ed * h + 0.5 * acc * h * h;
        ed += acc * h;
    }
    out
}

#[test]
fn gains_are_omega_o_optimised() {
    let l = Leso::gains(60.0);
    assert_eq!((l[0], l[1], l[2]), (180.0, 10800.0, 216000.0));
    // All three poles of Ae at −ωo.
    let (ae, _) = Leso::continuous(60.0, 5.0);
    let shifted = ae + nalgebra::Matrix3::identity() * 60.0;
    assert!((shifted * shifted * shifted).abs().max() < 1e-6);
}

#[test]
fn z3_converges_to_a_constant_disturbance_within_10_over_omega_o() {
    for &(omega_o, h) in &[(60.0, 1e-3), (60.0, 1e-4), (30.0, 1e-3)] {
        let d = 7.0;
        let trace = run(Discretisation::Zoh, h, omega_o, d, 1.0);
        let worst = trace
            .iter()
            .filter(|(t, _)| *t >= 10.0 / omega_o)
            .map(|(_, z3)| (z3 - d).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= 0.02 * d,
            "ωo {omega_o}, h {h}: |z3 − d| up to {worst} after 10/ωo"
        );
        // And it has not converged at 2/ωo: the check can fail.
        let early = trace.iter().find(|(t, _)| *t >= 2.0 / omega_o).unwrap().1;
        assert!((early - d).abs() > 0.02 * d, "suspiciously fast: {early}");
    }
}

#[test]
fn zoh_and_euler_agree_as_the_step_shrinks() {
    let d = 7.0;
    let gap = |h: f64| {
        let a = run(Discretisation::Zoh, h, 60.0, d, 0.5);
        let b = run(Discretisation::Euler, h, 60.0, d, 0.5);
        a.iter()
            .zip(&b)
            .map(|(x, y)| (x.1 - y.1).abs())
            .fold(0.0, f64::max)
    };
    let (g3, g4) = (gap(1e-3), gap(1e-4));
    assert!(g4 < 0.01 * d, "ZOH vs Euler at h = 1e-4: {g4}");
    assert!(g4 < g3 / 5.0, "the gap should shrink with h: {g3} -> {g4}");
}

/// An observer whose bandwidth sweeps 80 → 20 → 80 rad/s at 20 rad/s²
/// (`tsc-ladrc-aan`'s default rate, under its stability bound
/// 0.061 × 20² = 24.4 rad/s²), retuned every 10 ms sample with its
/// estimate kept, still holds a constant disturbance: z3 within 2 % of d
/// once settled, the loop's error within 1 mrad. Rebuilt instead (the
/// estimate dropped at each change), it does not.
#[test]
fn a_bandwidth_varying_under_the_rate_bound_keeps_the_estimate() {
    let (h, b0, d) = (0.01, 5.0, 7.0);
    assert!(20.0 < Leso::rate_bound() * 20.0 * 20.0);
    let sweep = |rebuild: bool| {
        let mut w = 80.0;
        let mut leso = Leso::new(w, b0, h, Discretisation::Zoh);
        let (mut e, mut ed, mut u) = (0.05, 0.0, 0.0);
        let mut falling = true;
        let mut worst: (f64, f64) = (0.0, 0.0);
        for k in 0..1200 {
            leso.update(u, e);
            let z = leso.z();
            if k as f64 * h >= 1.0 {
                worst = (worst.0.max((z[2] - d).abs()), worst.1.max(e.abs()));
            }
            let wc = w / 3.0;
            u = -(wc * wc * z[0] + 2.0 * wc * z[1] + z[2]) / b0;
            let acc = d + b0 * u;
            e += ed * h + 0.5 * acc * h * h;
            ed += acc * h;
            w += if falling { -20.0 * h } else { 20.0 * h };
            if w <= 20.0 || w >= 80.0 {
                falling = !falling;
                w = w.clamp(20.0, 80.0);
            }
            if rebuild {
                leso = Leso::new(w, b0, h, Discretisation::Zoh);
            } else {
                leso.retune(w, b0, h, Discretisation::Zoh);
            }
        }
        worst
    };
    let kept = sweep(false);
    assert!(kept.0 <= 0.02 * d, "|z3 − d| up to {}", kept.0);
    assert!(kept.1 <= 1e-3, "|e| up to {}", kept.1);
    let dropped = sweep(true);
    assert!(
        dropped.0 > 0.5 * d,
        "rebuilt: |z3 − d| only up to {}",
        dropped.0
    );
}

/// An interval other than h is discretised for itself (a late sample, a
/// dropped tick: `Leso::update_over`): under ZOH with u and e held, one
/// step over 2h is two steps of h and two steps of h/2 are one of h (the
/// matrix exponential's semigroup), to rounding; Euler cuts a long
/// interval into steps of at most h; the open-loop prediction is exact
/// for any interval.
#[test]
fn the_observer_steps_the_time_that_passed() {
    use exo_testbed::control::Discretisation;
    use exo_testbed::control::Leso;
    let (h, b0, wo) = (0.01, 5.0, 60.0);
    let start = |d| {
        let mut l = Leso::new(wo, b0, h, d);
        l.update(0.0, 0.02);
        l.update(1.5, 0.015);
        l
    };
    let close = |a: &Leso, b: &Leso| {
        let d = (a.z() - b.z()).abs().max();
        assert!(
            d <= 1e-9 * (1.0 + b.z().abs().max()),
            "{:?} against {:?}",
            a.z(),
            b.z()
        );
    };
    for d in [Discretisation::Zoh, Discretisation::Euler] {
        let (mut once, mut twice) = (start(d), start(d));
        once.update_over(2.0 * h, 0.7, 0.01);
        twice.update(0.7, 0.01);
        twice.update(0.7, 0.01);
        close(&once, &twice);
        let (mut open, mut steps) = (start(d), start(d));
        open.predict_over(3.0 * h, 0.4);
        for _ in 0..3 {
            steps.predict(0.4);
        }
        close(&open, &steps);
    }
    let (mut halves, mut whole) = (start(Discretisation::Zoh), start(Discretisation::Zoh));
    halves.update_over(h / 2.0, 0.7, 0.01);
    halves.update_over(h / 2.0, 0.7, 0.01);
    whole.update(0.7, 0.01);
    close(&halves, &whole);
    // And it is not the on-grid step: 3.7 ms is not 10 ms.
    let (mut short, grid) = (start(Discretisation::Zoh), {
        let mut g = start(Discretisation::Zoh);
        g.update(0.7, 0.01);
        g
    });
    short.update_over(0.0037, 0.7, 0.01);
    assert!((short.z() - grid.z()).abs().max() > 1e-3);
}
