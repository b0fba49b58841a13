//! The rig link's authentication (protocol version 3,
//! `docs/rig-protocol.md`): a 32-byte key shared by host and rig, a fresh
//! nonce from each end per session, and a tag on every datagram:
//! HMAC-SHA-256(key, host nonce ‖ rig nonce ‖ the datagram's bytes before
//! the tag), truncated to its first 16 bytes. A datagram of another
//! session, or from a sender without the key, never verifies.
//!
//! The key's file (reading, writing, choosing one) and the random bytes
//! of keys and nonces are the host's: [`crate::rig::key_file`].

use hmac::{Hmac, Mac};
use sha2::Sha256;
use subtle::ConstantTimeEq;
use zeroize::Zeroize;

/// Bytes of a key.
pub const KEY_LEN: usize = 32;
/// Bytes of a session nonce.
pub const NONCE_LEN: usize = 16;
/// Bytes of a datagram's tag (HMAC-SHA-256 truncated).
pub const TAG_LEN: usize = 16;

/// The key host and rig share. Never printed: its `Debug` shows nothing of
/// it; its bytes are overwritten with zeros when it is dropped (every
/// clone's too), and two keys compare in constant time.
#[derive(Clone)]
pub struct LinkKey([u8; KEY_LEN]);

impl Drop for LinkKey {
    fn drop(&mut self) {
        self.0.zeroize();
    }
}

impl PartialEq for LinkKey {
    /// Constant time: as long whichever byte differs.
    fn eq(&self, other: &Self) -> bool {
        self.0.ct_eq(&other.0).into()
    }
}

impl Eq for LinkKey {}

impl std::fmt::Debug for LinkKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("LinkKey(<secret>)")
    }
}

impl LinkKey {
    /// A key of these bytes.
    pub const fn from_bytes(bytes: [u8; KEY_LEN]) -> Self {
        Self(bytes)
    }

    /// The all-zero key of `--insecure-no-key` (loopback only): anyone
    /// who has read the document has it.
    pub const INSECURE: LinkKey = LinkKey([0; KEY_LEN]);
}

/// A session's authentication: the key and both ends' nonces (the rig's
/// all zero in the host's hello, before the rig has answered), and the
/// HMAC keyed once for the session with both nonces fed (each datagram's
/// tag continues a copy of it). That keyed state is as secret as the key
/// and, unlike the key, not wiped on drop (RustCrypto's HMAC 0.12 has no
/// zeroize); it lives as long as the session.
#[derive(Clone)]
pub struct SessionAuth {
    key: LinkKey,
    /// The host's nonce, from its hello.
    pub host_nonce: [u8; NONCE_LEN],
    /// The rig's nonce, from its answer.
    pub rig_nonce: [u8; NONCE_LEN],
    keyed: Hmac<Sha256>,
}

impl std::fmt::Debug for SessionAuth {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SessionAuth")
            .field("key", &self.key)
            .field("host_nonce", &self.host_nonce)
            .field("rig_nonce", &self.rig_nonce)
            .finish_non_exhaustive()
    }
}

impl PartialEq for SessionAuth {
    /// The same key (compared in constant time) and nonces.
    fn eq(&self, other: &Self) -> bool {
        self.key == other.key
            && self.host_nonce == other.host_nonce
            && self.rig_nonce == other.rig_nonce
    }
}

impl Eq for SessionAuth {}

impl SessionAuth {
    /// The authentication of a session with these nonces.
    pub fn new(key: LinkKey, host_nonce: [u8; NONCE_LEN], rig_nonce: [u8; NONCE_LEN]) -> Self {
        let mut keyed =
            <Hmac<Sha256> as Mac>::new_from_slice(&key.0).expect("HMAC takes a key of any length");
        keyed.update(&host_nonce);
        keyed.update(&rig_nonce);
        Self {
            key,
            host_nonce,
            rig_nonce,
            keyed,
        }
    }

    /// The authentication of a hello carrying `host_nonce`: the rig has
    /// not answered yet, so its nonce is all zero.
    pub fn hello(key: LinkKey, host_nonce: [u8; NONCE_LEN]) -> Self {
        Self::new(key, host_nonce, [0; NONCE_LEN])
    }

    /// HMAC-SHA-256 under the key, fed both nonces and `bytes`: a copy of
    /// the session's keyed state, fed `bytes`.
    fn mac(&self, bytes: &[u8]) -> Hmac<Sha256> {
        let mut mac = self.keyed.clone();
        mac.update(bytes);
        mac
    }

    /// The tag of `bytes`: HMAC-SHA-256(key, host nonce ‖ rig nonce ‖
    /// bytes), its first [`TAG_LEN`] bytes.
    pub fn tag(&self, bytes: &[u8]) -> [u8; TAG_LEN] {
        let full = self.mac(bytes).finalize().into_bytes();
        let mut t = [0; TAG_LEN];
        t.copy_from_slice(&full[..TAG_LEN]);
        t
    }

    /// Whether `tag` is the tag of `bytes`, compared in constant time.
    pub fn verify(&self, bytes: &[u8], tag: &[u8]) -> bool {
        self.mac(bytes).verify_truncated_left(tag).is_ok()
    }
}
