//! Opening a session (protocol version 2): the rig's side keeps the hellos
//! it answered, one per host address, until that host's first command.

use std::net::SocketAddr;

use super::auth::SessionAuth;
use super::protocol::{authenticate, Reject};

/// Hellos answered and not yet followed by a command: at most
/// [`Offers::MAX`], the newest per address (a flood of replayed hellos
/// from elsewhere cannot displace the host's own).
#[derive(Debug, Default)]
pub struct Offers(Vec<(SocketAddr, SessionAuth, f64)>);

impl Offers {
    /// How many hosts may be between their hello and their first command.
    pub const MAX: usize = 4;

    /// Remembers the session offered to `from` (replacing its earlier
    /// one; the oldest other goes when full), with the clock offset its
    /// hello gave (the rig's clock less the host's, s).
    pub fn offer(&mut self, from: SocketAddr, auth: SessionAuth, offset: f64) {
        self.0.retain(|(a, _, _)| *a != from);
        if self.0.len() == Self::MAX {
            self.0.remove(0);
        }
        self.0.push((from, auth, offset));
    }

    /// The session of a command from `from` whose tag verifies under the
    /// session offered to that address, and its hello's clock offset;
    /// [`Reject::BadMac`] otherwise (no hello from there, or another key
    /// or nonce).
    pub fn verify(&self, from: SocketAddr, bytes: &[u8]) -> Result<(SessionAuth, f64), Reject> {
        let (_, auth, offset) = self
            .0
            .iter()
            .find(|(a, _, _)| *a == from)
            .ok_or(Reject::BadMac)?;
        authenticate(bytes, auth)?;
        Ok((auth.clone(), *offset))
    }

    /// Forgets every offer (a session began).
    pub fn clear(&mut self) {
        self.0.clear();
    }
}
