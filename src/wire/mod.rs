//! The rig link's wire (`docs/rig-protocol.md`): the datagrams' codec
//! ([`protocol`]), their authentication ([`auth`]: the shared key and each
//! session's tag) and the handshake's rules ([`handshake`]). Pure: no
//! socket, no clock, no file; both ends use it, the host's link
//! ([`crate::rig::UdpRig`]) and the emulated rig ([`crate::rig::Emulator`]).

pub mod auth;
pub mod handshake;
pub mod protocol;
