//! `testbed`: the command-line front end of exo-testbed
//! (`exo_testbed::cli`), with the shipped controllers.

fn main() -> std::process::ExitCode {
    exo_testbed::cli::main()
}
