//! Where the host side of the rig link takes its time from: the machine's
//! monotonic clock ([`RealTime`], for a rig), or a virtual clock stepped in
//! lock-step with an emulated rig (the tests' harness, `tests/rig_loopback/harness.rs`, for tests that must
//! give the same answer on a loaded machine as on an idle one).
//!
//! [`super::udp::UdpRig`] never reads `Instant` or sleeps by itself: every
//! timestamp, every reply window and every pause goes through a
//! [`LinkTime`], so the same backend code runs in both.

use std::io::ErrorKind;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

/// The host link's clock and its waits. Times are seconds since the
/// clock's own origin (monotonic, never going back).
pub trait LinkTime: std::fmt::Debug {
    /// Now, s since this clock's origin.
    fn now(&self) -> f64;

    /// Waits until `socket` has a datagram to read, at most `timeout` s;
    /// whether one is there. An interrupted wait reports nothing ready.
    fn wait_readable(&mut self, socket: &UdpSocket, timeout: f64) -> std::io::Result<bool>;

    /// Waits `secs` s.
    fn sleep(&mut self, secs: f64);

    /// Told after every datagram the host handed to its socket (a
    /// lock-step clock counts what the rig has yet to take). Default:
    /// nothing.
    fn sent(&mut self) {}

    /// Told after every datagram the host took from its socket. Default:
    /// nothing.
    fn received(&mut self) {}
}

/// The machine's monotonic clock: ppoll(2) for the waits (nanosecond
/// resolution; a socket's SO_RCVTIMEO rounds up to scheduler ticks, as much
/// as 4 ms, longer than a 1 kHz period), `thread::sleep` for the pauses.
#[derive(Debug, Clone, Copy)]
pub struct RealTime {
    origin: Instant,
}

impl RealTime {
    /// A clock whose origin is now.
    pub fn new() -> Self {
        Self {
            origin: Instant::now(),
        }
    }
}

impl Default for RealTime {
    fn default() -> Self {
        Self::new()
    }
}

impl LinkTime for RealTime {
    fn now(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }

    fn wait_readable(&mut self, socket: &UdpSocket, timeout: f64) -> std::io::Result<bool> {
        wait_readable(socket, Duration::from_secs_f64(timeout.max(0.0)))
    }

    fn sleep(&mut self, secs: f64) {
        if secs > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(secs));
        }
    }
}

/// Waits until `socket` has a datagram to read, at most `timeout`: ppoll(2).
/// An interrupted wait (a signal) reports nothing ready; the caller's
/// deadline logic goes on.
pub fn wait_readable(socket: &UdpSocket, timeout: Duration) -> std::io::Result<bool> {
    use std::os::fd::AsRawFd;
    let mut fd = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    let ts = libc::timespec {
        tv_sec: timeout.as_secs() as libc::time_t,
        tv_nsec: timeout.subsec_nanos() as libc::c_long,
    };
    // SAFETY: one valid pollfd, a valid timespec, no signal mask.
    let rc = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
    if rc < 0 {
        let e = std::io::Error::last_os_error();
        return if e.kind() == ErrorKind::Interrupted {
            Ok(false)
        } else {
            Err(e)
        };
    }
    Ok(rc > 0)
}
