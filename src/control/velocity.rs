//! Joint velocity from the encoder angle, over the real time between the
//! angles it differences.

use nalgebra::Vector2;

/// Backward-difference velocity `[hip, knee]`, rad/s. Two periods of motion
/// (a lost sample, a dropped tick) are divided by two periods, never by one.
#[derive(Debug, Clone, Default)]
pub struct EncoderVelocity {
    last_theta: Option<Vector2<f64>>,
    /// Time since `last_theta` was taken, less the coming update's dt: the
    /// periods that had no measurement ([`EncoderVelocity::skip`]), s.
    skipped: f64,
    /// The last estimate, rad/s.
    last: Vector2<f64>,
}

impl EncoderVelocity {
    /// The velocity at angle `theta` (rad), read `dt` s after the previous
    /// call (plus any periods skipped since); 0 on the first angle.
    pub fn update(&mut self, theta: &Vector2<f64>, dt: f64) -> Vector2<f64> {
        let elapsed = self.skipped + dt;
        self.skipped = 0.0;
        let v = self
            .last_theta
            .map(|p| (theta - p) / elapsed)
            .unwrap_or_else(Vector2::zeros);
        self.last_theta = Some(*theta);
        self.last = v;
        v
    }

    /// A period of `dt` s with no angle: the next
    /// [`EncoderVelocity::update`] spans it too.
    pub fn skip(&mut self, dt: f64) {
        self.skipped += dt;
    }

    /// The last estimate, rad/s (0 before two angles).
    pub fn last(&self) -> Vector2<f64> {
        self.last
    }

    /// Forgets every angle.
    pub fn reset(&mut self) {
        *self = Self::default();
    }
}
