//! The rig's wire protocol, version 3 (`docs/rig-protocol.md`): four
//! little-endian datagrams (a session's hello and its answer, the command,
//! the measurement), each with magic, version, kind, length, sequence
//! number, the sender's monotonic timestamp, a 16-byte tag
//! ([`super::auth`]) and a CRC-32. Encoding and decoding are pure
//! functions on byte slices, apart from any socket, so they can be tested
//! and fuzzed without a network.

use thiserror::Error;

use super::auth::{SessionAuth, NONCE_LEN, TAG_LEN};

/// `"EXOT"` as the first four bytes.
pub const MAGIC: [u8; 4] = *b"EXOT";
/// The protocol version this build speaks (version 1, without
/// authentication, and version 2, whose command carried no damping, are
/// no longer spoken: `docs/rig-protocol.md`).
pub const VERSION: u8 = 3;
/// Bytes of the header every datagram starts with.
pub const HEADER_LEN: usize = 20;
/// Bytes after the payload: the tag, then the CRC-32.
pub const TRAILER_LEN: usize = TAG_LEN + 4;
/// Bytes of a [`Kind::Command`] datagram, tag and CRC included.
pub const COMMAND_LEN: usize = 48 + TRAILER_LEN;
/// Bytes of a [`Kind::Measurement`] datagram, tag and CRC included.
pub const MEASUREMENT_LEN: usize = 60 + TRAILER_LEN;
/// Bytes of a [`Kind::Hello`] datagram.
pub const HELLO_LEN: usize = 36 + TRAILER_LEN;
/// Bytes of a [`Kind::HelloAck`] datagram.
pub const HELLO_ACK_LEN: usize = 56 + TRAILER_LEN;
/// The largest datagram of this version.
pub const MAX_LEN: usize = MEASUREMENT_LEN;

/// Which datagram.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// Rig → host: the sensors at one instant.
    Measurement = 1,
    /// Host → rig: the drive command, and the heartbeat.
    Command = 2,
    /// Host → rig: opens a session with the host's nonce.
    Hello = 3,
    /// Rig → host: answers a hello with the rig's nonce.
    HelloAck = 4,
}

impl Kind {
    /// The kind of byte `b`, and its datagram's length.
    fn of(b: u8) -> Option<(Kind, usize)> {
        Some(match b {
            1 => (Kind::Measurement, MEASUREMENT_LEN),
            2 => (Kind::Command, COMMAND_LEN),
            3 => (Kind::Hello, HELLO_LEN),
            4 => (Kind::HelloAck, HELLO_ACK_LEN),
            _ => return None,
        })
    }
}

/// Command flag: drives enabled (else zero torque, drives off).
pub const FLAG_ENABLE: u8 = 1 << 0;
/// Command flag: reply with a measurement sampled now (a poll).
pub const FLAG_REQUEST: u8 = 1 << 1;
/// Command flag: the values are motor currents, A (else joint torques,
/// N·m).
pub const FLAG_CURRENT: u8 = 1 << 2;
/// Command flag: the values are winding voltages, V (`[rig] voltage`).
pub const FLAG_VOLTAGE: u8 = 1 << 3;
/// Command flag: the host is in a controlled stop (category 1), bringing
/// the leg to rest; the exercise has ended.
pub const FLAG_STOPPING: u8 = 1 << 4;

/// How fast the host's clock and the rig's may drift apart, s/s: each
/// side's floor of their offset may rise this fast since it last moved
/// (docs/rig-protocol.md, "Only fresh commands", and the host's period,
/// step 3). 100 ppm, a crystal's tolerance twice over.
pub const CLOCK_DRIFT: f64 = 100e-6;

/// Status bit: the emergency stop is pressed.
pub const STATUS_ESTOP: u16 = 1 << 0;
/// Status bit: a drive reports a fault.
pub const STATUS_DRIVE_FAULT: u16 = 1 << 1;
/// Status bit: the drives are enabled.
pub const STATUS_DRIVES_ENABLED: u16 = 1 << 2;
/// Status bit: the encoders read valid angles.
pub const STATUS_ENCODERS_VALID: u16 = 1 << 3;
/// Status bit: the strap force sensors read valid values.
pub const STATUS_FORCE_VALID: u16 = 1 << 4;
/// Status bit: the velocities are measured (else ignore them).
pub const STATUS_VELOCITY_VALID: u16 = 1 << 5;
/// Status bit: the rig's own watchdog disabled the drives (no valid
/// command in time); latched until the next enabling command.
pub const STATUS_RIG_WATCHDOG: u16 = 1 << 6;
/// Status bit 7: the rig has no strap (interaction) force sensors; the
/// host ignores the τHR fields, and bit 4 concerns the foot sensor only.
pub const STATUS_NO_STRAP_SENSORS: u16 = 1 << 7;
/// Status bit 8: the rig has no foot force sensor; the host ignores Fz,
/// and bit 4 concerns the strap sensors only.
pub const STATUS_NO_FOOT_SENSOR: u16 = 1 << 8;

/// The header fields every datagram carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Which datagram.
    pub kind: Kind,
    /// The sender's sequence number: +1 per datagram it sends, wrapping.
    pub seq: u32,
    /// The sender's monotonic clock when it sent the datagram, µs.
    pub timestamp_us: u64,
}

/// Host → rig: the drive command. Every command is also the heartbeat the
/// rig's watchdog waits for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandMsg {
    /// The host's control tick this command belongs to (a poll's retries
    /// repeat it).
    pub tick: u32,
    /// [`FLAG_ENABLE`], [`FLAG_REQUEST`], [`FLAG_CURRENT`].
    pub flags: u8,
    /// `[hip, knee]`: joint torque, N·m, or motor current, A
    /// ([`FLAG_CURRENT`]).
    pub value: [f32; 2],
    /// The rig disables its drives if no valid command arrives for this
    /// long, µs (0: the rig's own default).
    pub watchdog_us: u32,
    /// `[hip, knee]`: the damping D the drives add at their own rate,
    /// τ − D θ̇ with their own velocity, N·m·s/rad (0: none; an
    /// interaction stop's hold, [`crate::plant::Command::damping`]).
    pub damping: [f32; 2],
}

/// Rig → host: the sensors, sampled when a poll arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeasurementMsg {
    /// Sequence number of the command (poll) this answers.
    pub ack: u32,
    /// That command's tick.
    pub tick: u32,
    /// `STATUS_*` bits.
    pub status: u16,
    /// Encoder angles `[hip, knee]`, rad.
    pub theta: [f32; 2],
    /// Joint velocities `[hip, knee]`, rad/s (valid with
    /// [`STATUS_VELOCITY_VALID`]).
    pub theta_dot: [f32; 2],
    /// Interaction torque τHR from the strap force sensors `[hip, knee]`,
    /// N·m, in the sign it enters eq. (2).
    pub tau_hr: [f32; 2],
    /// Normal force of the ground on the foot, N.
    pub foot_force: f32,
}

/// Rig → host: the answer to a hello.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HelloAckMsg {
    /// Sequence number of the hello this answers.
    pub ack: u32,
    /// The host's nonce, from that hello.
    pub host_nonce: [u8; NONCE_LEN],
    /// The rig's fresh nonce for the session.
    pub rig_nonce: [u8; NONCE_LEN],
}

/// A decoded datagram.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Datagram {
    /// Host → rig.
    Command(Header, CommandMsg),
    /// Rig → host.
    Measurement(Header, MeasurementMsg),
    /// Host → rig: a session's first datagram, with the host's nonce.
    Hello(Header, [u8; NONCE_LEN]),
    /// Rig → host: the rig's nonce.
    HelloAck(Header, HelloAckMsg),
}

impl Datagram {
    /// Its header.
    pub fn header(&self) -> &Header {
        match self {
            Datagram::Command(h, _)
            | Datagram::Measurement(h, _)
            | Datagram::Hello(h, _)
            | Datagram::HelloAck(h, _) => h,
        }
    }
}

/// Why a datagram was rejected. Every rejection is counted by reason
/// ([`crate::rig::LinkStats`]); a rejected datagram is never used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum Reject {
    /// Shorter than its header, or than its kind's length.
    #[error("truncated datagram")]
    Truncated,
    /// Longer than its kind's length, or its length field disagrees.
    #[error("datagram length does not match its kind")]
    BadLength,
    /// Does not start with `EXOT`.
    #[error("bad magic")]
    BadMagic,
    /// A protocol version this build does not speak.
    #[error("unsupported protocol version")]
    BadVersion,
    /// An unknown kind, or a kind this end does not receive.
    #[error("unexpected datagram kind")]
    BadKind,
    /// The CRC-32 does not match the bytes.
    #[error("CRC-32 mismatch")]
    BadCrc,
    /// The tag does not match: no key, another key, or another session.
    #[error("bad MAC (not this session's key and nonces)")]
    BadMac,
    /// The same sequence number as the last one accepted.
    #[error("duplicate sequence number")]
    Duplicate,
    /// A sequence number (or timestamp) older than the last one accepted.
    #[error("out of order")]
    OutOfOrder,
    /// Valid, but it answers a poll older than the current one (host), or
    /// a command older than the rig's watchdog on the clocks' offset (rig).
    #[error("stale (answers an earlier poll, or older than the rig's watchdog)")]
    Stale,
}

impl Reject {
    /// Every reason, in the order of [`Reject::index`].
    pub const ALL: [Reject; 10] = [
        Reject::Truncated,
        Reject::BadLength,
        Reject::BadMagic,
        Reject::BadVersion,
        Reject::BadKind,
        Reject::BadCrc,
        Reject::BadMac,
        Reject::Duplicate,
        Reject::OutOfOrder,
        Reject::Stale,
    ];

    /// Position in [`Reject::ALL`] (its counter in [`crate::rig::link::Rejected`]).
    pub fn index(self) -> usize {
        self as usize
    }

    /// Short name, as in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Reject::Truncated => "truncated",
            Reject::BadLength => "bad_length",
            Reject::BadMagic => "bad_magic",
            Reject::BadVersion => "bad_version",
            Reject::BadKind => "bad_kind",
            Reject::BadCrc => "bad_crc",
            Reject::BadMac => "bad_mac",
            Reject::Duplicate => "duplicate",
            Reject::OutOfOrder => "out_of_order",
            Reject::Stale => "stale",
        }
    }
}

/// CRC-32/ISO-HDLC (the zlib and Ethernet CRC: polynomial 0x04C11DB7
/// reflected, initial value and final XOR 0xFFFFFFFF) of `bytes`.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

fn put_header(buf: &mut [u8], h: &Header, len: usize) {
    buf[0..4].copy_from_slice(&MAGIC);
    buf[4] = VERSION;
    buf[5] = h.kind as u8;
    buf[6..8].copy_from_slice(&(len as u16).to_le_bytes());
    buf[8..12].copy_from_slice(&h.seq.to_le_bytes());
    buf[12..20].copy_from_slice(&h.timestamp_us.to_le_bytes());
}

fn put_f32s(buf: &mut [u8], at: usize, v: &[f32]) {
    for (i, x) in v.iter().enumerate() {
        buf[at + 4 * i..at + 4 * i + 4].copy_from_slice(&x.to_le_bytes());
    }
}

/// The tag over bytes 0 … len − 21, then the CRC over 0 … len − 5.
fn seal(buf: &mut [u8], len: usize, auth: &SessionAuth) {
    let tag = auth.tag(&buf[..len - TRAILER_LEN]);
    buf[len - TRAILER_LEN..len - 4].copy_from_slice(&tag);
    let crc = crc32(&buf[..len - 4]);
    buf[len - 4..len].copy_from_slice(&crc.to_le_bytes());
}

/// One datagram of `kind` and length `len` into `buf`: the header, the
/// payload `body` writes (bytes 20 on), then the tag and the CRC; returns
/// `len`. Every encoder below is this with its own payload.
fn frame(
    buf: &mut [u8; MAX_LEN],
    (kind, seq, timestamp_us): (Kind, u32, u64),
    len: usize,
    auth: &SessionAuth,
    body: impl FnOnce(&mut [u8; MAX_LEN]),
) -> usize {
    let h = Header {
        kind,
        seq,
        timestamp_us,
    };
    put_header(buf, &h, len);
    body(buf);
    seal(buf, len, auth);
    len
}

/// Writes a command datagram into `buf`; returns its length
/// ([`COMMAND_LEN`]).
pub fn encode_command(
    buf: &mut [u8; MAX_LEN],
    seq: u32,
    timestamp_us: u64,
    c: &CommandMsg,
    auth: &SessionAuth,
) -> usize {
    frame(
        buf,
        (Kind::Command, seq, timestamp_us),
        COMMAND_LEN,
        auth,
        |buf| {
            buf[20..24].copy_from_slice(&c.tick.to_le_bytes());
            buf[24] = c.flags;
            buf[25..28].fill(0);
            put_f32s(buf, 28, &c.value);
            buf[36..40].copy_from_slice(&c.watchdog_us.to_le_bytes());
            put_f32s(buf, 40, &c.damping);
        },
    )
}

/// Writes a measurement datagram into `buf`; returns its length
/// ([`MEASUREMENT_LEN`]).
pub fn encode_measurement(
    buf: &mut [u8; MAX_LEN],
    seq: u32,
    timestamp_us: u64,
    m: &MeasurementMsg,
    auth: &SessionAuth,
) -> usize {
    let head = (Kind::Measurement, seq, timestamp_us);
    frame(buf, head, MEASUREMENT_LEN, auth, |buf| {
        buf[20..24].copy_from_slice(&m.ack.to_le_bytes());
        buf[24..28].copy_from_slice(&m.tick.to_le_bytes());
        buf[28..30].copy_from_slice(&m.status.to_le_bytes());
        buf[30..32].fill(0);
        put_f32s(buf, 32, &m.theta);
        put_f32s(buf, 40, &m.theta_dot);
        put_f32s(buf, 48, &m.tau_hr);
        put_f32s(buf, 56, &[m.foot_force]);
    })
}

/// Writes a hello carrying `auth`'s host nonce (its rig nonce must be all
/// zero: the rig has not answered yet) into `buf`; returns its length
/// ([`HELLO_LEN`]).
pub fn encode_hello(
    buf: &mut [u8; MAX_LEN],
    seq: u32,
    timestamp_us: u64,
    auth: &SessionAuth,
) -> usize {
    frame(
        buf,
        (Kind::Hello, seq, timestamp_us),
        HELLO_LEN,
        auth,
        |buf| {
            buf[20..36].copy_from_slice(&auth.host_nonce);
        },
    )
}

/// Writes the answer to the hello with sequence number `ack`, carrying
/// both of `auth`'s nonces, into `buf`; returns its length
/// ([`HELLO_ACK_LEN`]).
pub fn encode_hello_ack(
    buf: &mut [u8; MAX_LEN],
    seq: u32,
    timestamp_us: u64,
    ack: u32,
    auth: &SessionAuth,
) -> usize {
    let head = (Kind::HelloAck, seq, timestamp_us);
    frame(buf, head, HELLO_ACK_LEN, auth, |buf| {
        buf[20..24].copy_from_slice(&ack.to_le_bytes());
        buf[24..40].copy_from_slice(&auth.host_nonce);
        buf[40..56].copy_from_slice(&auth.rig_nonce);
    })
}

/// Checks the tag of a datagram [`decode`] accepted against `auth`:
/// [`Reject::BadMac`] unless it is this session's.
pub fn authenticate(bytes: &[u8], auth: &SessionAuth) -> Result<(), Reject> {
    let len = bytes.len();
    if len < HEADER_LEN + TRAILER_LEN {
        return Err(Reject::Truncated);
    }
    if auth.verify(
        &bytes[..len - TRAILER_LEN],
        &bytes[len - TRAILER_LEN..len - 4],
    ) {
        Ok(())
    } else {
        Err(Reject::BadMac)
    }
}

/// [`decode`], then [`authenticate`] against `auth`.
pub fn decode_authenticated(bytes: &[u8], auth: &SessionAuth) -> Result<Datagram, Reject> {
    let d = decode(bytes)?;
    authenticate(bytes, auth)?;
    Ok(d)
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_bits(u32_at(b, at))
}

/// Decodes one datagram, checking in this order: header length, magic,
/// version, kind, length field and size, CRC. The tag is checked by
/// [`authenticate`], which needs the session. Values are not judged here
/// (a NaN angle decodes; the safety monitor latches on it).
pub fn decode(bytes: &[u8]) -> Result<Datagram, Reject> {
    if bytes.len() < HEADER_LEN {
        return Err(Reject::Truncated);
    }
    if bytes[0..4] != MAGIC {
        return Err(Reject::BadMagic);
    }
    if bytes[4] != VERSION {
        return Err(Reject::BadVersion);
    }
    let Some((kind, len)) = Kind::of(bytes[5]) else {
        return Err(Reject::BadKind);
    };
    if bytes.len() < len {
        return Err(Reject::Truncated);
    }
    if bytes.len() > len || u16_at(bytes, 6) as usize != len {
        return Err(Reject::BadLength);
    }
    if crc32(&bytes[..len - 4]) != u32_at(bytes, len - 4) {
        return Err(Reject::BadCrc);
    }
    let header = Header {
        kind,
        seq: u32_at(bytes, 8),
        timestamp_us: u64::from_le_bytes(bytes[12..20].try_into().map_err(|_| Reject::Truncated)?),
    };
    let f2 = |at| [f32_at(bytes, at), f32_at(bytes, at + 4)];
    let nonce = |at: usize| {
        let mut n = [0; NONCE_LEN];
        n.copy_from_slice(&bytes[at..at + NONCE_LEN]);
        n
    };
    Ok(match kind {
        Kind::Hello => Datagram::Hello(header, nonce(20)),
        Kind::HelloAck => Datagram::HelloAck(
            header,
            HelloAckMsg {
                ack: u32_at(bytes, 20),
                host_nonce: nonce(24),
                rig_nonce: nonce(40),
            },
        ),
        Kind::Command => Datagram::Command(
            header,
            CommandMsg {
                tick: u32_at(bytes, 20),
                flags: bytes[24],
                value: f2(28),
                watchdog_us: u32_at(bytes, 36),
                damping: f2(40),
            },
        ),
        Kind::Measurement => Datagram::Measurement(
            header,
            MeasurementMsg {
                ack: u32_at(bytes, 20),
                tick: u32_at(bytes, 24),
                status: u16_at(bytes, 28),
                theta: f2(32),
                theta_dot: f2(40),
                tau_hr: f2(48),
                foot_force: f32_at(bytes, 56),
            },
        ),
    })
}

/// Whether sequence number `a` comes after `b`, in serial-number arithmetic
/// (RFC 1982): correct across the wrap at 2³².
pub fn seq_after(a: u32, b: u32) -> bool {
    (a.wrapping_sub(b) as i32) > 0
}

/// Accepts one end's stream of datagrams in order: each accepted one must
/// have a later sequence number and a timestamp no earlier than the last
/// accepted one's. Pure state, no socket.
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceFilter {
    last: Option<(u32, u64)>,
}

impl SequenceFilter {
    /// Checks `h` against the last accepted header; accepts it (and
    /// remembers it) or says why not.
    pub fn accept(&mut self, h: &Header) -> Result<(), Reject> {
        if let Some((seq, ts)) = self.last {
            if h.seq == seq {
                return Err(Reject::Duplicate);
            }
            if !seq_after(h.seq, seq) || h.timestamp_us < ts {
                return Err(Reject::OutOfOrder);
            }
        }
        self.last = Some((h.seq, h.timestamp_us));
        Ok(())
    }

    /// Forgets the stream (a new session).
    pub fn reset(&mut self) {
        self.last = None;
    }
}
