//! The subject's limb: segment masses and inertias from anthropometry.
//!
//! Source: D. A. Winter, *Biomechanics and Motor Control of Human Movement*,
//! 4th ed., Wiley 2009, Table 4.1 (segment mass / body mass, centre of mass /
//! segment length from the proximal end, radius of gyration about the
//! centre of mass / segment length) and Fig. 4.1 (segment lengths / body
//! height).

use serde::{Deserialize, Serialize};

/// How a human segment is fixed to its exo link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Attachment {
    /// Rigidly: the segment's mass is added to the exo link.
    #[default]
    Rigid,
    /// Through a compliant strap (spring-damper in the sagittal plane).
    Strap,
}

/// `[human]` in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanSpec {
    /// Body mass, kg (paper cohort mean: 59.3).
    pub mass_kg: f64,
    /// Body height, m (paper cohort mean: 1.69).
    pub height_m: f64,
    /// Rigid or strap.
    pub attach: Attachment,
    /// Strap translational stiffness (x and z in the sagittal plane), N/m.
    pub strap_stiffness: f64,
    /// Strap rotational stiffness about the joint axis, N·m/rad.
    pub strap_rotational_stiffness: f64,
    /// Strap translational damping, N·s/m.
    pub strap_damping: f64,
    /// Strap rotational damping, N·m·s/rad. The strap is an explicit
    /// spring-damper on the exo's light foot plate: above about 1 N·m·s/rad
    /// it is unstable at a 1 ms physics step.
    pub strap_rotational_damping: f64,
    /// Whether the controllers' nominal model includes the limb. Off by
    /// default: the limb is then uncertainty the LESO must absorb.
    pub in_controller_model: bool,
}

impl Default for HumanSpec {
    fn default() -> Self {
        Self {
            mass_kg: 59.3,
            height_m: 1.69,
            attach: Attachment::Rigid,
            strap_stiffness: 20_000.0,
            strap_rotational_stiffness: 300.0,
            strap_damping: 100.0,
            strap_rotational_damping: 0.3,
            in_controller_model: false,
        }
    }
}

/// One limb segment in its exo link's frame (the link's joint at the
/// origin, the link hanging along −z).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// "thigh", "shank" or "foot".
    pub name: &'static str,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass below the proximal joint of the exo link, m.
    pub com_depth: f64,
    /// Forward offset of the centre of mass, m.
    pub com_forward: f64,
    /// Sideways (+y) offset of the centre of mass from the exo link's
    /// axis, m: where the limb sits beside the exo's bar (0 in
    /// [`winter_segments`]; the rapier plant sets it from the URDF).
    pub com_lateral: f64,
    /// Moment of inertia about the centre of mass, about the joint axis, kg·m².
    pub inertia: f64,
    /// Segment length, m (for geometry).
    pub length: f64,
    /// Which exo link carries it: 0 thigh, 1 shank, 2 foot.
    pub exo_link: usize,
}

impl Segment {
    /// Radius of a cylinder of tissue density (1050 kg/m³) with the
    /// segment's mass and length, m: the segment's drawn size (thigh 0.066,
    /// shank 0.045, foot 0.032 m for the default subject). Not used by the
    /// physics, whose mass properties come from Winter's table.
    pub fn radius(&self) -> f64 {
        (self.mass / (1050.0 * std::f64::consts::PI * self.length)).sqrt()
    }

    /// The segment drawn as a capsule of its length and [`Segment::radius`]
    /// in its own frame (origin at its centre of mass, axes as its exo
    /// link's): thigh and shank hang along −z from their proximal joint,
    /// `com_depth` above the origin; the foot lies along +x (heel to toe),
    /// centred on its centre of mass.
    pub fn capsule(&self) -> super::Shape {
        let (l, r) = (self.length, self.radius());
        let (from, to) = if self.exo_link == 2 {
            ([-l / 2.0 + r, 0.0, 0.0], [l / 2.0 - r, 0.0, 0.0])
        } else {
            (
                [0.0, 0.0, self.com_depth - r],
                [0.0, 0.0, self.com_depth - l + r],
            )
        };
        super::Shape::Capsule {
            from,
            to,
            radius: r,
        }
    }
}

/// Winter's thigh, leg (shank) and foot for a subject of `mass_kg` and
/// `height_m`, placed on the exo links: the thigh and shank hang from the
/// exo's hip and knee axes, the foot lies forward of the ankle.
pub fn winter_segments(mass_kg: f64, height_m: f64) -> [Segment; 3] {
    let h = height_m;
    // (mass fraction, length / height, com / length from proximal, r_g / length)
    let thigh = (0.100, 0.245, 0.433, 0.323);
    let shank = (0.0465, 0.246, 0.433, 0.302);
    let foot = (0.0145, 0.152, 0.50, 0.475);
    let seg = |name, (mf, lf, cf, rf): (f64, f64, f64, f64), link| {
        let (m, l) = (mf * mass_kg, lf * h);
        Segment {
            name,
            mass: m,
            com_depth: cf * l,
            com_forward: 0.0,
            com_lateral: 0.0,
            inertia: m * (rf * l).powi(2),
            length: l,
            exo_link: link,
        }
    };
    let mut f = seg("foot", foot, 2);
    // The foot lies along x: its centre of mass sits forward of the ankle,
    // at ankle height 0.039·H above the sole (Winter Fig. 4.1), the sole on
    // the exo's foot plate.
    f.com_forward = 0.5 * f.length - 0.05;
    f.com_depth = 0.02;
    [seg("thigh", thigh, 0), seg("shank", shank, 1), f]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn winter_fractions_for_the_paper_cohort_mean() {
        let s = winter_segments(59.3, 1.69);
        assert!((s[0].mass - 5.93).abs() < 1e-9);
        assert!((s[1].mass - 0.0465 * 59.3).abs() < 1e-9);
        assert!((s[2].mass - 0.0145 * 59.3).abs() < 1e-9);
        assert!((s[0].length - 0.245 * 1.69).abs() < 1e-12);
    }
}
