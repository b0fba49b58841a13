//! How fast the LESO's z3 reaches a constant disturbance d on a double
//! integrator ë = d + b0·u under the LADRC law, for several sample times.
//! The continuous observer needs about 7.5/ωo to get within 2 %.
//!
//!     cargo run --example leso_convergence

use exo_testbed::control::Discretisation;
use exo_testbed::control::Leso;

fn settle_time(disc: Discretisation, h: f64, omega_o: f64) -> Option<f64> {
    let (b0, d, wc) = (5.0, 7.0, omega_o / 3.0);
    let mut leso = Leso::new(omega_o, b0, h, disc);
    let (mut e, mut ed, mut u) = (0.05, 0.0, 0.0);
    let mut last_outside = None;
    let n = (2.0 / h) as usize;
    for k in 0..n {
        leso.update(u, e);
        let z = leso.z();
        if (z[2] - d).abs() > 0.02 * d {
            last_outside = Some(k);
        }
        u = -(wc * wc * z[0] + 2.0 * wc * z[1] + z[2]) / b0;
        let acc = d + b0 * u;
        e += ed * h + 0.5 * acc * h * h;
        ed += acc * h;
    }
    match last_outside {
        Some(k) if k + 1 >= n => None,
        Some(k) => Some((k + 1) as f64 * h),
        None => Some(0.0),
    }
}

fn main() {
    let omega_o = 60.0;
    println!(
        "ωo = {omega_o} rad/s; time for z3 to stay within 2 % of d (10/ωo = {:.4} s)",
        10.0 / omega_o
    );
    println!("{:>8} {:>10} {:>10}", "h [s]", "ZOH [s]", "Euler [s]");
    for h in [1e-4, 1e-3, 2e-3, 5e-3, 1e-2] {
        let f = |d| {
            settle_time(d, h, omega_o)
                .map(|t| format!("{t:.4}"))
                .unwrap_or_else(|| "never".into())
        };
        println!(
            "{:>8} {:>10} {:>10}",
            h,
            f(Discretisation::Zoh),
            f(Discretisation::Euler)
        );
    }
}
