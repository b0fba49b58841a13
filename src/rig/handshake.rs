//! Opening a session (protocol version 2): the rig's side keeps the hellos
//! it answered, one per host address, until that host's first command.

use std::net::SocketAddr;

use super::auth::SessionAuth;
use super::protocol::{authenticate, Reject};

/// Hellos answered and not yet followed by a command: at most
/// [`Offers::MAX`], the newest per address (a flood of replayed hellos
/// from elsewhere cannot displace the host's own).
#[derive(Debug, Default)]
pub struct Offers(Vec<(SocketAddr, SessionAuth)>);

impl Offers {
    /// How many hosts may be between their hello and their first command.
    pub const MAX: usize = 4;

    /// Remembers the session offered to `from` (replacing its earlier
    /// one; the oldest other goes when full).
    pub fn offer(&mut self, from: SocketAddr, auth: SessionAuth) {
        self.0.retain(|(a, _)| *a != from);
        if self.0.len() == Self::MAX {
            self.0.remove(0);
        }
        self.0.push((from, auth));
    }

    /// The session of a command from `from` whose tag verifies under the
    /// session offered to that address; [`Reject::BadMac`] otherwise
    /// (no hello from there, or another key or nonce).
    pub fn verify(&self, from: SocketAddr, bytes: &[u8]) -> Result<SessionAuth, Reject> {
        let (_, auth) = self
            .0
            .iter()
            .find(|(a, _)| *a == from)
            .ok_or(Reject::BadMac)?;
        authenticate(bytes, auth)?;
        Ok(auth.clone())
    }

    /// Forgets every offer (a session began).
    pub fn clear(&mut self) {
        self.0.clear();
    }
}
