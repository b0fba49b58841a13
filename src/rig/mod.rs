//! The host's link to a real rig and the rig's emulator: the
//! [`Actuator`](crate::plant::Actuator) backend over UDP ([`udp::UdpRig`]:
//! poll, retry, accept, watchdog), the link's events and statistics
//! ([`link`]), its time ([`time`]), the key's file ([`key_file`]), and the
//! emulated rig with fault injection ([`emulator`], [`faults`]) that tests
//! all of it on one machine. Both ends speak [`crate::wire`]; `testbed
//! deploy` is [`crate::deploy`].
//!
//! Data path: [`crate::wire::protocol`] (pure encode/decode) →
//! [`udp::UdpRig`] → [`crate::runtime::run_loop`] (the one loop, with the
//! one controller and the safety monitor) on a
//! [`crate::runtime::WallClock`]; [`emulator`] is the other end.

pub mod emulator;
pub mod faults;
pub mod key_file;
pub mod link;
pub mod time;
pub mod udp;

pub use emulator::{Emulator, EmulatorConfig, EmulatorReport};
pub use faults::InjectedFault;
pub use link::{DrivesOff, LinkStats, Percentiles};
pub use udp::{UdpRig, UdpRigConfig};
