//! The host and an emulated rig in lock-step on one virtual clock, over
//! real UDP sockets on 127.0.0.1: the rig's tests give the same answer on a
//! loaded machine as on an idle one, with no retries.
//!
//! One thread runs both ends. The host's [`UdpRig`](exo_testbed::rig::UdpRig) takes
//! its time from a [`LockstepTime`], the loop from a [`LockstepClock`];
//! both read and move one virtual `now`. Whenever the host waits (for a
//! reply, or for its next tick) the [`Emulator`] is pumped first: it takes
//! every datagram the host has sent (waiting for the kernel to deliver each
//! one, however long the machine takes), answers at virtual `now`, and its
//! physics is stepped to `now`. Then the host's wait is judged on virtual
//! time: a reply on its way is read at once; if none is coming, `now` jumps
//! to the end of the wait (or to the moment a held-back reply is due). The
//! emulator's physics, faults, loss draws and watchdog therefore see the
//! same sequence of datagrams at the same virtual instants every run.
//!
//! What this cannot show is what only wall time shows (a machine that is
//! late, the real watchdogs, a signal): those stay real-time tests.

use std::cell::RefCell;
use std::io::Write;
use std::net::{SocketAddr, UdpSocket};
use std::rc::Rc;
use std::time::Duration;

use exo_testbed::rig::emulator::{Emulator, EmulatorReport};
use exo_testbed::rig::time::{wait_readable, LinkTime};
use exo_testbed::runtime::{Clock, Tick, TickGrid};

/// How long, in real time, the harness waits for a datagram the kernel
/// must deliver on loopback before it calls the link broken (a stall of
/// the machine is waited out, never taken for a lost datagram).
pub const DELIVERY_TIMEOUT: Duration = Duration::from_secs(10);

struct Inner {
    now: f64,
    emulator: Emulator,
    socket: UdpSocket,
    /// Datagrams the host has handed to its socket, and of those the ones
    /// the emulator has taken.
    host_sent: u64,
    rig_taken: u64,
    /// Datagrams the host has taken from its socket.
    host_taken: u64,
    /// Every datagram the emulator took, as it came.
    datagrams: Vec<Vec<u8>>,
    rx: [u8; 2048],
    /// The network between host and rig, if it is not a clean wire
    /// ([`Lockstep::network`]), and the datagrams it holds back: (when
    /// due, virtual s; the bytes; the sender).
    network: Option<Network>,
    held: Vec<(f64, Vec<u8>, SocketAddr)>,
}

/// What the network does to each datagram the host sends, given the
/// virtual time it was sent and its bytes: the delays, s, after which a
/// copy of it reaches the rig (`[]` drops it, `[0.0]` delivers it at once,
/// `[0.0, 0.0]` duplicates it, `[0.035]` holds it 35 ms).
pub type Network = Box<dyn FnMut(f64, &[u8]) -> Vec<f64>>;

impl Inner {
    /// The emulator takes every datagram the host has sent, at `now`.
    fn pump(&mut self) -> std::io::Result<()> {
        while self.rig_taken < self.host_sent {
            if !wait_readable(&self.socket, DELIVERY_TIMEOUT)? {
                return Err(std::io::Error::other(format!(
                    "lock-step: a datagram the host sent did not reach the emulator within {DELIVERY_TIMEOUT:?}"
                )));
            }
            let (n, from) = self.socket.recv_from(&mut self.rx)?;
            self.rig_taken += 1;
            let rx = self.rx;
            let delays = match self.network.as_mut() {
                Some(network) => network(self.now, &rx[..n]),
                None => vec![0.0],
            };
            for delay in delays {
                if delay > 0.0 {
                    self.held.push((self.now + delay, rx[..n].to_vec(), from));
                } else {
                    self.deliver(self.now, &rx[..n], from);
                }
            }
        }
        self.emulator.idle(&self.socket, self.now);
        Ok(())
    }

    /// The emulator takes `bytes` from `from` at virtual time `at`.
    fn deliver(&mut self, at: f64, bytes: &[u8], from: SocketAddr) {
        self.datagrams.push(bytes.to_vec());
        self.emulator.idle(&self.socket, at);
        self.emulator.datagram(&self.socket, at, bytes, from);
    }

    /// The held datagrams due by `t`, in the order they fall due, each at
    /// its own instant.
    fn release(&mut self, t: f64) {
        loop {
            let next = self
                .held
                .iter()
                .enumerate()
                .filter(|(_, (due, _, _))| *due <= t)
                .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
                .map(|(i, _)| i);
            let Some(i) = next else { break };
            let (due, bytes, from) = self.held.remove(i);
            self.deliver(due.max(self.now), &bytes, from);
        }
    }

    /// Moves virtual time to `t` (never back), the emulator with it: what
    /// the host sent is taken first, at the instant it was sent, so that a
    /// command acts from when it left, not from the next wait.
    fn advance(&mut self, t: f64) -> std::io::Result<()> {
        self.pump()?;
        self.release(t);
        if t > self.now {
            self.now = t;
        }
        self.emulator.idle(&self.socket, self.now);
        Ok(())
    }

    /// Datagrams the emulator sent that the host has not taken yet.
    fn pending(&self) -> bool {
        self.emulator.sent() > self.host_taken
    }
}

/// An emulator and its socket, and the virtual clock both ends share.
pub struct Lockstep {
    inner: Rc<RefCell<Inner>>,
    addr: SocketAddr,
}

impl Lockstep {
    /// `emulator` on a fresh socket on 127.0.0.1 (any free port), started
    /// with its drives off; virtual time 0.
    pub fn new(mut emulator: Emulator) -> std::io::Result<Self> {
        let socket = UdpSocket::bind("127.0.0.1:0")?;
        socket.set_nonblocking(true)?;
        let addr = socket.local_addr()?;
        emulator.start();
        Ok(Self {
            inner: Rc::new(RefCell::new(Inner {
                now: 0.0,
                emulator,
                socket,
                host_sent: 0,
                rig_taken: 0,
                host_taken: 0,
                datagrams: Vec::new(),
                rx: [0; 2048],
                network: None,
                held: Vec::new(),
            })),
            addr,
        })
    }

    /// Puts `network` between the host and the rig: every datagram the
    /// host sends goes through it ([`Network`]: dropped, delayed,
    /// duplicated), deterministically on virtual time. Only the host's
    /// side: the rig's replies go straight back.
    pub fn network(&self, network: Network) {
        self.inner.borrow_mut().network = Some(network);
    }

    /// The emulator's address: what the host's `[rig]` URL names.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The host link's clock.
    pub fn time(&self) -> LockstepTime {
        LockstepTime {
            inner: self.inner.clone(),
        }
    }

    /// The loop's clock, at control period `period` s.
    pub fn clock(&self, period: f64) -> LockstepClock {
        LockstepClock {
            inner: self.inner.clone(),
            grid: TickGrid::new(Duration::from_secs_f64(period)),
            start: 0.0,
            stalls: Vec::new(),
            after_wake: Vec::new(),
        }
    }

    /// Virtual time now, s.
    pub fn now(&self) -> f64 {
        self.inner.borrow().now
    }

    /// Lets `secs` of virtual time pass with the host silent (the rig's
    /// watchdog and session end see it), then ends the emulator: what it
    /// saw, and every datagram it took from the host, in order. Call it
    /// after the host is done (its clocks dropped).
    pub fn finish(self, silent_for: f64) -> std::io::Result<(EmulatorReport, Vec<Vec<u8>>)> {
        let t = self.now() + silent_for;
        let inner = Rc::try_unwrap(self.inner)
            .map_err(|_| std::io::Error::other("lock-step: the host's clocks are still alive"))?;
        let mut inner = inner.into_inner();
        inner.advance(t)?;
        let ended = inner
            .emulator
            .idle(&inner.socket, t)
            .unwrap_or_else(|| format!("lock-step run ended at {t:.3} s"));
        let datagrams = std::mem::take(&mut inner.datagrams);
        Ok((inner.emulator.finish(ended), datagrams))
    }
}

/// The host link's time in lock-step ([`LinkTime`]).
pub struct LockstepTime {
    inner: Rc<RefCell<Inner>>,
}

impl std::fmt::Debug for LockstepTime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LockstepTime({:.6} s)", self.inner.borrow().now)
    }
}

impl LinkTime for LockstepTime {
    fn now(&self) -> f64 {
        self.inner.borrow().now
    }

    /// The emulator takes what the host sent; a reply on its way is
    /// readable at once (the harness waits for the kernel to deliver it);
    /// else virtual time moves to the end of the wait, or to the moment a
    /// held-back reply is due, whichever comes first.
    fn wait_readable(&mut self, socket: &UdpSocket, timeout: f64) -> std::io::Result<bool> {
        let mut inner = self.inner.borrow_mut();
        let deadline = inner.now + timeout.max(0.0);
        loop {
            inner.pump()?;
            if inner.pending() {
                if !wait_readable(socket, DELIVERY_TIMEOUT)? {
                    return Err(std::io::Error::other(format!(
                        "lock-step: a reply the emulator sent did not reach the host within {DELIVERY_TIMEOUT:?}"
                    )));
                }
                return Ok(true);
            }
            if inner.now >= deadline {
                return Ok(false);
            }
            let held = inner
                .held
                .iter()
                .map(|(due, _, _)| *due)
                .fold(f64::INFINITY, f64::min);
            let next = inner
                .emulator
                .next_due()
                .map_or(deadline, |due| due.min(deadline))
                .min(held.max(inner.now));
            let now = inner.now;
            inner.advance(next.max(now))?;
        }
    }

    fn sleep(&mut self, secs: f64) {
        let mut inner = self.inner.borrow_mut();
        let t = inner.now + secs.max(0.0);
        // A broken pump shows at the next wait, which reports it.
        let _ = inner.advance(t);
    }

    fn sent(&mut self) {
        self.inner.borrow_mut().host_sent += 1;
    }

    fn received(&mut self) {
        self.inner.borrow_mut().host_taken += 1;
    }
}

/// The loop's clock in lock-step ([`Clock`]): the wall clock's
/// [`TickGrid`] on virtual time from [`Clock::start`], each tick reached
/// at once (the emulator stepped to it). A host stall
/// ([`LockstepClock::stall`]) freezes the host in its sleep: virtual time
/// goes on, the rig's physics, watchdog and faults with it, and the tick
/// wakes that much late, as a SIGSTOP'ed host does.
pub struct LockstepClock {
    inner: Rc<RefCell<Inner>>,
    grid: TickGrid,
    start: f64,
    /// (tick, how long): the host sleeps this much past that tick's
    /// deadline (ticks counted from 1 after `start`, dropped ones too).
    stalls: Vec<(u64, Duration)>,
    /// (tick, how long): the host freezes this much right after that
    /// tick woke, before the loop's read.
    after_wake: Vec<(u64, Duration)>,
}

impl LockstepClock {
    /// The host freezes for `secs` of virtual time after tick `tick`'s
    /// deadline (the first tick after [`Clock::start`] is 1; dropped ticks
    /// count): what a SIGSTOP, a page fault storm or a preempted thread
    /// does to a real host. Deterministic: the same stall at the same tick
    /// gives the same run.
    pub fn stall(mut self, tick: u64, secs: f64) -> Self {
        self.stalls
            .push((tick, Duration::from_secs_f64(secs.max(0.0))));
        self
    }

    /// The host freezes for `secs` of virtual time right after tick
    /// `tick` woke (counted as in [`LockstepClock::stall`]): after the
    /// clock read its time, before the loop's read of the rig, as a
    /// SIGSTOP that lands in the loop's work does. The tick is handed to
    /// the loop as it woke; the rig's time has gone on by `secs`.
    pub fn stall_after_wake(mut self, tick: u64, secs: f64) -> Self {
        self.after_wake
            .push((tick, Duration::from_secs_f64(secs.max(0.0))));
        self
    }
}

impl Clock for LockstepClock {
    fn missed_deadlines(&self) -> u64 {
        self.grid.missed()
    }

    fn start(&mut self) {
        self.start = self.inner.borrow().now;
        self.grid.restart();
    }

    fn tick(&mut self) -> Tick {
        let mut inner = self.inner.borrow_mut();
        let since = Duration::from_secs_f64((inner.now - self.start).max(0.0));
        let stalls = (&self.stalls[..], &self.after_wake[..]);
        let (goes_on, tick) = self.grid.stalled_tick(since, stalls);
        // A broken pump shows at the next wait, which reports it.
        let _ = inner.advance(self.start + goes_on.as_secs_f64());
        tick
    }

    fn before_read(&mut self) -> Option<Tick> {
        let now = self.inner.borrow().now - self.start;
        self.grid.reread(Duration::from_secs_f64(now.max(0.0)))
    }
}

/// A log the emulator writes into and a test reads back ([`Emulator::new`]
/// takes a `Box<dyn Write>`).
#[derive(Debug, Clone, Default)]
pub struct SharedLog(Rc<RefCell<Vec<u8>>>);

impl SharedLog {
    /// What was written so far.
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.0.borrow()).into_owned()
    }
}

impl Write for SharedLog {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}
