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
    /// A controlled stop's end of the exercise inside the window: from
    /// its start they fade to zero ([`Fade`]; [`Fade::NEVER`] until a stop).
    pub fade: Fade,
}

/// The end of the exercise's disturbances when a controlled stop begins
/// inside their window (docs/safety.md, "Disturbances in a stop"): full
/// until `start`, then linearly down to zero over `over` s (the stop's
/// move to rest), zero after; no step on the leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fade {
    /// When the fade begins (the stop's first sample), s, backend clock.
    pub start: f64,
    /// How long it takes, s (0: at once).
    pub over: f64,
}

impl Fade {
    /// No fade: the disturbances act through their whole window.
    pub const NEVER: Self = Self {
        start: f64::INFINITY,
        over: 0.0,
    };

    /// The share of the disturbances left at `t` (s): 1 before the
    /// start, 0 from `start + over` on.
    #[inline]
    pub fn factor(&self, t: f64) -> f64 {
        let x = t - self.start;
        if x < -1e-9 {
            1.0
        } else if self.over <= 0.0 {
            0.0
        } else {
            (1.0 - x / self.over).clamp(0.0, 1.0)
        }
    }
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
        fade: Fade::NEVER,
    };

    /// τHR and τL acting always, from t = 0.
    pub fn always(interaction: PairedSinusoid, load: PairedSinusoid) -> Self {
        Self {
            interaction,
            load,
            window: Window::ALWAYS,
            fade: Fade::NEVER,
        }
    }

    /// The exercise's own time at backend time `t`, if inside the window.
    #[inline]
    pub fn exercise_time(&self, t: f64) -> Option<f64> {
        self.window.contains(t).then_some(t - self.window.start)
    }

    /// τHR + τL at `t` (zero outside the window, faded by a stop).
    #[inline]
    pub fn total(&self, t: f64) -> Vector2<f64> {
        self.exercise_time(t).map_or_else(Vector2::zeros, |x| {
            (self.interaction.at(x) + self.load.at(x)) * self.fade.factor(t)
        })
    }

    /// τHR alone at `t` (zero outside the window, faded by a stop).
    #[inline]
    pub fn interaction_at(&self, t: f64) -> Vector2<f64> {
        self.exercise_time(t).map_or_else(Vector2::zeros, |x| {
            self.interaction.at(x) * self.fade.factor(t)
        })
    }
}

/// τHR + τL (N·m, joint space) evaluated along a fixed-step integrator by
/// rotating their phasors half a step `dt` at a time: no sin/cos per stage.
/// Re-anchored to exact values by [`DisturbanceClock::anchor`] (the analytic
/// plant does so every control period); zero for a period that starts
/// outside the disturbances' window.
#[derive(Debug, Clone)]
pub struct DisturbanceClock {
    d: Disturbances,
    phasors: [Phasor; 2],
    half: [Phasor; 2],
    on: bool,
    /// The stop's fade at the last anchor, held until the next.
    scale: f64,
}

impl DisturbanceClock {
    /// A clock at t = 0 for an integrator step of `dt` (s).
    pub fn new(d: Disturbances, dt: f64) -> Self {
        Self {
            d,
            phasors: [d.interaction.phasor(0.0), d.load.phasor(0.0)],
            half: [d.interaction.phasor(dt / 2.0), d.load.phasor(dt / 2.0)],
            on: d.window.contains(0.0),
            scale: d.fade.factor(0.0),
        }
    }

    /// A controlled stop's fade of the disturbances (from the next anchor).
    pub fn fade(&mut self, fade: Fade) {
        self.d.fade = fade;
    }

    /// The disturbances it evaluates, their fade included.
    pub fn disturbances(&self) -> &Disturbances {
        &self.d
    }

    /// Resets the phasors to exact values at backend time `t` (and the
    /// stop's fade, held until the next anchor).
    pub fn anchor(&mut self, t: f64) -> Vector2<f64> {
        self.scale = self.d.fade.factor(t);
        match self.d.exercise_time(t) {
            Some(x) => {
                self.on = true;
                self.phasors = [self.d.interaction.phasor(x), self.d.load.phasor(x)];
            }
            None => self.on = false,
        }
        self.value()
    }

    /// The current value, N·m.
    #[inline]
    pub fn value(&self) -> Vector2<f64> {
        if !self.on {
            return Vector2::zeros();
        }
        (self.d.interaction.at_phasor(self.phasors[0]) + self.d.load.at_phasor(self.phasors[1]))
            * self.scale
    }

    /// Advances by `dt / 2` and returns the value there, N·m.
    #[inline]
    pub fn advance_half(&mut self) -> Vector2<f64> {
        self.phasors = [
            self.phasors[0].rotated(self.half[0]),
            self.phasors[1].rotated(self.half[1]),
        ];
        self.value()
    }
}
