//! Identification: the regressor against the model, excitation, recovery
//! of known parameters from simulated logs (noise and quantisation on),
//! through the rig's log format, refusal of a log that cannot identify,
//! and `validate --against` passing the right model and failing wrong ones.

use crate::common;

use exo_testbed::identify::{identify, Options, RunLog};
use exo_testbed::model::{
    base_params, consistent_params, regressor, winter_segments, BaseParams, Dynamics,
    TwoLinkParams, BASE_NAMES, BASE_PARAMS,
};
use exo_testbed::reference::{Excitation, ExcitationSpec};
use exo_testbed::scenario::{ControllerName, Friction, Scenario};
use exo_testbed::setup::plant_model;
use exo_testbed::summary;
use exo_testbed::validate::{against, AgainstOptions, ReplayModel};
use nalgebra::Vector2;

/// The run CSV of the scenario's TSC-LADRC run, as `testbed run` writes it.
fn log_of(sc: &Scenario) -> RunLog {
    let runs = common::run(sc, &[ControllerName::TSC_LADRC]);
    assert!(runs[0].stop.is_none(), "the excitation run completes");
    RunLog::parse(&summary::csv(&runs[0]), &sc.name).expect("a run CSV parses")
}

/// [`log_of`] the shipped `identify-rapier` scenario, run once for the
/// tests that read it unchanged: the run is deterministic (the plant, and
/// the sensors' seeded noise), so each would compute the same log.
fn identify_rapier_log() -> RunLog {
    static LOG: std::sync::OnceLock<RunLog> = std::sync::OnceLock::new();
    LOG.get_or_init(|| log_of(&common::scenario("identify-rapier")))
        .clone()
}

/// π of the scenario's plant.
fn truth(sc: &Scenario) -> BaseParams {
    let (p, f) = plant_model(sc, &common::model());
    base_params(&p, &f)
}

fn assert_recovers(
    log: &RunLog,
    truth: &BaseParams,
    what: &str,
) -> exo_testbed::identify::Identification {
    let opts = Options::default();
    let id = identify(
        std::slice::from_ref(log),
        &common::model().params,
        "urdf",
        &opts,
    )
    .unwrap_or_else(|e| panic!("{what}: {e}"));
    for j in 0..BASE_PARAMS {
        let tol = id.tolerance(j, truth[j]);
        let err = (id.fit.estimate[j] - truth[j]).abs();
        assert!(
            err <= tol,
            "{what}: {} = {:.5} (SE {:.1e}), truth {:.5}: off by {err:.2e} > {tol:.2e}",
            BASE_NAMES[j],
            id.fit.estimate[j],
            id.fit.se[j],
            truth[j]
        );
    }
    id
}

#[test]
fn the_regressor_is_the_model_with_armature_and_friction() {
    // Centres of mass off the lines too: the model's offset terms against
    // the regressor's my columns, derived apart.
    let p = TwoLinkParams {
        armature: [0.02, 0.05],
        e1: 0.02,
        e2: 0.05,
        ..common::model().params
    };
    let f = Friction {
        viscous: [0.3, 0.2],
        coulomb: [0.4, 0.25],
    };
    let pi = base_params(&p, &f);
    for k in 0..50 {
        let x = k as f64;
        let q = Vector2::new((0.7 * x).sin(), -0.6 + 0.5 * (1.3 * x).cos());
        let qd = Vector2::new(2.0 * (0.9 * x).cos(), -1.5 * (0.4 * x).sin());
        let qdd = Vector2::new(5.0 * (1.1 * x).sin(), 4.0 * (0.3 * x).cos());
        let tau = p.mass_matrix(&q) * qdd
            + p.coriolis_matrix(&q, &qd) * qd
            + p.gravity(&q)
            + Vector2::from_fn(|i, _| f.viscous[i] * qd[i] + f.coulomb[i] * (qd[i] / 0.01).tanh());
        let y = regressor(p.l1, p.g, &q, &qd, &qdd) * pi;
        assert!((y - tau).abs().max() < 1e-12, "{y} vs {tau}");
    }
}

#[test]
fn a_centre_of_mass_off_the_line_is_the_my_columns() {
    // A shank whose centre of mass sits e forward of its line is the
    // two-link shank rotated by atan(e/d) about the knee, with d' = √(d²+e²):
    // its gravity torque at θ is the on-line model's at θ + atan(e/d).
    let p = common::model().params;
    let e = 0.05;
    let rot = (e / p.d2).atan();
    let on_line = TwoLinkParams {
        d2: p.d2.hypot(e),
        ..p
    };
    let mut pi = base_params(&p, &Friction::default());
    pi[5] = p.m2 * e;
    for k in 0..20 {
        let q = Vector2::new(0.1 * k as f64 - 1.0, -0.05 * k as f64);
        let z = Vector2::zeros();
        let y = regressor(p.l1, p.g, &q, &z, &z) * pi;
        // Knee row: only the shank's gravity, about its rotated line.
        let g2 = p.m2 * p.g * on_line.d2 * (q[0] + q[1] + rot).sin();
        assert!((y[1] - g2).abs() < 1e-12, "{} vs {g2}", y[1]);
    }
}

#[test]
fn a_consistent_set_reproduces_the_base_parameters() {
    let p = TwoLinkParams {
        armature: [0.0, 0.03],
        e1: -0.01,
        e2: 0.03,
        ..common::model().params.scaled([1.2, 1.3], [1.1, 0.9])
    };
    let f = Friction {
        viscous: [0.3, 0.2],
        coulomb: [0.4, 0.25],
    };
    let pi = base_params(&p, &f);
    let (q, g, moved) = consistent_params(&pi, &common::model().params);
    assert!(moved.is_empty());
    assert_eq!(g, f);
    let back = base_params(&q, &g);
    assert!((back - pi).abs().max() < 1e-12, "{back} vs {pi}");
}

#[test]
fn the_excitation_keeps_its_bounds_and_the_shipped_one_is_what_excite_writes() {
    let model = common::model();
    let spec = ExcitationSpec {
        period: 10.0,
        harmonics: 5,
        lower: [-0.4, -1.2],
        upper: [0.7, 0.0],
        max_velocity: [1.5, 1.5],
        max_torque: [30.0, 30.0],
        params: model.params,
        // The bounds hold at any iteration count; 100 give cond 3.25 (300
        // gave 3.07), against the 10 checked below.
        iterations: 100,
    };
    let e = Excitation::design(&spec).expect("designs");
    for k in 0..=2000 {
        let (q, qd, _) = e.sample(10.0 * k as f64 / 2000.0);
        for j in 0..2 {
            // 4000 points per period bound it to 1.3e-4 of an amplitude.
            assert!(
                q[j] >= spec.lower[j] - 1e-4 && q[j] <= spec.upper[j] + 1e-4,
                "{q}"
            );
            assert!(qd[j].abs() <= spec.max_velocity[j] * 1.001, "{qd}");
        }
    }
    assert!(e.cond < 10.0, "cond {}", e.cond);
    // The shipped excitation is `testbed excite`'s default output.
    let dir = common::tmp("excite");
    let out = dir.join("excitation.csv");
    common::ok(&common::testbed(&[
        "excite",
        "--out",
        out.to_str().unwrap(),
    ]));
    let written = std::fs::read_to_string(&out).unwrap();
    let shipped = std::fs::read_to_string(common::repo("scenarios/excitation.csv")).unwrap();
    let numbers = |text: &str| -> Vec<f64> {
        text.lines()
            .skip(1)
            .flat_map(|l| {
                l.split(',')
                    .map(|c| c.parse::<f64>().unwrap())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let (w, s) = (numbers(&written), numbers(&shipped));
    assert_eq!(
        w.len(),
        s.len(),
        "scenarios/excitation.csv is not what `testbed excite` writes"
    );
    let off = w
        .iter()
        .zip(&s)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        off < 1e-6,
        "scenarios/excitation.csv differs from `testbed excite` by {off} rad"
    );
    let rows: Vec<&str> = shipped.lines().collect();
    let cells = |l: &str| l.split(',').skip(1).map(str::to_string).collect::<Vec<_>>();
    assert_eq!(
        cells(rows[1]),
        cells(rows[rows.len() - 1]),
        "one closed period"
    );
}

#[test]
fn the_rapier_plant_is_recovered_with_noise_and_quantisation() {
    let sc = common::scenario("identify-rapier");
    assert!(sc.sensors.noise_std[0] > 0.0 && sc.sensors.counts_per_rev > 0);
    let truth = truth(&sc);
    let id = assert_recovers(&identify_rapier_log(), &truth, "rapier");
    assert!(id.fit.cond < 10.0, "cond {}", id.fit.cond);
}

#[test]
fn the_subject_shows_as_its_limb_and_its_foot_forward_of_the_ankle() {
    let sc = common::scenario("identify-subject");
    let h = sc.human.expect("a subject");
    let mut truth = truth(&sc);
    // The foot's centre of mass forward of the ankle: the shank's my2, and
    // its e² in zz2, which the two-link lumping leaves out.
    let foot = winter_segments(h.mass_kg, h.height_m)[2];
    truth[5] = foot.mass * foot.com_forward;
    truth[1] += foot.mass * foot.com_forward.powi(2);
    let id = assert_recovers(&log_of(&sc), &truth, "subject");
    let bare = self::truth(&common::scenario("identify-rapier"));
    // The limb's share is most of the thigh's gravity moment.
    assert!(id.fit.estimate[2] - bare[2] > 2.0, "{}", id.fit.estimate[2]);
}

#[test]
fn a_log_that_does_not_excite_is_refused_naming_what_it_cannot_tell() {
    // The knee held still: its columns are zero or constant.
    let mut sc = common::scenario("identify-rapier");
    sc.time.duration = Some(12.0);
    let mut log = log_of(&sc);
    for th in &mut log.theta {
        th[1] = -0.3;
    }
    let e = identify(
        &[log.clone()],
        &common::model().params,
        "urdf",
        &Options::default(),
    )
    .expect_err("a still knee cannot identify the knee");
    let msg = e.to_string();
    assert!(
        msg.starts_with("not exciting: the knee does not move"),
        "{msg}"
    );
    assert!(msg.contains("ja2, fv2, fc2"), "{msg}");
    // Both joints on one small sinusoid: θ̈ ∝ θ ≈ sin θ, so inertia and
    // gravity cannot be told apart.
    let p = common::model().params;
    let pi = base_params(&p, &Friction::default());
    let w = std::f64::consts::TAU * 0.3;
    let mut one = RunLog::default();
    for k in 0..3000 {
        let t = 0.01 * k as f64;
        let q = Vector2::new(0.02 * (w * t).sin(), -0.3 + 0.02 * (w * t).sin());
        let qd = Vector2::new(0.02 * w * (w * t).cos(), 0.02 * w * (w * t).cos());
        let qdd = -w * w * (q - Vector2::new(0.0, -0.3));
        let tau = regressor(p.l1, p.g, &q, &qd, &qdd) * pi;
        one.t.push(t);
        one.theta.push(q.into());
        one.tau.push(tau.into());
        one.tau_hr.push([0.0; 2]);
    }
    let e = identify(&[one], &p, "urdf", &Options::default()).expect_err("one sinusoid");
    let msg = e.to_string();
    assert!(msg.starts_with("not exciting: cond(Y) = "), "{msg}");
    assert!(
        msg.contains("cannot tell apart") && msg.contains('·'),
        "{msg}"
    );
    // Too short.
    log.t.truncate(150);
    log.theta.truncate(150);
    log.tau.truncate(150);
    log.tau_hr.truncate(150);
    let name = log.source.clone();
    let e = identify(&[log], &common::model().params, "urdf", &Options::default())
        .expect_err("too short");
    assert!(
        e.to_string().starts_with(&format!("{name}: too short: ")),
        "{e}"
    );
}

#[test]
fn validate_against_passes_the_plant_and_fails_a_heavier_thigh_or_doubled_friction() {
    let sc = common::scenario("identify-rapier");
    let model = common::model();
    let opts = AgainstOptions::default();
    let same = against(
        &identify_rapier_log(),
        &sc,
        &model,
        &ReplayModel::Scenario,
        &opts,
    )
    .unwrap();
    assert!(same.pass(), "{}", same.table());
    let mut heavy = sc.clone();
    heavy.plant.mass_scale[0] *= 1.1;
    let mut rough = sc.clone();
    rough.plant.friction.viscous = rough.plant.friction.viscous.map(|v| 2.0 * v);
    rough.plant.friction.coulomb = rough.plant.friction.coulomb.map(|v| 2.0 * v);
    for (what, plant, param) in [
        ("heavier thigh", &heavy, 2),
        ("doubled friction", &rough, 7),
    ] {
        let log = log_of(plant);
        let r = against(&log, &sc, &model, &ReplayModel::Scenario, &opts).unwrap();
        assert!(!r.pass(), "{what}: {}", r.table());
        // ... and identify finds the change.
        let id = identify(&[log], &model.params, "urdf", &Options::default()).unwrap();
        let (was, now) = (truth(&sc)[param], truth(plant)[param]);
        let found = id.fit.estimate[param];
        let tol = id.tolerance(param, now);
        assert!(
            (found - now).abs() <= tol && (found - was).abs() > 3.0 * tol,
            "{what}: {} = {found}, plant {now}, model {was}, tolerance {tol}",
            BASE_NAMES[param]
        );
    }
}

#[test]
fn identified_toml_reads_back_as_params_and_as_a_scenarios_model() {
    let model = common::model();
    let id = identify(
        &[identify_rapier_log()],
        &model.params,
        "urdf",
        &Options::default(),
    )
    .unwrap();
    let dir = common::tmp("identified");
    let file = dir.join("identified.toml");
    std::fs::write(&file, id.to_toml()).unwrap();
    let (p, f) = exo_testbed::model::model_from_file(&file).expect("identified.toml reads");
    let back = base_params(&p, &f);
    for j in [0, 1, 2, 3, 6, 7, 8, 9, 10] {
        assert!(
            (back[j] - id.fit.estimate[j]).abs() < 1e-5,
            "{}: {} vs {}",
            BASE_NAMES[j],
            back[j],
            id.fit.estimate[j]
        );
    }
    // As the controllers' model of a scenario.
    let text = "[model]\nparams = \"identified.toml\"\n";
    std::fs::write(dir.join("sc.toml"), text).unwrap();
    let with = Scenario::from_file(&dir.join("sc.toml")).unwrap();
    let nominal = exo_testbed::setup::nominal_model(&with, &model).unwrap();
    assert_eq!(nominal, p);
    let runs = common::run(&with, &[ControllerName::TSC_LADRC]);
    assert!(runs[0].stop.is_none());
    // A missing file is named.
    std::fs::write(dir.join("bad.toml"), "[model]\nparams = \"nope.toml\"\n").unwrap();
    let bad = Scenario::from_file(&dir.join("bad.toml")).unwrap();
    let e = exo_testbed::setup::nominal_model(&bad, &model).unwrap_err();
    assert!(e.to_string().contains("nope.toml"), "{e}");
}

/// The identification loop closes on every plant: `run` of the excitation
/// (the shipped `scenarios/excitation.csv`, which `testbed excite` writes:
/// see above) → `identify` → `validate --params identified.toml --against
/// RUN.csv` exits 0, and identified.toml reads back as a scenario's
/// `[model] params`. On the bare exo with no friction at all the
/// unconstrained fit's friction is slightly negative (−0.00882 / −0.00492
/// N·m·s/rad): identify holds it at 0, says so and what it costs, and the
/// file reads back (it was refused: "friction.viscous: must be finite
/// numbers >= 0"). With the subject rigidly attached the foot sits
/// forward of the ankle (`my2`), which identified.toml now carries as e2.
#[test]
fn identified_toml_closes_the_loop_on_a_frictionless_exo_and_with_the_subject() {
    use crate::common::{ok, testbed};
    let dir = common::tmp("id-loop");
    std::fs::copy(
        common::repo("scenarios/excitation.csv"),
        dir.join("excitation.csv"),
    )
    .unwrap();
    let subject = std::fs::read_to_string(common::repo("scenarios/identify-subject.toml")).unwrap();
    let bare = "name = \"bare\"\ncontrollers = [\"tsc-ladrc\"]\n\
        [reference]\nfile = \"excitation.csv\"\nunits = \"rad\"\nperiod = 10.0\ncycles = 3\nharmonics = 8\n\
        [plant]\nkind = \"rapier\"\nmass_scale = [1.0, 1.0]\n\
        [disturbance]\nload = \"none\"\ninteraction = { amplitude = [0.0, 0.0], frequency_hz = 0.1 }\n\
        [ankle]\nlocked = true\n[contact]\nenabled = false\n";
    for (name, text, held) in [("bare", bare, true), ("subject", &subject[..], false)] {
        let d = |p: &str| dir.join(format!("{name}-{p}")).display().to_string();
        let sc = d("scenario.toml");
        std::fs::write(&sc, text).unwrap();
        ok(&testbed(&[
            "run",
            "--scenario",
            &sc,
            "--no-record",
            "--out",
            &d("run"),
        ]));
        let log = format!("{}/run-tsc-ladrc.csv", d("run"));
        let printed = ok(&testbed(&["identify", &log, "--out", &d("id")]));
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(format!("{}/identify.json", d("id"))).unwrap(),
        )
        .unwrap();
        let at_bound: Vec<&str> = json["at_bound"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v["name"].as_str().unwrap())
            .collect();
        if held {
            assert!(
                at_bound.contains(&"fv1") && at_bound.contains(&"fv2"),
                "{name}: {at_bound:?}\n{printed}"
            );
            assert!(
                printed.contains("held at 0, as a friction or an armature cannot be negative: fv1"),
                "{printed}"
            );
            let keys: Vec<&String> = json["at_bound"][0].as_object().unwrap().keys().collect();
            assert_eq!(
                keys,
                ["name", "unconstrained"],
                "docs/validation.md's at_bound entries"
            );
            let unconstrained = json["at_bound"][0]["unconstrained"].as_f64().unwrap();
            assert!(unconstrained < 0.0, "{name}: {json}");
        } else {
            assert!(at_bound.is_empty(), "{name}: {at_bound:?}");
        }
        let params = format!("{}/identified.toml", d("id"));
        let out = testbed(&[
            "validate",
            "--params",
            &params,
            "--against",
            &log,
            "--scenario",
            &sc,
        ]);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{name}: {}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        // As a scenario's [model] params: a short run with it as the
        // controllers' model.
        let with_model = d("with-model.toml");
        std::fs::write(
            &with_model,
            format!(
                "{text}\n[time]\nduration = 1.0\n\n[model]\nparams = \"{}\"\n",
                params
            ),
        )
        .unwrap();
        ok(&testbed(&["run", "--scenario", &with_model, "--no-record"]));
    }
}
