//! A testbed of your own: the shipped controllers plus two of yours, with
//! every command of `testbed` (run, sweep, study experiment, deploy, ...).
//! This is what a crate that depends on exo-testbed writes in its
//! `src/main.rs`; here it is an example of this repository.
//!
//!     cargo run --example my_testbed -- run --controller computed-torque
//!     cargo run --example my_testbed -- sweep --controller sliding-mode \
//!         --param controller.sliding-mode.lambda=5,10,20 --out sweep-smc
//!
//! Their parameters live in a scenario as `[controller.computed-torque]` and
//! `[controller.sliding-mode]` (see docs/controllers.md).

mod computed_torque;
mod sliding_mode;

use std::process::ExitCode;

use exo_testbed::control::Registry;

fn main() -> ExitCode {
    let mut registry = Registry::shipped();
    let added = registry
        .register(
            "computed-torque",
            "Computed-torque PD: M̂(θ̈r + Kp e + Kd ė) + Ĉθ̇ + Ĝ (example)",
            computed_torque::build,
        )
        .and_then(|r| {
            r.register(
                "sliding-mode",
                "Sliding-mode control with a boundary layer (example)",
                sliding_mode::build,
            )
        });
    if let Err(e) = added {
        eprintln!("error: {e}");
        return ExitCode::from(2);
    }
    exo_testbed::cli::main_with(registry)
}
