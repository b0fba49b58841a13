//! The motor model against its closed forms (stall torque, no-load speed,
//! the electrical and mechanical time constants), the drive modes, and the
//! drive train in both plants.

use exo_testbed::plant::{MotorState, Simulation};
use exo_testbed::scenario::{
    ActuatorKind, ActuatorSpec, CommandReading, DriveMode, Motor, Scenario,
};

/// The 90 W EC 90 flat behind a 100:1 gear, η = 0.8, no gear friction, a
/// current limit the tests do not reach unless they say so.
fn motor(drive: DriveMode) -> Motor {
    let spec = ActuatorSpec {
        kind: ActuatorKind::Motor,
        motor: Some("ec90-flat-90w-24v".into()),
        gear_ratio: Some(100.0),
        efficiency: Some(0.8),
        current_limit: Some(1000.0),
        drive,
        command: CommandReading::Raw,
        ..ActuatorSpec::default()
    };
    spec.resolve().unwrap().unwrap()
}

/// A free joint of inertia `j` (kg·m²) driven by `m` at a constant command:
/// the speed after each of `n` steps of `h` s (semi-implicit Euler).
fn spin_up(m: Motor, j: f64, command: f64, h: f64, n: usize) -> Vec<f64> {
    let mut s = MotorState::new(m);
    let mut w = 0.0;
    (0..n)
        .map(|_| {
            let tau = s.step(command, w, true, h);
            w += tau / j * h;
            w
        })
        .collect()
}

#[test]
fn stall_torque_is_eta_n_kt_v_over_r() {
    let m = motor(DriveMode::Voltage);
    let mut s = MotorState::new(m);
    let v = 6.0;
    let mut tau = 0.0;
    for _ in 0..100 {
        tau = s.step(v, 0.0, true, 1e-3);
    }
    let want = m.efficiency * m.gear_ratio * m.torque_constant * v / m.resistance;
    assert!(((tau - want) / want).abs() < 1e-9, "{tau} vs {want} N·m");
    // The 24 V supply caps the voltage: 48 V asked gives the 24 V stall.
    let mut s = MotorState::new(m);
    for _ in 0..100 {
        tau = s.step(48.0, 0.0, true, 1e-3);
    }
    let at_supply = want * 24.0 / v;
    assert!(((tau - at_supply) / at_supply).abs() < 1e-9);
}

#[test]
fn no_load_speed_is_v_over_ke_n() {
    let m = motor(DriveMode::Voltage);
    let j = m.gear_ratio.powi(2) * m.rotor_inertia;
    let v = 12.0;
    let w = spin_up(m, j, v, 1e-4, 200_000);
    let want = v / (m.torque_constant * m.gear_ratio);
    let end = *w.last().unwrap();
    assert!(((end - want) / want).abs() < 1e-6, "{end} vs {want} rad/s");
}

#[test]
fn a_voltage_step_rises_with_the_electrical_time_constant() {
    let m = motor(DriveMode::Voltage);
    let tau_e = m.inductance / m.resistance;
    // Exact over any step: one 1 ms step (longer than L/R = 0.77 ms).
    let mut s = MotorState::new(m);
    let v = 2.0;
    s.step(v, 0.0, true, 1e-3);
    let i_ss = v / m.resistance;
    let want = i_ss * (1.0 - (-1e-3 / tau_e).exp());
    assert!(
        (s.current - want).abs() < 1e-12 * i_ss,
        "{} vs {want} A",
        s.current
    );
    // The 63.2 % point of the step response at fine steps is L/R.
    let mut s = MotorState::new(m);
    let h = 1e-6;
    let k = (0..10_000)
        .position(|_| {
            s.step(v, 0.0, true, h);
            s.current >= (1.0 - (-1f64).exp()) * i_ss
        })
        .unwrap();
    let t = (k + 1) as f64 * h;
    assert!(((t - tau_e) / tau_e).abs() < 2e-3, "{t} s vs L/R {tau_e} s");
}

#[test]
fn the_mechanical_time_constant_is_jr_r_over_eta_kt2() {
    let mut m = motor(DriveMode::Voltage);
    m.inductance = 0.0;
    let j = m.gear_ratio.powi(2) * m.rotor_inertia;
    let tau_m = m.rotor_inertia * m.resistance / (m.efficiency * m.torque_constant.powi(2));
    let v = 12.0;
    let h = tau_m / 20_000.0;
    let w = spin_up(m, j, v, h, 100_000);
    let w_nl = v / (m.torque_constant * m.gear_ratio);
    let k = w
        .iter()
        .position(|&x| x >= (1.0 - (-1f64).exp()) * w_nl)
        .unwrap();
    let t = (k + 1) as f64 * h;
    assert!(((t - tau_m) / tau_m).abs() < 1e-3, "{t} s vs {tau_m} s");
}

#[test]
fn current_and_torque_drives_and_the_current_limit() {
    let m = motor(DriveMode::Current);
    let mut s = MotorState::new(m);
    let kt_joint = m.efficiency * m.gear_ratio * m.torque_constant;
    assert!((s.step(2.0, 1.0, true, 1e-3) - 2.0 * kt_joint).abs() < 1e-12);
    let mut m = motor(DriveMode::Torque);
    m.current_limit = 3.0;
    let mut s = MotorState::new(m);
    assert!((s.step(10.0, 0.5, true, 1e-3) - 10.0).abs() < 1e-12);
    // Held at the current limit: 3 A × η N k_t.
    assert!((s.step(100.0, 0.5, true, 1e-3) - 3.0 * kt_joint).abs() < 1e-12);
    // A disabled drive: no current, only the gear's friction.
    m.gear_viscous = 2.0;
    let mut s = MotorState::new(m);
    assert!((s.step(100.0, 0.5, false, 1e-3) + 1.0).abs() < 1e-12);
    assert_eq!(s.current, 0.0);
}

#[test]
fn a_converted_voltage_command_gives_the_controllers_torque_at_steady_current() {
    let mut m = motor(DriveMode::Voltage);
    m.command = CommandReading::Converted;
    let mut s = MotorState::new(m);
    let (tau, qd) = (12.0, 0.8);
    let mut got = 0.0;
    for _ in 0..50 {
        let v = s.command_for(tau, qd);
        got = s.step(v, qd, true, 1e-3);
    }
    assert!((got - tau).abs() < 1e-9, "{got} N·m");
}

#[test]
fn a_bad_actuator_is_refused_naming_the_key() {
    for (toml, field) in [
        ("[actuator.hip]\nkind = \"motor\"\n", "actuator.hip.torque_constant"),
        (
            "[actuator.knee]\nkind = \"motor\"\nmotor = \"ec90-flat-90w-24v\"\n",
            "actuator.knee.gear_ratio",
        ),
        (
            "[actuator.hip]\nkind = \"motor\"\nmotor = \"no-such\"\n",
            "actuator.hip.motor",
        ),
        (
            "[actuator.hip]\nkind = \"motor\"\nmotor = \"ec90-flat-90w-24v\"\ngear = \"harmonic-drive-100\"\nefficiency = 1.5\n",
            "actuator.hip.efficiency",
        ),
        ("[rig]\nvoltage = true\n", "rig.voltage"),
    ] {
        let e = Scenario::from_toml(toml, "mem.toml", None, "t").unwrap_err();
        assert_eq!(e.field.as_deref(), Some(field), "{e}");
    }
}

/// Both plants with the same drive train, driven open loop by the same
/// raw voltages from the same pose, stay as close as the bare plants do
/// in `testbed validate`'s passive swing (its tolerance): the armature and
/// the back-EMF are the same physics in rapier and in the analytic model.
#[test]
fn both_plants_carry_the_same_drive_train() {
    use exo_testbed::plant::{Actuator, Command};
    use nalgebra::Vector2;
    let model = crate::common::model();
    let mut sc = Scenario::from_toml(
        "[actuator.hip]\nkind = \"motor\"\nmotor = \"ec90-flat-90w-24v\"\ngear = \"harmonic-drive-50\"\ndrive = \"voltage\"\ncommand = \"raw\"\n[actuator.knee]\nkind = \"motor\"\nmotor = \"ec90-flat-90w-24v\"\ngear = \"harmonic-drive-50\"\ndrive = \"voltage\"\ncommand = \"raw\"\n[initial_state]\ntheta = [0.4, -0.6]\n[safety]\nsoft_start = 0.0\nsoft_stop = 0.0\n[disturbance]\ninteraction = { amplitude = [0.0, 0.0], frequency_hz = 0.0 }\n[plant]\nmass_scale = [1.0, 1.0]\n[ankle]\nlocked = true\n",
        "mem.toml",
        None,
        "t",
    )
    .unwrap();
    let (_, reference) = sc.load_reference(None).unwrap();
    let run = |sc: &mut Scenario, kind| {
        sc.plant.kind = kind;
        let mut p = exo_testbed::setup::build_plant(sc, &model, &reference).unwrap();
        p.activate().unwrap();
        let mut out = vec![];
        for k in 0..200 {
            let t = k as f64 * 0.01;
            let v = Vector2::new(3.0 * (3.0 * t).sin(), -2.0 * (5.0 * t).sin());
            p.write(&Command::torque(v)).unwrap();
            p.advance(0.01).unwrap();
            out.push(p.read().unwrap().theta);
        }
        out
    };
    let a = run(&mut sc, exo_testbed::scenario::PlantKind::Analytic);
    let r = run(&mut sc, exo_testbed::scenario::PlantKind::Rapier);
    let diff = a
        .iter()
        .zip(&r)
        .map(|(a, r)| (a - r).amax())
        .fold(0.0, f64::max);
    let moved = a.iter().map(|q| (q - a[0]).amax()).fold(0.0, f64::max);
    let tol = exo_testbed::validate::Tolerances::default().passive_swing;
    // Inside the URDF's joint ranges (rapier's joint limits never engage,
    // the analytic model has none).
    let l = &model.limits;
    assert!(a
        .iter()
        .all(|q| (0..2).all(|j| q[j] > l.lower[j] + 0.05 && q[j] < l.upper[j] - 0.05)));
    assert!(moved > 0.1, "the voltages moved the leg {moved} rad");
    assert!(
        diff < tol,
        "analytic vs rapier with the drive train: {diff} rad (tolerance {tol})"
    );
}

/// The experiment's sensitivity: each (reading, ratio) gets its drive
/// train, the b it implies is 1 / (M_ii + N² J_r), and the voltage reading
/// puts the controller's number on the winding unscaled.
#[test]
fn the_sensitivity_study_runs_each_drive_train() {
    use exo_testbed::model::Dynamics;
    use exo_testbed::study::cohort;
    use exo_testbed::study::sensitivity::{run, DriveTrainCase, Reading};
    let model = crate::common::model();
    let mut base = cohort::embedded_scenario().unwrap();
    base.time.duration = Some(2.0);
    let cases: Vec<DriveTrainCase> = [(Reading::Torque, 50.0), (Reading::Voltage, 100.0)]
        .map(|(reading, gear_ratio)| DriveTrainCase {
            motor: "ec90-flat-90w-24v".into(),
            gear_ratio,
            efficiency: 0.8,
            reading,
        })
        .to_vec();
    let sc = cases[1].apply(&base).unwrap();
    let motors = sc.actuator.resolve().unwrap();
    let m = motors[1].unwrap();
    assert_eq!(
        (m.drive, m.command),
        (DriveMode::Voltage, CommandReading::Raw)
    );
    assert_eq!((m.gear_ratio, m.efficiency), (100.0, 0.8));
    let b = cases[1].implied_b(&sc, &model).unwrap();
    let mm = model
        .params
        .scaled(sc.plant.mass_scale, sc.plant.inertia_scale)
        .mass_matrix(&nalgebra::Vector2::zeros());
    let want = 1.0 / (mm[(1, 1)] + 100.0f64.powi(2) * 3.06e-4);
    assert!((b[1] - want).abs() < 1e-12, "{} vs {want}", b[1]);
    let trials = cohort::draw(&base.cohort, 2, 1);
    let drawn = cohort::DrawnCohort {
        subjects: 2,
        trials_per_subject: 1,
        trials: &trials,
    };
    let rows = run(&base, &model, &cases, drawn, 1, |_, _| {}).unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0].case.reading, Reading::Torque);
    assert_eq!(rows[1].study.subjects * rows[1].study.trials, 2);
    let csv = exo_testbed::study::sensitivity::csv(&rows);
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(
        csv.lines().nth(2).unwrap().starts_with("voltage,100,"),
        "{csv}"
    );
}

/// `in_controller_model` puts the joint's N² J_r on the controllers'
/// nominal M̂ (and only that joint's); off, the nominal model is the bare
/// exo's, as the paper's.
#[test]
fn the_drive_train_enters_the_controllers_model_only_when_asked() {
    use exo_testbed::scenario::ControllerName;
    let model = crate::common::model();
    let toml = |icm: bool| {
        format!("[actuator.knee]\nkind = \"motor\"\nmotor = \"ec90-flat-90w-24v\"\ngear = \"harmonic-drive-100\"\nin_controller_model = {icm}\n")
    };
    let nominal = |icm: bool| {
        let sc = Scenario::from_toml(&toml(icm), "mem.toml", None, "t").unwrap();
        exo_testbed::setup::build_controller(&ControllerName::TSC_LADRC, &sc, &model)
            .unwrap()
            .info()
            .nominal_model
            .unwrap()
    };
    assert_eq!(nominal(false).armature, [0.0, 0.0]);
    let on = nominal(true);
    assert_eq!(on.armature[0], 0.0);
    assert!((on.armature[1] - 100.0f64.powi(2) * 3.06e-4).abs() < 1e-12);
}

/// The electrical energy of a voltage step at stall is the closed form
/// ∫ V i dt = (V² / R) (t − τe (1 − e^(−t/τe))), τe = L / R; a current drive
/// at speed adds the back-EMF's share, (R i + k_e N θ̇) i t.
#[test]
fn electrical_energy_is_the_integral_of_v_times_i() {
    let m = motor(DriveMode::Voltage);
    let mut s = MotorState::new(m);
    let (v, h, n) = (3.0, 1e-3, 20);
    for _ in 0..n {
        s.step(v, 0.0, true, h);
    }
    let (t, tau_e) = (n as f64 * h, m.inductance / m.resistance);
    let want = v * v / m.resistance * (t - tau_e * (1.0 - (-t / tau_e).exp()));
    assert!(
        ((s.energy - want) / want).abs() < 1e-12,
        "{} vs {want} J",
        s.energy
    );
    let m = motor(DriveMode::Current);
    let mut s = MotorState::new(m);
    let (i, qd) = (2.0, 0.5);
    for _ in 0..n {
        s.step(i, qd, true, h);
    }
    let want = (m.resistance * i + m.torque_constant * m.gear_ratio * qd) * i * t;
    assert!(((s.energy - want) / want).abs() < 1e-12);
}

/// `validate`'s drive-train checks pass on the shipped URDF with the 90 W
/// EC 90 flat at 100:1, and a 10 % error in the analytic side's J_r or k_t
/// fails at least one of them.
#[test]
fn validate_checks_the_drive_train_and_catches_a_wrong_motor() {
    use exo_testbed::validate::{validate_drive_train, Tolerances};
    let model = crate::common::model();
    let m = motor(DriveMode::Voltage);
    let m = Motor {
        gear_ratio: 100.0,
        efficiency: 0.7,
        current_limit: 15.0,
        ..m
    };
    let tol = Tolerances::default();
    let run = |analytic: Motor| {
        validate_drive_train(
            &model,
            &model.params,
            [Some(m); 2],
            [Some(analytic); 2],
            &tol,
        )
        .unwrap()
    };
    let same = run(m);
    for c in &same {
        assert!(c.pass, "{} = {} > {}", c.name, c.figure, c.tolerance);
    }
    for (what, wrong) in [
        (
            "J_r",
            Motor {
                rotor_inertia: 1.1 * m.rotor_inertia,
                ..m
            },
        ),
        (
            "k_t",
            Motor {
                torque_constant: 1.1 * m.torque_constant,
                ..m
            },
        ),
    ] {
        let checks = run(wrong);
        let failed: Vec<_> = checks.iter().filter(|c| !c.pass).map(|c| c.name).collect();
        eprintln!(
            "{what} +10 %: {:?}",
            checks
                .iter()
                .map(|c| (c.name, c.figure))
                .collect::<Vec<_>>()
        );
        assert!(
            !failed.is_empty(),
            "a 10 % error in {what} passed every check"
        );
    }
    eprintln!(
        "same: {:?}",
        same.iter().map(|c| (c.name, c.figure)).collect::<Vec<_>>()
    );
}
