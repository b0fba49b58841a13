//! `testbed validate`: the analytic model against the rapier model.

use crate::common;
use crate::common::testbed;

use std::process::Output;

fn report(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

fn figure(r: &serde_json::Value, name: &str) -> f64 {
    r["checks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap()["figure"]
        .as_f64()
        .unwrap()
}

#[test]
fn the_shipped_urdf_validates() {
    let dir = common::tmp("pass");
    let out = testbed(&["validate", "--json", "--out", dir.to_str().unwrap()]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let r = report(&out);
    // The bounds, independent of the (tighter) defaults.
    assert!(figure(&r, "mass_matrix") < 0.01);
    assert!(figure(&r, "gravity") < 0.01);
    assert!(figure(&r, "passive_swing") < 0.01);
    for f in [
        "validate.json",
        "passive-swing.csv",
        "multisine.csv",
        "passive-swing.png",
    ] {
        assert!(
            std::fs::metadata(dir.join(f))
                .map(|m| m.len() > 100)
                .unwrap_or(false),
            "{f}"
        );
    }
    let csv = std::fs::read_to_string(dir.join("passive-swing.csv")).unwrap();
    assert_eq!(
        csv.lines().next().unwrap(),
        "t,analytic_hip,analytic_knee,rapier_hip,rapier_knee"
    );
    assert_eq!(csv.lines().count(), 202, "2 s at 10 ms plus header");
    let png = std::fs::read(dir.join("passive-swing.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn a_wrong_thigh_mass_fails_m_and_g() {
    let p = common::model().params;
    let dir = common::tmp("wrong");
    let params = dir.join("params.toml");
    std::fs::write(
        &params,
        format!(
            "m1 = {}\nm2 = {}\nl1 = {}\nl2 = {}\nd1 = {}\nd2 = {}\ni1 = {}\ni2 = {}\n",
            p.m1 * 1.1,
            p.m2,
            p.l1,
            p.l2,
            p.d1,
            p.d2,
            p.i1,
            p.i2
        ),
    )
    .unwrap();
    let out = testbed(&["validate", "--params", params.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    let failed = text
        .lines()
        .find(|l| l.starts_with("FAILED:"))
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        failed.contains("mass_matrix") && failed.contains("gravity"),
        "{failed}"
    );
    // The same numbers as the URDF's own derivation pass.
    std::fs::write(
        &params,
        format!(
            "m1 = {}\nm2 = {}\nl1 = {}\nl2 = {}\nd1 = {}\nd2 = {}\ni1 = {}\ni2 = {}\n",
            p.m1, p.m2, p.l1, p.l2, p.d1, p.d2, p.i1, p.i2
        ),
    )
    .unwrap();
    assert_eq!(
        testbed(&["validate", "--params", params.to_str().unwrap()])
            .status
            .code(),
        Some(0)
    );
}

#[test]
fn compared_terms_have_the_documented_signs_and_units() {
    let r = report(&testbed(&["validate", "--json"]));
    let samples = r["samples"].as_array().unwrap();
    assert!(!samples.is_empty());
    for s in samples {
        let q: Vec<f64> = s["theta"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let get = |k: &str, i: usize| s[k][i].as_f64().unwrap();
        // M in kg·m²: positive diagonal, about 0.5–1.5 at the hip, 0.5 at the knee.
        for side in ["m_analytic", "m_rapier"] {
            assert!(get(side, 0) > 0.3 && get(side, 0) < 3.0, "{side} {s}");
            assert!(get(side, 3) > 0.1 && get(side, 3) < 1.0, "{side} {s}");
            assert!(
                (get(side, 1) - get(side, 2)).abs() < 1e-4 * get(side, 0),
                "{side} symmetric"
            );
        }
        // G in N·m, as ∂V/∂θ: a flexed hip (θ1 > 0) is pulled back, so the
        // holding torque is positive; the knee's G has the sign of θ1 + θ2.
        for side in ["g_analytic", "g_rapier"] {
            if q[0] > 0.05 && q[0] + q[1] > 0.05 {
                assert!(get(side, 0) > 1.0, "{side} {s}");
            }
            assert_eq!(get(side, 1).signum(), (q[0] + q[1]).signum(), "{side} {s}");
        }
        // C·θ̇ in N·m: both sides agree in sign.
        for i in 0..2 {
            let (a, b) = (get("c_analytic", i), get("c_rapier", i));
            if a.abs() > 0.1 {
                assert_eq!(a.signum(), b.signum(), "{s}");
            }
        }
    }
}

#[test]
fn bad_validate_input_exits_2() {
    let out = testbed(&["validate", "--tolerance", "gravty=0.1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("gravty"));
    let dir = common::tmp("bad");
    let params = dir.join("p.toml");
    std::fs::write(&params, "m1 = 1\n").unwrap();
    let out = testbed(&["validate", "--params", params.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("p.toml"));
}

#[test]
fn a_zero_torque_scenario_swings_from_its_initial_state() {
    let dir = common::tmp("zero");
    let sc = dir.join("swing.toml");
    std::fs::write(
        &sc,
        // A passive swing from here passes the URDF's 3.1 rad/s: the
        // monitor is off for this validation run.
        "controllers = [\"zero\"]\n[initial_state]\ntheta = [0.4, -0.6]\ntheta_dot = [0.0, 0.0]\n[safety]\nenabled = false\nsoft_start = 0.0\nsoft_stop = 0.0\n",
    )
    .unwrap();
    let out_dir = dir.join("out");
    let out = testbed(&[
        "run",
        "--scenario",
        sc.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    common::ok(&out);
    let csv = std::fs::read_to_string(out_dir.join("run-zero.csv")).unwrap();
    let first: Vec<f64> = csv
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!(
        (first[3] - 0.4).abs() < 1e-9 && (first[4] + 0.6).abs() < 1e-9,
        "starts at the initial state"
    );
    assert!(first[7] == 0.0 && first[8] == 0.0, "zero torque");
}
