//! What crossing into a Python controller costs per control period: one
//! `update` of a Python object that returns zero torque (the reference and
//! measurement objects made, the interpreter attached, the return read),
//! beside the Rust zero-torque controller's, and a Python PD's. The
//! interpreter is embedded here; docs/python.md says how to run it.

use std::ffi::CStr;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector2;
use pyo3::prelude::*;

use _native::controller::PyController;
use exo_testbed::control::{Controller, ZeroTorque};
use exo_testbed::plant::Measurement;
use exo_testbed::reference::RefSample;

const CODE: &CStr = c"
class Zero:
    def update(self, dt, reference, measurement):
        return (0.0, 0.0)

class PD:
    def update(self, dt, reference, measurement):
        qd = measurement.theta_dot or (0.0, 0.0)
        th, tr, vr = measurement.theta, reference.theta, reference.theta_dot
        h = 400.0 * (tr[0] - th[0]) + 15.0 * (vr[0] - qd[0])
        k = 150.0 * (tr[1] - th[1]) + 5.0 * (vr[1] - qd[1])
        return (max(-60.0, min(60.0, h)), max(-60.0, min(60.0, k)))
";

fn python(class: &str) -> PyController {
    Python::attach(|py| {
        let globals = pyo3::types::PyDict::new(py);
        py.run(CODE, Some(&globals), None).expect("the classes");
        let obj = globals
            .get_item(class)
            .expect("a dict lookup")
            .expect("the class")
            .call0()
            .expect("an instance");
        PyController::new(&obj).expect("a controller")
    })
}

fn crossing(c: &mut Criterion) {
    Python::initialize();
    let r = RefSample {
        theta: Vector2::new(0.2, -0.4),
        theta_dot: Vector2::new(0.5, -1.0),
        theta_ddot: Vector2::new(1.0, 2.0),
    };
    let m = Measurement {
        theta_dot: Some(Vector2::new(0.4, -0.9)),
        ..Measurement::at(1.0, Vector2::new(0.19, -0.41))
    };
    let mut zero = ZeroTorque;
    c.bench_function("update_rust_zero", |b| {
        b.iter(|| black_box(zero.update(0.01, black_box(&r), black_box(&m))))
    });
    let mut py_zero = python("Zero");
    c.bench_function("update_python_zero", |b| {
        b.iter(|| black_box(py_zero.update(0.01, black_box(&r), black_box(&m))))
    });
    let mut py_pd = python("PD");
    c.bench_function("update_python_pd", |b| {
        b.iter(|| black_box(py_pd.update(0.01, black_box(&r), black_box(&m))))
    });
    assert!(py_zero.failure().is_none() && py_pd.failure().is_none());
}

criterion_group!(benches, crossing);
criterion_main!(benches);
