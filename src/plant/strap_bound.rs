//! The straps' explicit-step stability bound: how many physics substeps
//! the strap spring-dampers need at a given step.
//!
//! The straps ([`super::RapierPlant`]) are forces computed from the state
//! at the start of each physics step and held over it: an explicit
//! coupling. For a linear spring-damper K, C between bodies whose relative
//! motion has the mobility W (inverse effective mass), rapier's
//! semi-implicit Euler step h is stable only while, for each mode,
//! λ(WK)·h² + 2·λ(WC)·h < 4 (the step's 2×2 map has trace 2 − a − b and
//! determinant 1 − b, a = λ(WK)h², b = λ(WC)h; Jury's test). A taller
//! subject moves the foot's centre of mass, where its strap holds the
//! exo's light foot plate, further from the ankle: the plate's mobility
//! there grows with the square of that lever, and the 1 ms step of the
//! default scenario went unstable between 1.76 and 1.78 m (a τHR of
//! 1300 N·m with no torque commanded).
//!
//! W is the linearisation at one pose: the exo's joint-space mass matrix
//! M(q) from rapier's own link Jacobians (drive armature included), the
//! planar Jacobian of each strap's anchor, every strap at once (they share
//! the exo), plus each free segment's own mobility. Contact, friction and
//! the solver's constraints are left out.

use ::nalgebra::{DMatrix, DVector, SymmetricEigen};
use rapier3d::prelude::*;

/// One strap, as the bound sees it.
pub(super) struct StrapLink {
    /// The human segment's body (a free planar body at its own centre of
    /// mass, where the strap acts).
    pub human: RigidBodyHandle,
    /// The exo link's body.
    pub exo: RigidBodyHandle,
    /// The anchor in the exo link's frame.
    pub anchor: Vector,
    /// Stiffness: x, z (N/m) and about the joint axis (N·m/rad).
    pub k: [f64; 3],
    /// Damping: x, z (N·s/m) and about the joint axis (N·m·s/rad).
    pub c: [f64; 3],
}

/// The most the strap measure σ of a (sub)step may be
/// ([`StrapStability::at`]): the linear bound says σ < 1, but rapier's
/// step went unstable from σ ≈ 0.75-0.79 along each axis tried from the
/// default scenario (height, strap stiffness, damping and rotational
/// damping; stable up to 0.7485, 0.774, 0.774 and 0.775): its solver
/// adds to the explicit coupling what the linearisation leaves out. The
/// default scenario's straps are at 0.719-0.726 over its gait.
pub const STRAP_STABILITY_LIMIT: f64 = 0.74;

/// The most substeps a physics step is split into for its straps; a
/// subject whose straps need more is refused.
pub const MAX_STRAP_SUBSTEPS: u32 = 8;

/// The straps' explicit-step stability at one physics step `h`: the
/// largest eigenvalues a = λ(WK)h² and b = λ(WC)h over the coupled modes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StrapStability {
    /// λmax(K½WK½)·h², over all straps at once.
    pub a: f64,
    /// λmax(C½WC½)·h.
    pub b: f64,
}

impl StrapStability {
    /// No straps: nothing to keep stable.
    pub const NONE: Self = Self { a: 0.0, b: 0.0 };

    /// σ = (a/n² + 2b/n)/4 with the step split into `n` substeps: under 1
    /// the linearised step is stable (Jury's test).
    pub fn at(&self, n: u32) -> f64 {
        let n = f64::from(n.max(1));
        (self.a / (n * n) + 2.0 * self.b / n) / 4.0
    }

    /// The fewest substeps that keep σ within [`STRAP_STABILITY_LIMIT`]
    /// (1 when the step itself does); `None` past [`MAX_STRAP_SUBSTEPS`]
    /// or for a measure that is not finite.
    pub fn substeps(&self) -> Option<u32> {
        (1..=MAX_STRAP_SUBSTEPS).find(|&n| self.at(n) <= STRAP_STABILITY_LIMIT)
    }
}

/// The straps' stability at physics step `h` (s) and the current pose
/// ([`StrapStability`]); not finite if the exo's mass matrix cannot be
/// formed. Brings the bodies' mass properties and the multibody's
/// Jacobians up to date (both are otherwise computed in the first step).
pub(super) fn strap_stability(
    world: &mut PhysicsWorld,
    exo: MultibodyJointHandle,
    straps: &[StrapLink],
    axis: Vector,
    h: f64,
) -> StrapStability {
    const UNKNOWN: StrapStability = StrapStability {
        a: f64::INFINITY,
        b: f64::INFINITY,
    };
    if straps.is_empty() {
        return StrapStability::NONE;
    }
    let handles: Vec<RigidBodyHandle> = world.bodies.iter().map(|(h, _)| h).collect();
    for b in handles {
        if let Some(body) = world.bodies.get_mut(b) {
            body.recompute_mass_properties_from_colliders(&world.colliders);
        }
    }
    let Some((mb, _)) = world.multibody_joints.get_mut(exo) else {
        return UNKNOWN;
    };
    mb.forward_kinematics(&world.bodies, false);
    let Some(w) = mobility(world, exo, straps, axis) else {
        return UNKNOWN;
    };
    let largest = |g: &dyn Fn(&StrapLink) -> [f64; 3]| {
        let s = DVector::from_iterator(
            3 * straps.len(),
            straps.iter().flat_map(|x| g(x).map(f64::sqrt)),
        );
        let d = DMatrix::from_diagonal(&s);
        SymmetricEigen::new(&d * &w * &d).eigenvalues.max()
    };
    StrapStability {
        a: largest(&|s| s.k) * h * h,
        b: largest(&|s| s.c) * h,
    }
}

/// The relative mobility of every strap's two ends (3 per strap: the two
/// in-plane directions and the rotation about `axis`): J M⁻¹ Jᵀ of the
/// exo plus each segment's own; `None` if the exo's mass matrix is
/// singular or a body is missing.
fn mobility(
    world: &PhysicsWorld,
    exo: MultibodyJointHandle,
    straps: &[StrapLink],
    axis: Vector,
) -> Option<DMatrix<f64>> {
    let (mb, _) = world.multibody_joints.get(exo)?;
    let n = mb.ndofs();
    let mut m = DMatrix::<f64>::zeros(n, n);
    for (i, link) in mb.links().enumerate() {
        let body = world.bodies.get(link.rigid_body_handle())?;
        let j = mb.body_jacobian(i).map(f64::from);
        let mut inertia = DMatrix::<f64>::zeros(6, 6);
        let mass = f64::from(body.mass());
        let world_inertia = body.mass_properties().effective_angular_inertia();
        for r in 0..3 {
            inertia[(r, r)] = mass;
            for c in 0..3 {
                inertia[(3 + r, 3 + c)] = f64::from(sdp_entry(&world_inertia, r, c));
            }
        }
        m += j.transpose() * inertia * j;
    }
    for (d, a) in mb.armature().iter().enumerate().take(n) {
        m[(d, d)] += f64::from(*a);
    }
    let m_inv = m.try_inverse()?;
    let (e1, e2) = plane(axis);
    let rows = 3 * straps.len();
    let mut jp = DMatrix::<f64>::zeros(rows, n);
    let mut own = DMatrix::<f64>::zeros(rows, rows);
    for (s, strap) in straps.iter().enumerate() {
        let exo_body = world.bodies.get(strap.exo)?;
        let link = world.multibody_joints.rigid_body_link(strap.exo)?;
        let j = mb.body_jacobian(link.id);
        let r = exo_body.position().transform_point(strap.anchor) - exo_body.center_of_mass();
        for c in 0..n {
            let lin = Vector::new(j[(0, c)], j[(1, c)], j[(2, c)]);
            let ang = Vector::new(j[(3, c)], j[(4, c)], j[(5, c)]);
            let v = lin + ang.cross(r);
            jp[(3 * s, c)] = f64::from(v.dot(e1));
            jp[(3 * s + 1, c)] = f64::from(v.dot(e2));
            jp[(3 * s + 2, c)] = f64::from(ang.dot(axis));
        }
        let human = world.bodies.get(strap.human)?;
        let about = human.mass_properties().effective_angular_inertia() * axis;
        own[(3 * s, 3 * s)] = 1.0 / f64::from(human.mass());
        own[(3 * s + 1, 3 * s + 1)] = 1.0 / f64::from(human.mass());
        own[(3 * s + 2, 3 * s + 2)] = 1.0 / f64::from(about.dot(axis));
    }
    Some(&jp * m_inv * jp.transpose() + own)
}

/// Two unit vectors spanning the plane normal to `axis`.
fn plane(axis: Vector) -> (Vector, Vector) {
    let seed = if axis.x.abs() < 0.9 {
        Vector::X
    } else {
        Vector::Z
    };
    let e1 = (seed - axis * seed.dot(axis)).normalize();
    (e1, axis.cross(e1))
}

/// Entry (r, c) of a symmetric 3×3 matrix.
fn sdp_entry(m: &AngularInertia, r: usize, c: usize) -> Real {
    match (r.min(c), r.max(c)) {
        (0, 0) => m.m11,
        (0, 1) => m.m12,
        (0, 2) => m.m13,
        (1, 1) => m.m22,
        (1, 2) => m.m23,
        _ => m.m33,
    }
}
