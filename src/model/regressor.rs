//! The two-link model as linear in its parameters, τ = Y(θ, θ̇, θ̈) π:
//! eq. (1)-(5) with the armature on M's diagonal and joint friction, in the
//! base parameters that joint torques can identify.
//!
//! Of the paper's m1, m2, d1, d2, I1, I2 (l1, l2 are the frame's lengths,
//! known), eq. (3)-(5) hold only four combinations. A real link's centre
//! of mass also sits off its line (a foot forward of the ankle), by e1, e2
//! forward of the thigh's and the shank's axis, which eq. (3)-(5) leave
//! out (e = 0); with those, the armature and the friction of
//! [`crate::scenario::Friction`] the base set is
//!
//! | # | name | combination | unit |
//! |---|---|---|---|
//! | 0 | `zz1` | m1 (d1² + e1²) + m2 l1² + I1 + Ja1 | kg·m² |
//! | 1 | `zz2` | m2 (d2² + e2²) + I2 | kg·m² |
//! | 2 | `mx1` | m1 d1 + m2 l1 | kg·m |
//! | 3 | `mx2` | m2 d2 | kg·m |
//! | 4 | `my1` | m1 e1 | kg·m |
//! | 5 | `my2` | m2 e2 | kg·m |
//! | 6 | `ja2` | Ja2, the knee's armature | kg·m² |
//! | 7, 8 | `fv1`, `fc1` | the hip's viscous and Coulomb friction | N·m·s/rad, N·m |
//! | 9, 10 | `fv2`, `fc2` | the knee's | N·m·s/rad, N·m |
//!
//! The hip's armature Ja1 multiplies θ̈1 in τ1 only, as `zz1` does, so it
//! cannot be told from the thigh's inertia; the knee's Ja2 multiplies θ̈2
//! in τ2 only, where `zz2` multiplies θ̈1 + θ̈2 in both rows, so it can.
//! The coupling m2 l1 d2 cos θ2 of eq. (3)-(4) is l1 (`mx2` cos θ2 − `my2`
//! sin θ2), and the gravity of a link adds g · `my` cos of its absolute
//! angle.

use nalgebra::{DMatrix, SMatrix, SVector, Vector2};

use super::TwoLinkParams;
use crate::scenario::Friction;

/// The number of base parameters.
pub const BASE_PARAMS: usize = 11;

/// The base parameters' names, in the order of [`BaseParams`].
pub const BASE_NAMES: [&str; BASE_PARAMS] = [
    "zz1", "zz2", "mx1", "mx2", "my1", "my2", "ja2", "fv1", "fc1", "fv2", "fc2",
];

/// What each base parameter is, in the paper's notation.
pub const BASE_MEANINGS: [&str; BASE_PARAMS] = [
    "m1 (d1^2 + e1^2) + m2 l1^2 + I1 + Ja1",
    "m2 (d2^2 + e2^2) + I2",
    "m1 d1 + m2 l1",
    "m2 d2",
    "m1 e1 (thigh centre of mass forward of its line)",
    "m2 e2 (shank centre of mass forward of its line)",
    "knee armature Ja2",
    "hip viscous friction",
    "hip Coulomb friction",
    "knee viscous friction",
    "knee Coulomb friction",
];

/// The base parameters' units.
pub const BASE_UNITS: [&str; BASE_PARAMS] = [
    "kg m^2",
    "kg m^2",
    "kg m",
    "kg m",
    "kg m",
    "kg m",
    "kg m^2",
    "N m s/rad",
    "N m",
    "N m s/rad",
    "N m",
];

/// The velocity that smooths the Coulomb term, rad/s: friction is
/// `coulomb · tanh(θ̇ / COULOMB_VELOCITY)`, as the plants apply it.
pub const COULOMB_VELOCITY: f64 = 0.01;

/// A base parameter vector π, in the order of [`BASE_NAMES`].
pub type BaseParams = SVector<f64, BASE_PARAMS>;

/// The regressor of one sample: two rows (hip, knee), one column per base
/// parameter.
pub type RegressorRow = SMatrix<f64, 2, BASE_PARAMS>;

/// π of a parameter set and its friction (`my1` = m1 e1, `my2` = m2 e2: 0
/// for centres of mass on the links' lines, as in the paper).
pub fn base_params(p: &TwoLinkParams, friction: &Friction) -> BaseParams {
    BaseParams::from([
        p.m1 * (p.d1 * p.d1 + p.e1 * p.e1) + p.m2 * p.l1 * p.l1 + p.i1 + p.armature[0],
        p.m2 * (p.d2 * p.d2 + p.e2 * p.e2) + p.i2,
        p.m1 * p.d1 + p.m2 * p.l1,
        p.m2 * p.d2,
        p.m1 * p.e1,
        p.m2 * p.e2,
        p.armature[1],
        friction.viscous[0],
        friction.coulomb[0],
        friction.viscous[1],
        friction.coulomb[1],
    ])
}

/// Y(θ, θ̇, θ̈) for thigh length `l1` (m) and gravity `g` (m/s²): the joint
/// torques (N·m) are `Y · π`, eq. (1)-(5) plus armature and friction.
pub fn regressor(
    l1: f64,
    g: f64,
    q: &Vector2<f64>,
    qd: &Vector2<f64>,
    qdd: &Vector2<f64>,
) -> RegressorRow {
    let (s1, c1) = q[0].sin_cos();
    let (s2, c2) = q[1].sin_cos();
    let (s12, c12) = (q[0] + q[1]).sin_cos();
    let sum = qdd[0] + qdd[1];
    let mut y = RegressorRow::zeros();
    // τ1 = zz1 θ̈1 + zz2 (θ̈1 + θ̈2)
    //      + mx2 [l1 (c2 (2θ̈1 + θ̈2) − s2 θ̇2 (2θ̇1 + θ̇2)) + g s12] + mx1 g s1
    y[(0, 0)] = qdd[0];
    y[(0, 1)] = sum;
    y[(0, 2)] = g * s1;
    //      + my2 [l1 (−s2 (2θ̈1 + θ̈2) − c2 θ̇2 (2θ̇1 + θ̇2)) + g c12] + my1 g c1
    let (acc, vel) = (2.0 * qdd[0] + qdd[1], qd[1] * (2.0 * qd[0] + qd[1]));
    y[(0, 3)] = l1 * (c2 * acc - s2 * vel) + g * s12;
    y[(0, 4)] = g * c1;
    y[(0, 5)] = l1 * (-s2 * acc - c2 * vel) + g * c12;
    y[(0, 7)] = qd[0];
    y[(0, 8)] = (qd[0] / COULOMB_VELOCITY).tanh();
    // τ2 = zz2 (θ̈1 + θ̈2) + ja2 θ̈2 + mx2 [l1 (c2 θ̈1 + s2 θ̇1²) + g s12]
    //      + my2 [l1 (−s2 θ̈1 + c2 θ̇1²) + g c12]
    y[(1, 1)] = sum;
    y[(1, 3)] = l1 * (c2 * qdd[0] + s2 * qd[0] * qd[0]) + g * s12;
    y[(1, 5)] = l1 * (-s2 * qdd[0] + c2 * qd[0] * qd[0]) + g * c12;
    y[(1, 6)] = qdd[1];
    y[(1, 9)] = qd[1];
    y[(1, 10)] = (qd[1] / COULOMB_VELOCITY).tanh();
    y
}

/// A parameter set in the paper's keys that reproduces every inertial
/// base parameter of `pi` exactly (`zz`, `mx`, `my` as e1 = my1 / m1,
/// e2 = my2 / m2, and `ja2`), and its friction. Base parameters fix
/// six combinations of eight unknowns (m, d, e, I per link); the two left
/// free are chosen as `prior`'s (the URDF's) centres of mass along the
/// links, d1, d2, with its lengths l1, l2 and gravity, and the hip's
/// armature is folded into I1 (`zz1` holds both). Where that would make an
/// inertia negative, the centre of mass is moved along its link to make
/// it zero instead: the third element says which were moved. A mass that
/// comes out ≤ 0 is left so: [`crate::model::check_physical`] refuses it.
pub fn consistent_params(
    pi: &BaseParams,
    prior: &TwoLinkParams,
) -> (TwoLinkParams, Friction, Vec<&'static str>) {
    let mut moved = Vec::new();
    let l1 = prior.l1;
    let (zz1, zz2, mx1, mx2, my1, my2) = (pi[0], pi[1], pi[2], pi[3], pi[4], pi[5]);
    // Link 2: m2 d2 = mx2, m2 e2 = my2, m2 (d2² + e2²) + I2 = zz2.
    let mut d2 = prior.d2;
    let mut m2 = mx2 / d2;
    let square2 = |m: f64| (mx2 * mx2 + my2 * my2) / m;
    if zz2 - square2(m2) < 0.0 {
        // I2 < 0: put the whole of zz2 in m2 (d2² + e2²), d2 = mx2 zz2 / (mx2² + my2²).
        d2 = mx2 * zz2 / (mx2 * mx2 + my2 * my2);
        m2 = mx2 / d2;
        moved.push("d2");
    }
    let e2 = my2 / m2;
    let i2 = (zz2 - square2(m2)).max(0.0);
    // Link 1: m1 d1 = mx1 − m2 l1, m1 e1 = my1, m1 (d1² + e1²) + I1 = zz1 − m2 l1².
    let (sx, rest) = (mx1 - m2 * l1, zz1 - m2 * l1 * l1);
    let mut d1 = prior.d1;
    let mut m1 = sx / d1;
    let square1 = |m: f64| (sx * sx + my1 * my1) / m;
    if rest - square1(m1) < 0.0 {
        d1 = sx * rest / (sx * sx + my1 * my1);
        m1 = sx / d1;
        moved.push("d1");
    }
    let e1 = my1 / m1;
    let i1 = (rest - square1(m1)).max(0.0);
    let params = TwoLinkParams {
        m1,
        m2,
        d1,
        d2,
        e1,
        e2,
        i1,
        i2,
        armature: [0.0, pi[6]],
        ..*prior
    };
    let friction = Friction {
        viscous: [pi[7], pi[9]],
        coulomb: [pi[8], pi[10]],
    };
    (params, friction, moved)
}

/// The condition number of `y` after scaling its columns to unit norm
/// (∞ for a zero column or a rank-deficient matrix).
pub fn scaled_cond(y: &mut DMatrix<f64>) -> f64 {
    for mut c in y.column_iter_mut() {
        let n = c.norm();
        if n == 0.0 {
            return f64::INFINITY;
        }
        c /= n;
    }
    let s = y.clone().singular_values();
    let (max, min) = (s.max(), s.min());
    if min > 0.0 {
        max / min
    } else {
        f64::INFINITY
    }
}
