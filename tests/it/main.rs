//! The integration tests, as one test binary: every module is linked against
//! the library (rapier, rerun) once, not once per file.

// The shared helpers: this package's library (tests/support/lib.rs).
use exo_testbed_tests as common;

mod bounds;
mod cli;
mod controllers;
mod doc_examples;
mod docs;
mod drive_train;
mod effort_muscles;
mod identify;
mod leso;
mod model;
mod muscle;
mod muscle_patient;
mod paper;
mod patient;
mod person;
mod plant;
mod rapier;
mod record;
mod reference;
mod registry;
mod rig;
mod rough_edges;
mod safety;
mod scenario_keys;
mod slacking;
mod stall;
mod study;
mod tidy;
mod tune;
mod validate;
