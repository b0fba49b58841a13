//! Opening a session (since protocol version 2; version 3 today): the rig's side keeps the hellos
//! it answered, one per host address, until that host's first command, and
//! judges every hello that comes: a new one, the same one again (answered
//! the same: a network that duplicates datagrams), or a replay (refused:
//! a captured hello cannot push out the offer of a host opening a
//! session).

use std::net::SocketAddr;

use super::auth::{SessionAuth, NONCE_LEN};
use super::protocol::{authenticate, Reject};

/// The same hello from the same address is answered again at most this
/// often, s.
pub const REANSWER_GAP: f64 = 2e-3;

/// A new hello is answered at most this often, over all addresses, s.
pub const NEW_ANSWER_GAP: f64 = 0.5e-3;

/// How many host nonces the rig remembers of hellos it answered (sessions
/// begun, offers replaced or pushed out), to refuse them as replays.
pub const USED_NONCES: usize = 64;

/// An offer younger than this is not pushed out by a new hello, s: a host
/// opening its session has that long to send its first command.
pub const OFFER_HOLD: f64 = 0.1;

/// A hello answered and not yet followed by a command.
#[derive(Debug, Clone)]
struct Offer {
    from: SocketAddr,
    auth: SessionAuth,
    /// The rig's clock less the host's at the hello, s.
    offset: f64,
    host_nonce: [u8; NONCE_LEN],
    /// When it was first answered, and last, s.
    offered_at: f64,
    answered_at: f64,
}

/// What to do with a hello whose tag verified ([`Offers::judge`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Hello {
    /// Answer it with a fresh rig nonce ([`Offers::offer`]).
    New,
    /// The same hello from the same address again (a duplicate, or the
    /// host's retry): answer it under this session's nonces, the rig nonce
    /// of the first answer (every answer then opens the same session).
    Again(Box<SessionAuth>),
    /// Refused, never answered: a replay (its nonce offered to another
    /// address, or used by a session already), or one too soon after the
    /// last answer.
    Refused,
}

/// Hellos answered and not yet followed by a command: at most
/// [`Offers::MAX`], the newest per address.
#[derive(Debug, Default)]
pub struct Offers {
    offers: Vec<Offer>,
    used: Vec<[u8; NONCE_LEN]>,
    last_new: Option<f64>,
}

impl Offers {
    /// How many hosts may be between their hello and their first command.
    pub const MAX: usize = 4;

    /// Judges a hello from `from` with `host_nonce`, its tag verified, at
    /// `now` (the rig's clock, s).
    pub fn judge(&mut self, from: SocketAddr, host_nonce: [u8; NONCE_LEN], now: f64) -> Hello {
        if self.used.contains(&host_nonce) {
            return Hello::Refused;
        }
        if let Some(o) = self
            .offers
            .iter_mut()
            .find(|o| o.from == from && o.host_nonce == host_nonce)
        {
            if now - o.answered_at < REANSWER_GAP {
                return Hello::Refused;
            }
            o.answered_at = now;
            return Hello::Again(Box::new(o.auth.clone()));
        }
        if self.offers.iter().any(|o| o.host_nonce == host_nonce) {
            // A host never sends one nonce from two addresses.
            return Hello::Refused;
        }
        if self.last_new.is_some_and(|t| now - t < NEW_ANSWER_GAP) {
            return Hello::Refused;
        }
        let full = self.offers.len() == Self::MAX && !self.offers.iter().any(|o| o.from == from);
        if full && self.offers.iter().all(|o| now - o.offered_at < OFFER_HOLD) {
            // Every offer is of a host that may be opening its session.
            return Hello::Refused;
        }
        Hello::New
    }

    fn forget(&mut self, nonce: [u8; NONCE_LEN]) {
        if self.used.len() == USED_NONCES {
            self.used.remove(0);
        }
        self.used.push(nonce);
    }

    /// Remembers the session offered to `from` (replacing its earlier
    /// one; the oldest other goes when full): its auth, the clock offset
    /// its hello gave (the rig's clock less the host's, s), the hello's
    /// nonce, answered at `now`.
    pub fn offer(
        &mut self,
        from: SocketAddr,
        auth: SessionAuth,
        offset: f64,
        (host_nonce, now): ([u8; NONCE_LEN], f64),
    ) {
        if let Some(i) = self.offers.iter().position(|o| o.from == from) {
            let gone = self.offers.remove(i);
            self.forget(gone.host_nonce);
        }
        if self.offers.len() == Self::MAX {
            // The oldest goes ([`Offers::judge`] keeps those younger than
            // OFFER_HOLD: answering one again does not make it younger).
            let i = (0..self.offers.len())
                .min_by(|&a, &b| {
                    self.offers[a]
                        .offered_at
                        .total_cmp(&self.offers[b].offered_at)
                })
                .unwrap_or(0);
            let gone = self.offers.remove(i);
            self.forget(gone.host_nonce);
        }
        self.offers.push(Offer {
            from,
            auth,
            offset,
            host_nonce,
            offered_at: now,
            answered_at: now,
        });
        self.last_new = Some(now);
    }

    /// The session of a command from `from` whose tag verifies under the
    /// session offered to that address, and its hello's clock offset;
    /// [`Reject::BadMac`] otherwise (no hello from there, or another key
    /// or nonce).
    pub fn verify(&self, from: SocketAddr, bytes: &[u8]) -> Result<(SessionAuth, f64), Reject> {
        let o = self
            .offers
            .iter()
            .find(|o| o.from == from)
            .ok_or(Reject::BadMac)?;
        authenticate(bytes, &o.auth)?;
        Ok((o.auth.clone(), o.offset))
    }

    /// Forgets every offer (a session began); their nonces are used from
    /// now on.
    pub fn clear(&mut self) {
        for o in std::mem::take(&mut self.offers) {
            self.forget(o.host_nonce);
        }
    }
}
