//! The control loop, written once for every backend and [`Clock`], and its
//! time [`Plan`].
//!
//! The loop owns time, as ros2_control's controller manager does: the plan
//! (soft start, trajectory, soft stop), the reference and the torque
//! envelope are functions of the loop's time (its clock's grid, and how
//! late each tick woke), never of a backend's timestamp, which is logged
//! ([`Trace::t_backend`]) and read only by the safety monitor's velocity
//! check (ARCHITECTURE.md, "Time"). It is
//! the only caller of [`Actuator::write`](crate::plant::Actuator::write)
//! and so the only owner of the drives' state (ARCHITECTURE.md).
//!
//! [`Trace::t_backend`]: crate::trace::Trace::t_backend

mod backend;
mod clock;
mod command;
mod compliance;
mod deck;
mod hold;
mod moves;
mod operator;
mod plan;
mod run;
mod stop;
mod stop_plan;
mod stopping;

pub use backend::{check_interfaces, preflight, Backend};
pub use clock::{Clock, SimClock, StallClock, Tick, TickGrid, WallClock, ON_GRID};
pub use compliance::{Compliance, SPEED_SHARE, WALL_BAND};
pub use deck::{plate_bottom, Deck, DECK_CLEARANCE};
pub use hold::{MAX_HOLD, MAX_HOLDS, QUIET};
pub use operator::{OperatorStop, Request, Signal};
pub use plan::deck_lift;
pub use plan::{
    check_plan, move_speed_cap, Lengthened, Plan, ENVELOPE_LOWERING_STEP, MOVE_SPEED_FRACTION,
};
pub use run::{run_loop, run_loop_with, LoopParts, RunResult, SampleSink};
pub use stop::{LoopOutcome, Stop, StopTrigger, INTERACTION_ENVELOPE};
pub use stop_plan::StopPlan;
