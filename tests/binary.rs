//! The root package's one test target. Its being here makes `cargo test`
//! build the `testbed` binary, which the integration tests in this
//! directory (the `exo-testbed-tests` package: `it/`, `rig_loopback/`)
//! run; they have no `CARGO_BIN_EXE_testbed` of their own and find it
//! beside their own `deps/` directory (`support/lib.rs`, `testbed_exe`).

use std::path::Path;
use std::process::Command;

/// The binary cargo built for this package is where the other package's
/// tests look for it: `target/<profile>/testbed`, the parent of the
/// directory holding this test binary.
#[test]
fn the_binary_is_where_the_integration_tests_look_for_it() {
    // Both resolved: the test binary's path is (/proc/self/exe), the
    // variable's need not be (a target directory behind a symlink).
    let bin = Path::new(env!("CARGO_BIN_EXE_testbed"))
        .canonicalize()
        .unwrap();
    let exe = std::env::current_exe().unwrap();
    let expected = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(|dir| dir.join("testbed").canonicalize().unwrap());
    assert_eq!(Some(bin), expected, "test binary at {}", exe.display());
}

/// It runs, and is this package's version.
#[test]
fn the_binary_reports_this_packages_version() {
    let out = Command::new(env!("CARGO_BIN_EXE_testbed"))
        .arg("--version")
        .output()
        .expect("the binary runs");
    assert!(out.status.success(), "{out:?}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        stdout.trim(),
        concat!("testbed ", env!("CARGO_PKG_VERSION")),
        "{stdout}"
    );
}
