//! The real rig: its UDP wire protocol (`docs/rig-protocol.md`), the host's
//! [`Actuator`](crate::plant::Actuator) backend for it, the real-time
//! set-up and timing of the loop, `testbed deploy`, and the rig emulator
//! with fault injection that tests all of it on one machine.
//!
//! Data path: [`protocol`] (pure encode/decode) → [`udp::UdpRig`] (the
//! backend: poll, retry, accept, watchdog) → [`crate::runtime::run_loop`]
//! (the one loop, with the one controller and the safety monitor) on a
//! [`crate::runtime::WallClock`]; [`emulator`] is the other end.

pub mod auth;
pub mod deploy;
pub mod emulator;
pub mod faults;
pub mod handshake;
pub mod link;
pub mod lockstep;
pub mod protocol;
pub mod realtime;
pub mod stream;
pub mod time;
pub mod udp;

pub use deploy::{deploy, parse_rig_url, DeployReport, RigSummary};
pub use emulator::{Emulator, EmulatorConfig, EmulatorReport};
pub use faults::InjectedFault;
pub use link::{DrivesOff, LinkStats, Percentiles};
pub use udp::{UdpRig, UdpRigConfig};
