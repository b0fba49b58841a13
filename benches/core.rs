//! Speed targets of the core (issue: core slice):
//! one TSC-LADRC update ≤ 100 ns, one analytic RK4 step ≤ 0.15 µs,
//! a full 30 s load-III run (TSC-LADRC, 3000 updates, 30 000 RK4 steps) ≤ 10 ms.
#![allow(missing_docs)] // criterion's macros define undocumented public functions

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;

use exo_testbed::control::{Controller, TscLadrc};
use exo_testbed::identify::{identify, Options, RunLog};
use exo_testbed::model::ExoModel;
use exo_testbed::plant::{AnalyticPlant, AnalyticPlantConfig, Disturbances, Measurement};
use exo_testbed::reference::{Excitation, ExcitationSpec};
use exo_testbed::scenario::ControllerName;
use exo_testbed::scenario::Scenario;
use exo_testbed::scenario::{Friction, LoadCase};
use exo_testbed::setup::run_scenario;

fn scenario() -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper-sim-load-III.toml");
    Scenario::from_file(&p).unwrap()
}

fn benches(c: &mut Criterion) {
    let sc = scenario();
    let model = ExoModel::embedded().unwrap();
    let (_, reference) = sc.load_reference(None).unwrap();

    // One update a control period later than the last.
    let h = sc.time.sample_time;
    let mut ctrl = TscLadrc::new(
        model.params,
        sc.params(&ControllerName::TSC_LADRC).unwrap(),
        h,
        model.limits.effort,
    );
    let r = reference.sample(1.234);
    let mut k = 0u64;
    c.bench_function("tsc_ladrc_update", |b| {
        b.iter(|| {
            k += 1;
            let m = Measurement {
                tau_hr: Vector2::new(1.0, 0.5),
                ..Measurement::at(
                    k as f64 * 0.01,
                    r.theta + Vector2::new(1e-3, -2e-3) * ((k % 7) as f64),
                )
            };
            black_box(ctrl.update(h, black_box(&r), black_box(&m)))
        })
    });

    let mut plant = AnalyticPlant::new(AnalyticPlantConfig {
        params: model.params.scaled([1.2, 1.2], [1.0, 1.0]),
        limits: model.limits,
        physics_dt: 1e-3,
        disturbances: Disturbances::always(Disturbances::PAPER_INTERACTION, LoadCase::III.torque()),
        friction: Friction::default(),
        sensor: Default::default(),
        initial: (Vector2::new(0.3, -0.5), Vector2::new(0.1, -0.2)),
        kinematics: None,
        drive_train: Default::default(),
        patient: None,
    });
    {
        use exo_testbed::plant::{Actuator, Command};
        plant.activate().unwrap();
        plant
            .write(&Command::torque(Vector2::new(8.0, 3.0)))
            .unwrap();
    }
    // 1000 steps (1 s) from the same start each time, so the leg swings as a
    // pendulum under the held torque instead of spinning up: divide by 1000
    // for one step.
    c.bench_function("analytic_rk4_1000_steps", |b| {
        b.iter_batched(
            || plant.clone(),
            |mut p| {
                for _ in 0..1000 {
                    p.step();
                }
                black_box(p.state())
            },
            criterion::BatchSize::SmallInput,
        )
    });

    c.bench_function("full_run_load_iii_tsc_ladrc_30s", |b| {
        b.iter(|| {
            black_box(run_scenario(&sc, &model, &reference, &[ControllerName::TSC_LADRC]).unwrap())
        })
    });

    // The same run with a mas-2 patient of muscles in the analytic plant
    // (15 muscles at every 1 ms physics step), and with the torque model.
    for (label, model_kind) in [
        ("torques", exo_testbed::scenario::LimbModel::Torques),
        ("muscles", exo_testbed::scenario::LimbModel::Muscles),
    ] {
        let mut with = sc.clone();
        let mut p = exo_testbed::scenario::PatientSpec::preset("mas-2").unwrap();
        p.model = model_kind;
        with.patient = Some(p);
        c.bench_function(
            &format!("full_run_load_iii_tsc_ladrc_30s_mas2_{label}"),
            |b| {
                b.iter(|| {
                    black_box(
                        run_scenario(&with, &model, &reference, &[ControllerName::TSC_LADRC])
                            .unwrap(),
                    )
                })
            },
        );
    }

    // Identification of a 30 s excitation log (3200 samples, rapier plant
    // with friction and armature): filtering, differences, the regressor
    // and the weighted least squares.
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/identify-rapier.toml");
    let id_sc = Scenario::from_file(&p).unwrap();
    let (_, id_ref) = id_sc.load_reference(None).unwrap();
    let runs = run_scenario(&id_sc, &model, &id_ref, &[ControllerName::TSC_LADRC]).unwrap();
    let log = RunLog::parse(&exo_testbed::summary::csv(&runs[0]), "bench").unwrap();
    c.bench_function("identify_30s_log", |b| {
        b.iter(|| {
            black_box(
                identify(
                    std::slice::from_ref(&log),
                    &model.params,
                    "urdf",
                    &Options::default(),
                )
                .unwrap(),
            )
        })
    });

    // `testbed excite`'s default search (1500 Nelder–Mead iterations).
    let spec = ExcitationSpec {
        period: 10.0,
        harmonics: 5,
        lower: [-0.42, -1.21],
        upper: [0.69, -0.01],
        max_velocity: [1.55, 1.55],
        max_torque: [30.0, 30.0],
        params: model.params,
        iterations: 1500,
    };
    let mut group = c.benchmark_group("excite");
    group.sample_size(10);
    group.bench_function("excite_design_1500_iterations", |b| {
        b.iter(|| black_box(Excitation::design(&spec).unwrap()))
    });
    group.finish();
}

/// The rig link's per-datagram cost (protocol version 3): encoding a
/// command (tag and CRC) and checking a measurement's tag and CRC.
fn rig_mac(c: &mut Criterion) {
    use exo_testbed::wire::auth::{LinkKey, SessionAuth};
    use exo_testbed::wire::protocol::{
        decode_authenticated, encode_command, encode_measurement, CommandMsg, MeasurementMsg,
        MAX_LEN,
    };
    let auth = SessionAuth::new(LinkKey::from_bytes([7; 32]), [1; 16], [2; 16]);
    let cmd = CommandMsg {
        tick: 7,
        flags: 3,
        value: [1.5, -0.25],
        watchdog_us: 50_000,
        damping: [0.0; 2],
    };
    let mut buf = [0u8; MAX_LEN];
    c.bench_function("rig_encode_command_v3", |b| {
        b.iter(|| {
            black_box(encode_command(
                &mut buf,
                12,
                1_000_000,
                black_box(&cmd),
                &auth,
            ))
        })
    });
    let m = MeasurementMsg {
        ack: 12,
        tick: 7,
        status: 0x3c,
        theta: [0.1, -0.2],
        theta_dot: [0.0; 2],
        tau_hr: [0.0; 2],
        foot_force: 0.0,
    };
    let mut mbuf = [0u8; MAX_LEN];
    let n = encode_measurement(&mut mbuf, 3, 4, &m, &auth);
    c.bench_function("rig_decode_measurement_v3", |b| {
        b.iter(|| black_box(decode_authenticated(black_box(&mbuf[..n]), &auth).unwrap()))
    });
}

/// The safety monitor's cost per sample (issue 42): the measurement's
/// checks and the command's bound (effort, envelope, torque rate), as the
/// loop calls them every period on a rig (`build_rig_monitor`: the
/// velocity check too); and TSC-LADRC's observer on a late sample (eq. 15
/// discretised for the interval: a 5×5 matrix exponential).
fn monitor(c: &mut Criterion) {
    use exo_testbed::control::Discretisation;
    use exo_testbed::control::Leso;
    use exo_testbed::setup::build_rig_monitor;
    let sc = Scenario::from_file(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/rig-loopback.toml"),
    )
    .unwrap();
    let model = ExoModel::embedded().unwrap();
    let mut monitor = build_rig_monitor(&sc, &model);
    let mut k = 0u64;
    c.bench_function("safety_monitor_sample", |b| {
        b.iter(|| {
            k += 1;
            let t = k as f64 * 0.01;
            let q = Vector2::new(0.2 * (t * 0.7).sin(), -0.4 + 0.3 * (t * 0.7).cos());
            let m = Measurement {
                theta_dot: Some(Vector2::new(
                    0.14 * (t * 0.7).cos(),
                    -0.21 * (t * 0.7).sin(),
                )),
                ..Measurement::at(t, q)
            };
            let ok = monitor.check_measurement(t, black_box(&m)).is_none();
            let tau = Vector2::new(10.0 * (t * 3.0).sin(), 5.0 * (t * 2.0).cos());
            black_box((ok, monitor.command(t, black_box(tau), 1.0)))
        })
    });
    let mut leso = Leso::new(60.0, 5.0, 0.01, Discretisation::Zoh);
    leso.update(0.0, 0.01);
    c.bench_function("leso_update_late_sample", |b| {
        b.iter(|| {
            leso.update_over(black_box(0.0137), 0.5, 0.01);
            black_box(leso.z())
        })
    });
    c.bench_function("leso_update_on_grid", |b| {
        b.iter(|| {
            leso.update_over(black_box(0.01), 0.5, 0.01);
            black_box(leso.z())
        })
    });
}

criterion_group!(core, benches, rig_mac, monitor);
criterion_main!(core);
