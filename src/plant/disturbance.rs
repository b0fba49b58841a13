//! External torques of the paper's simulation: τHR and the loads τL.

use crate::scenario::PairedSinusoid;
use nalgebra::Vector2;
use std::f64::consts::TAU;

impl PairedSinusoid {
    /// The value at `t` (s).
    #[inline]
    pub fn at(&self, t: f64) -> Vector2<f64> {
        let (s, c) = (TAU * self.frequency_hz * t).sin_cos();
        Vector2::new(self.amplitude[0] * c, self.amplitude[1] * s)
    }
}

/// (sin, cos) of a sinusoid's phase, advanced by exact rotations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phasor {
    s: f64,
    c: f64,
}

impl Phasor {
    /// The phasor rotated by `r`'s angle.
    #[inline]
    pub fn rotated(self, r: Phasor) -> Phasor {
        Phasor {
            s: self.s * r.c + self.c * r.s,
            c: self.c * r.c - self.s * r.s,
        }
    }
}

impl PairedSinusoid {
    /// The phasor of 2πft at `t` (s).
    #[inline]
    pub fn phasor(&self, t: f64) -> Phasor {
        let (s, c) = (TAU * self.frequency_hz * t).sin_cos();
        Phasor { s, c }
    }

    /// The value for a phasor from [`PairedSinusoid::phasor`].
    #[inline]
    pub fn at_phasor(&self, p: Phasor) -> Vector2<f64> {
        Vector2::new(self.amplitude[0] * p.c, self.amplitude[1] * p.s)
    }
}

/// The torques injected at the joints. They enter as part of the total
/// disturbance T of eq. (1)-(2):
/// M θ̈ + C θ̇ + G = τ − τHR − τL − f(θ̇).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbances {
    /// Human-robot interaction torque τHR; the paper's is
    /// [2cos(0.2πt); 2sin(0.2πt)].
    pub interaction: PairedSinusoid,
    /// External load τL.
    pub load: PairedSinusoid,
    /// When they act: the exercise's span on the backend's clock. They
    /// run on the exercise's own time (t − `window.start`) and are zero
    /// outside it, e.g. during a soft start or stop, which are not part of
    /// the exercise.
    pub window: Window,
}

/// A span of time `[start, end)`, s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Start, s.
    pub start: f64,
    /// End, s.
    pub end: f64,
}

impl Window {
    /// From 0 on, for ever.
    pub const ALWAYS: Self = Self {
        start: 0.0,
        end: f64::INFINITY,
    };

    /// Whether `t` is inside, to within 1 ns (sample times are sums of
    /// steps).
    #[inline]
    pub fn contains(&self, t: f64) -> bool {
        t >= self.start - 1e-9 && t < self.end - 1e-9
    }
}

impl Disturbances {
    /// The paper's τHR: amplitude 2 N·m, 0.1 Hz (0.2π rad/s).
    pub const PAPER_INTERACTION: PairedSinusoid = PairedSinusoid::PAPER_INTERACTION;

    /// Neither τHR nor a load.
    pub const NONE: Self = Self {
        interaction: PairedSinusoid::ZERO,
        load: PairedSinusoid::ZERO,
        window: Window::ALWAYS,
    };

    /// τHR and τL acting always, from t = 0.
    pub fn always(interaction: PairedSinusoid, load: PairedSinusoid) -> Self {
        Self {
            interaction,
            load,
            window: Window::ALWAYS,
        }
    }

    /// The exercise's own time at backend time `t`, if inside the window.
    #[inline]
    pub fn exercise_time(&self, t: f64) -> Option<f64> {
        self.window.contains(t).then_some(t - self.window.start)
    }

    /// τHR + τL at `t` (zero outside the window).
    #[inline]
    pub fn total(&self, t: f64) -> Vector2<f64> {
        self.exercise_time(t)
            .map_or_else(Vector2::zeros, |x| self.interaction.at(x) + self.load.at(x))
    }

    /// τHR alone at `t` (zero outside the window).
    #[inline]
    pub fn interaction_at(&self, t: f64) -> Vector2<f64> {
        self.exercise_time(t)
            .map_or_else(Vector2::zeros, |x| self.interaction.at(x))
    }
}
