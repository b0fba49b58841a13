//! `cargo bench` without `--features bench`: says how to run the
//! benchmarks and fails, instead of building none of them in silence (each
//! of them needs the feature, which brings criterion).
#![allow(missing_docs)] // criterion's macros define undocumented public functions

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --all-targets` runs the
    // benches once without it, as tests, and this is none.
    if cfg!(feature = "bench") || !std::env::args().any(|a| a == "--bench") {
        return;
    }
    eprintln!(
        "the benchmarks need the `bench` feature (criterion): cargo bench --features bench [--bench NAME]"
    );
    std::process::exit(2);
}
