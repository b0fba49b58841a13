//! The rig link's authentication (protocol version 3,
//! `docs/rig-protocol.md`): a 32-byte key shared by host and rig, a fresh
//! nonce from each end per session, and a tag on every datagram:
//! HMAC-SHA-256(key, host nonce ‖ rig nonce ‖ the datagram's bytes before
//! the tag), truncated to its first 16 bytes. A datagram of another
//! session, or from a sender without the key, never verifies.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use hmac::{Hmac, Mac};
use sha2::Sha256;
use subtle::ConstantTimeEq;
use thiserror::Error;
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

/// Why a key file was refused.
#[derive(Debug, Error)]
pub enum KeyError {
    /// The file cannot be read (absent, a directory, no permission).
    #[error("{path}: cannot read the rig key: {source}")]
    Read {
        /// The key file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Group or others may read or write it.
    #[error("{path}: the rig key is accessible to others (mode {mode:04o}); `chmod 600 {path}`, as ssh asks of its keys")]
    Permissions {
        /// The key file.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// Not 32 raw bytes, nor 64 hex digits.
    #[error("{path}: not a rig key: expected 64 hex digits (or 32 raw bytes), as `testbed rig-keygen` writes")]
    Format {
        /// The key file.
        path: PathBuf,
    },
    /// Not a regular file (a FIFO, a device): reading it could block or
    /// never end.
    #[error("{path}: not a regular file; a rig key is a file of 64 hex digits, as `testbed rig-keygen` writes")]
    NotAFile {
        /// The key file.
        path: PathBuf,
    },
    /// 32 bytes that are all hex digits: a hex key cut short, not a raw
    /// one.
    #[error("{path}: 32 hex digits, not 64: a rig key cut short (a raw key is 32 bytes of any value); write it again with `testbed rig-keygen`")]
    CutShort {
        /// The key file.
        path: PathBuf,
    },
    /// `rig-keygen` would overwrite a file.
    #[error("{path}: already exists; rig-keygen never overwrites a key")]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// Writing a new key failed.
    #[error("{path}: cannot write the rig key: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Neither `--key-file` nor `[rig] key_file`.
    #[error("{0}: no rig key: give --key-file FILE or [rig] key_file (make one with `testbed rig-keygen FILE` and install the same file on the rig); --insecure-no-key is for a rig on loopback only")]
    NoKey(String),
    /// `--insecure-no-key` towards an address off this machine.
    #[error("{0}: --insecure-no-key is refused off loopback: a rig on a network admits only the host holding its key")]
    InsecureOffLoopback(String),
    /// The machine's random number generator failed.
    #[error("no random bytes from the operating system: {0}")]
    Random(String),
}

impl From<KeyError> for crate::error::Error {
    fn from(e: KeyError) -> Self {
        crate::error::Error::Key(e.to_string())
    }
}

/// Fills `buf` from the operating system's random number generator.
pub fn random_bytes(buf: &mut [u8]) -> Result<(), KeyError> {
    getrandom::fill(buf).map_err(|e| KeyError::Random(e.to_string()))
}

impl LinkKey {
    /// A key of these bytes.
    pub const fn from_bytes(bytes: [u8; KEY_LEN]) -> Self {
        Self(bytes)
    }

    /// The all-zero key of `--insecure-no-key` (loopback only): anyone
    /// who has read the document has it.
    pub const INSECURE: LinkKey = LinkKey([0; KEY_LEN]);

    /// A fresh random key.
    pub fn generate() -> Result<Self, KeyError> {
        let mut k = [0; KEY_LEN];
        random_bytes(&mut k)?;
        Ok(Self(k))
    }

    /// Reads a key file: 64 hex digits (surrounding whitespace ignored) or
    /// 32 raw bytes, refused when group or others have any permission on
    /// it (mode & 0o077).
    pub fn from_file(path: &Path) -> Result<Self, KeyError> {
        use std::os::unix::fs::PermissionsExt;
        let read = |source| KeyError::Read {
            path: path.to_path_buf(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(read)?;
        if !meta.is_file() && !meta.is_dir() {
            return Err(KeyError::NotAFile {
                path: path.to_path_buf(),
            });
        }
        let mode = meta.permissions().mode() & 0o7777;
        if mode & 0o077 != 0 {
            return Err(KeyError::Permissions {
                path: path.to_path_buf(),
                mode,
            });
        }
        // The file's bytes are the key: wiped when this returns.
        let bytes = zeroize::Zeroizing::new(std::fs::read(path).map_err(read)?);
        let bad = || KeyError::Format {
            path: path.to_path_buf(),
        };
        if bytes.len() == KEY_LEN && bytes.iter().all(u8::is_ascii_hexdigit) {
            return Err(KeyError::CutShort {
                path: path.to_path_buf(),
            });
        }
        if bytes.len() == KEY_LEN {
            let mut k = [0; KEY_LEN];
            k.copy_from_slice(&bytes);
            return Ok(Self(k));
        }
        let text = std::str::from_utf8(&bytes).map_err(|_| bad())?.trim();
        if text.len() != 2 * KEY_LEN || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad());
        }
        let mut k = [0; KEY_LEN];
        for (i, byte) in k.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        Ok(Self(k))
    }

    /// Writes a fresh key to a new file `path` as 64 hex digits and a
    /// newline, mode 0600; never overwrites.
    pub fn write_new(path: &Path) -> Result<(), KeyError> {
        use std::os::unix::fs::OpenOptionsExt;
        let key = Self::generate()?;
        // Appending to a file that must not exist yet: a new file.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .create_new(true)
            .mode(0o600)
            .open(path)
            .map_err(|source| match source.kind() {
                std::io::ErrorKind::AlreadyExists => KeyError::Exists {
                    path: path.to_path_buf(),
                },
                _ => KeyError::Write {
                    path: path.to_path_buf(),
                    source,
                },
            })?;
        let mut hex = zeroize::Zeroizing::new(String::with_capacity(2 * KEY_LEN + 1));
        const DIGITS: &[u8; 16] = b"0123456789abcdef";
        for b in &key.0 {
            hex.push(char::from(DIGITS[usize::from(b >> 4)]));
            hex.push(char::from(DIGITS[usize::from(b & 0xf)]));
        }
        hex.push('\n');
        f.write_all(hex.as_bytes())
            .and_then(|_| f.sync_all())
            .map_err(|source| KeyError::Write {
                path: path.to_path_buf(),
                source,
            })
    }
}

/// The key a command uses: `flag` (`--key-file`), else `scenario`
/// (`[rig] key_file`), else with `insecure` the all-zero
/// [`LinkKey::INSECURE`], allowed only when `addr` is on loopback; else
/// [`KeyError::NoKey`]. `true` with the insecure key.
pub fn choose_key(
    flag: Option<&Path>,
    scenario: Option<&Path>,
    insecure: bool,
    addr: std::net::SocketAddr,
) -> Result<(LinkKey, bool), KeyError> {
    match (flag.or(scenario), insecure) {
        (Some(f), _) => Ok((LinkKey::from_file(f)?, false)),
        (None, true) if addr.ip().is_loopback() => Ok((LinkKey::INSECURE, true)),
        (None, true) => Err(KeyError::InsecureOffLoopback(format!("udp://{addr}"))),
        (None, false) => Err(KeyError::NoKey(format!("udp://{addr}"))),
    }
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
