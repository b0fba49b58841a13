//! What a scenario sets up: its reference, plants, controllers, monitor
//! and plan, built from the spec, and the runs of every controller on
//! identical plants ([`run_scenario`]).

mod controllers;
mod load;
mod monitor;
mod plans;
mod plants;
mod runs;

pub use controllers::{build_controller, nominal_model};
pub use load::{load_scenario, merge_gains, merge_gains_text};
pub use monitor::{
    build_monitor, build_rig_monitor, check_torque_need, max_acceleration, torque_need,
    torque_rate, TorqueNeed,
};
pub use plans::{build_deploy_plan, build_plan, initial_state};
pub use plants::{build_patient, build_plant, plant_model};
pub use runs::{
    check_run, run_controller, run_scenario, run_scenario_until, run_scenario_with_poses,
};
