//! The analytic model, eq. (1)-(5), and its derivation from the URDF.

use crate::common;

use exo_testbed::model::{Dynamics, ExoModel, TwoLinkParams};
use nalgebra::{Matrix2, Vector2};

fn params() -> TwoLinkParams {
    common::model().params
}

/// The paper's parameters, and the same with both centres of mass off
/// their links' lines (e1, e2: what `testbed identify` finds with a foot
/// forward of the ankle), so that the offsets' terms are checked too.
fn both() -> [TwoLinkParams; 2] {
    [
        params(),
        TwoLinkParams {
            e1: 0.02,
            e2: 0.05,
            ..params()
        },
    ]
}

fn grid() -> impl Iterator<Item = Vector2<f64>> {
    (0..=12).flat_map(|i| {
        (0..=12).map(move |j| Vector2::new(-1.5 + 0.25 * i as f64, -2.5 + 0.4 * j as f64))
    })
}

#[test]
fn urdf_gives_the_paper_parameters_with_the_foot_lumped() {
    let p = params();
    assert_eq!(p.m1, 2.582);
    assert!((p.l1 - 0.390).abs() < 1e-12 && (p.l2 - 0.464).abs() < 1e-12);
    assert!((p.d1 - 0.328).abs() < 1e-12);
    // Shank 3.192 kg at 0.355 m plus foot 0.15 kg at 0.464 + 0.04 m.
    let (ms, mf, ds, df): (f64, f64, f64, f64) = (3.192, 0.15, 0.355, 0.504);
    let m2 = ms + mf;
    let d2 = (ms * ds + mf * df) / m2;
    let i2 = 0.050 + ms * (ds - d2).powi(2) + 0.0006 + mf * (df - d2).powi(2);
    assert!((p.m2 - m2).abs() < 1e-12, "m2 {}", p.m2);
    assert!((p.d2 - d2).abs() < 1e-12, "d2 {}", p.d2);
    assert!((p.i2 - i2).abs() < 1e-12, "i2 {} vs {}", p.i2, i2);
    assert!((p.i1 - 0.030).abs() < 1e-12);
}

/// The binary embeds `urdf/exo.urdf` (`include_str!`): the text is the
/// file's, byte for byte, so an edit of the file reaches the binary. And the
/// comparison of derived models is sharp enough to notice a changed number.
#[test]
fn the_embedded_urdf_is_the_shipped_file_and_a_change_is_detected() {
    let file = std::fs::read_to_string(common::repo("urdf/exo.urdf")).unwrap();
    assert_eq!(exo_testbed::model::EMBEDDED_URDF, file);
    assert_eq!(ExoModel::embedded().unwrap().params, params());
    let thigh_mass = r#"<mass value="2.582"/>"#;
    assert_eq!(file.matches(thigh_mass).count(), 1);
    let changed = file.replace(thigh_mass, r#"<mass value="2.583"/>"#);
    let edited = ExoModel::from_urdf_str(&changed, "edited").unwrap();
    assert_ne!(edited.params, params());
    assert!((edited.params.m1 - params().m1 - 0.001).abs() < 1e-12);
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for p in both() {
        let p = &p;
        for q in grid() {
            let m = p.mass_matrix(&q);
            assert_eq!(m[(0, 1)], m[(1, 0)]);
            let eig = m.symmetric_eigen().eigenvalues;
            assert!(
                eig.min() > 1e-3,
                "M not positive-definite at {q:?}: {eig:?}"
            );
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential() {
    for p in both() {
        let p = &p;
        let h = 1e-6;
        for q in grid() {
            let g = p.gravity(&q);
            for i in 0..2 {
                let mut dq = Vector2::zeros();
                dq[i] = h;
                let fd =
                    (p.potential_energy(&(q + dq)) - p.potential_energy(&(q - dq))) / (2.0 * h);
                assert!(
                    (fd - g[i]).abs() < 1e-6,
                    "G[{i}] at {q:?}: {} vs fd {}",
                    g[i],
                    fd
                );
            }
        }
    }
}

#[test]
fn energy_balance_holds_along_a_driven_trajectory() {
    for p in both() {
        energy_balance(&p);
    }
}

fn energy_balance(p: &TwoLinkParams) {
    // dE/dt = θ̇ᵀτ: integrate the power with the trapezoid rule on a fine
    // RK4 trajectory and compare with the change of E = T + V.
    let tau = |t: f64| Vector2::new(3.0 * (2.0 * t).sin(), -2.0 * (3.0 * t).cos());
    let f = |t: f64, q: &Vector2<f64>, v: &Vector2<f64>| p.forward_dynamics(q, v, &tau(t));
    let (mut q, mut v) = (Vector2::new(0.3, -0.6), Vector2::new(1.0, -2.0));
    let energy =
        |q: &Vector2<f64>, v: &Vector2<f64>| p.kinetic_energy(q, v) + p.potential_energy(q);
    let e0 = energy(&q, &v);
    let h = 1e-4;
    let mut work = 0.0;
    let mut t = 0.0;
    let mut max_speed: f64 = 0.0;
    for _ in 0..30_000 {
        let pw0 = v.dot(&tau(t));
        let a1 = f(t, &q, &v);
        let a2 = f(t + h / 2.0, &(q + v * h / 2.0), &(v + a1 * h / 2.0));
        let v2 = v + a1 * h / 2.0;
        let v3 = v + a2 * h / 2.0;
        let a3 = f(t + h / 2.0, &(q + v2 * h / 2.0), &v3);
        let v4 = v + a3 * h;
        let a4 = f(t + h, &(q + v3 * h), &v4);
        q += (v + 2.0 * v2 + 2.0 * v3 + v4) * (h / 6.0);
        v += (a1 + 2.0 * a2 + 2.0 * a3 + a4) * (h / 6.0);
        t += h;
        work += 0.5 * h * (pw0 + v.dot(&tau(t)));
        max_speed = max_speed.max(v.norm());
    }
    let de = energy(&q, &v) - e0;
    assert!(
        max_speed > 3.0,
        "the trajectory should be lively, max |θ̇| {max_speed}"
    );
    assert!(
        (de - work).abs() < 1e-5 * (1.0 + work.abs()),
        "ΔE {de} vs work {work}"
    );
}

#[test]
fn paper_coriolis_matrix_is_not_christoffel_but_conserves_energy() {
    for p in both() {
        let p = &p;
        let mut max_skew_defect: f64 = 0.0;
        for q in grid() {
            let qd = Vector2::new(0.7, -1.3);
            let h = 1e-6;
            let mdot = (p.mass_matrix(&(q + qd * h)) - p.mass_matrix(&(q - qd * h))) / (2.0 * h);
            let n: Matrix2<f64> = mdot - 2.0 * p.coriolis_matrix(&q, &qd);
            // θ̇ᵀ(Ṁ − 2C)θ̇ = 0 always (power balance) ...
            assert!(qd.dot(&(n * qd)).abs() < 1e-6);
            // ... and C·θ̇ is the one the forward dynamics uses.
            let cq = p.coriolis_matrix(&q, &qd) * qd;
            assert!((cq - p.coriolis_times(&q, &qd, &qd)).norm() < 1e-12);
            max_skew_defect = max_skew_defect.max((n + n.transpose()).abs().max());
        }
        // ... but Ṁ − 2C is not skew-symmetric for eq. (4)'s factorisation.
        assert!(
            max_skew_defect > 0.1,
            "expected a non-skew Ṁ − 2C, got {max_skew_defect}"
        );
    }
}

#[test]
fn scaling_multiplies_masses_only() {
    let p = params();
    let s = p.scaled([1.2, 1.2], [1.0, 1.0]);
    assert!((s.m1 - 1.2 * p.m1).abs() < 1e-12 && (s.m2 - 1.2 * p.m2).abs() < 1e-12);
    assert_eq!(
        (s.l1, s.d1, s.d2, s.i1, s.i2),
        (p.l1, p.d1, p.d2, p.i1, p.i2)
    );
}
