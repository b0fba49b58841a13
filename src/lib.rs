//! exo-testbed: a testbed for controllers of lower-limb rehabilitation
//! exoskeletons, built on Peng, Zhou & Song (2022), "A triple-step
//! controller with linear active disturbance rejection control for a lower
//! limb rehabilitation robot", Front. Neurobot. 16:1053360.
//!
//! Data path: [`model`] (analytic dynamics from the URDF) → [`reference`](mod@reference)
//! (gait trajectories) → [`control`] (controllers and observers) →
//! [`plant`] (the [`plant::Actuator`] trait and simulated backends), driven by
//! [`runtime`] (the one control loop, its clock and plan), set up by
//! [`setup`] from a [`scenario`] (the specs), recorded as a [`trace`],
//! scored by [`metrics`], written by [`summary`] and recorded for the Rerun
//! viewer by [`record`]. [`deploy`](mod@deploy) drives a real rig with the same loop,
//! controller and safety monitor, through [`rig`] (the host's link over
//! UDP, and an emulated rig for tests), which speaks [`wire`] (the
//! protocol's codec). The layers and their rules: ARCHITECTURE.md.
//!
//! # Where to start
//!
//! - Run a scenario as `testbed run` does: [`scenario::Scenario::from_file`]
//!   (or [`scenario::Scenario::embedded_default`]), [`model::ExoModel::embedded`],
//!   then [`setup::run_scenario`]; each [`runtime::RunResult`] holds the
//!   trace and the paper's metrics, eq. (29)-(30).
//! - Bring a controller: implement [`control::Controller`] (torques in N·m
//!   from the reference and the measurement), register it in a
//!   [`control::Registry`] with its parameters
//!   ([`scenario::ControllerParams`]) and run [`cli::main_with`]: every
//!   command then knows it by name (`examples/my_testbed/`, and
//!   docs/controllers.md). Or run it by hand through [`runtime::run_loop`]
//!   with a plant from [`setup::build_plant`], the monitor from
//!   [`setup::build_monitor`] and the plan from [`setup::build_plan`].
//! - Drive other hardware: implement [`plant::Actuator`]; the loop, the
//!   monitor and the controllers are the same.
//! - The command line and the file formats: docs/ in the repository
//!   (docs/cli.md, docs/scenarios.md, docs/outputs.md).

pub mod cli;
pub mod control;
pub mod deploy;
pub mod error;
pub mod identify;
pub mod metrics;
pub mod model;
pub mod muscle;
pub mod output;
pub mod plant;
pub mod plot;
pub mod record;
pub mod reference;
pub mod rig;
pub mod runtime;
pub mod safety;
pub mod scenario;
pub mod setup;
pub mod study;
pub mod summary;
pub mod table;
pub mod trace;
pub mod validate;
pub mod wire;
pub mod words;

pub use error::Error;
