//! The shape of a planned move: a quintic Hermite between two endpoints,
//! with a knee lift added by a smooth bump. Shared by the plan (its
//! moves' speeds and samples) and the deck (a move's clearance over it).

use nalgebra::Vector2;

use crate::reference::RefSample;

/// A move's end: pose, rad, and velocity, rad/s (acceleration 0).
pub(super) type Endpoint = (Vector2<f64>, Vector2<f64>);

/// The quintic Hermite from `from` to `to` over `len` s, at `tau` s:
/// positions and velocities as given at both ends, accelerations 0.
fn hermite(from: Endpoint, to: Endpoint, tau: f64, len: f64) -> RefSample {
    let x = (tau / len).clamp(0.0, 1.0);
    let (x2, x3, x4, x5) = (x * x, x * x * x, x.powi(4), x.powi(5));
    // Basis (value, d/dx, d²/dx²) for p0, v0·len, v1·len, p1.
    let h0 = (
        1.0 - 10.0 * x3 + 15.0 * x4 - 6.0 * x5,
        -30.0 * x2 + 60.0 * x3 - 30.0 * x4,
        -60.0 * x + 180.0 * x2 - 120.0 * x3,
    );
    let h1 = (
        x - 6.0 * x3 + 8.0 * x4 - 3.0 * x5,
        1.0 - 18.0 * x2 + 32.0 * x3 - 15.0 * x4,
        -36.0 * x + 96.0 * x2 - 60.0 * x3,
    );
    let h4 = (
        -4.0 * x3 + 7.0 * x4 - 3.0 * x5,
        -12.0 * x2 + 28.0 * x3 - 15.0 * x4,
        -24.0 * x + 84.0 * x2 - 60.0 * x3,
    );
    let h5 = (1.0 - h0.0, -h0.1, -h0.2);
    let ((p0, v0), (p1, v1)) = (from, to);
    let at =
        |b0: f64, b1: f64, b4: f64, b5: f64| p0 * b0 + v0 * (len * b1) + v1 * (len * b4) + p1 * b5;
    RefSample {
        theta: at(h0.0, h1.0, h4.0, h5.0),
        theta_dot: at(h0.1, h1.1, h4.1, h5.1) / len,
        theta_ddot: at(h0.2, h1.2, h4.2, h5.2) / (len * len),
    }
}

/// 64 x³ (1 − x)³ and its first two derivatives: 0 with zero slope and
/// curvature at 0 and 1, 1 at the middle.
fn bump(x: f64) -> (f64, f64, f64) {
    let y = 1.0 - x;
    (
        64.0 * x.powi(3) * y.powi(3),
        192.0 * x * x * y * y * (1.0 - 2.0 * x),
        384.0 * x * y * ((1.0 - 2.0 * x).powi(2) - x * y),
    )
}

/// [`hermite`] with knee flexion `lift` (rad) added by [`bump`].
pub(super) fn lifted_move(
    from: Endpoint,
    to: Endpoint,
    lift: f64,
    tau: f64,
    len: f64,
) -> RefSample {
    let mut r = hermite(from, to, tau, len);
    if lift != 0.0 {
        let (b, b1, b2) = bump((tau / len).clamp(0.0, 1.0));
        r.theta[1] += lift * b;
        r.theta_dot[1] += lift * b1 / len;
        r.theta_ddot[1] += lift * b2 / (len * len);
    }
    r
}
