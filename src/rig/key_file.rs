//! The rig key's file: read with its permissions checked, written new
//! (`testbed rig-keygen`), chosen between `--key-file`, `[rig] key_file`
//! and `--insecure-no-key`; and the operating system's random bytes for
//! keys and session nonces. The key itself is the wire's
//! ([`crate::wire::auth::LinkKey`]).

use std::io::Write as _;
use std::path::{Path, PathBuf};

use thiserror::Error;
use zeroize::Zeroize;

use crate::wire::auth::{LinkKey, KEY_LEN};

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
    /// A fresh random key.
    pub fn generate() -> Result<Self, KeyError> {
        let mut k = [0; KEY_LEN];
        random_bytes(&mut k)?;
        let key = Self::from_bytes(k);
        k.zeroize();
        Ok(key)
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
        // The key's bytes on the way to the key are wiped too.
        let mut k = zeroize::Zeroizing::new([0; KEY_LEN]);
        if bytes.len() == KEY_LEN {
            k.copy_from_slice(&bytes);
            return Ok(Self::from_bytes(*k));
        }
        let text = std::str::from_utf8(&bytes).map_err(|_| bad())?.trim();
        if text.len() != 2 * KEY_LEN || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad());
        }
        for (i, byte) in k.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|_| bad())?;
        }
        Ok(Self::from_bytes(*k))
    }

    /// Writes a fresh key to a new file `path` as 64 hex digits and a
    /// newline, mode 0600; never overwrites.
    pub fn write_new(path: &Path) -> Result<(), KeyError> {
        use std::os::unix::fs::OpenOptionsExt;
        let mut key = zeroize::Zeroizing::new([0; KEY_LEN]);
        random_bytes(&mut *key)?;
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
        for b in key.iter() {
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
