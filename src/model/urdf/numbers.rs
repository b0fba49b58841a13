//! Every number of the URDF is usable before anything is derived from it:
//! joints, geometry and inertials finite, sizes and masses in range.

use super::derive::Deriver;
use super::error::ModelError;
use super::pose::finite_pose;

impl Deriver<'_> {
    /// Every number of every joint, geometry and inertial is usable.
    pub(super) fn check_numbers(&self) -> Result<(), ModelError> {
        for j in &self.robot.joints {
            self.check_joint_numbers(j)?;
        }
        for l in &self.robot.links {
            self.check_geometry_numbers(l)?;
        }
        for l in &self.robot.links {
            self.check_inertial_numbers(l)?;
        }
        Ok(())
    }

    /// A link's mass ≥ 0, its inertia finite with a diagonal ≥ 0, its
    /// inertial origin finite.
    fn check_inertial_numbers(&self, l: &urdf_rs::Link) -> Result<(), ModelError> {
        let what = format!("link \"{}\"", l.name);
        let m = l.inertial.mass.value;
        if !m.is_finite() || m < 0.0 {
            return Err(self.err(
                format!("{what} <mass>"),
                format!("must be a finite number >= 0, got {m}"),
            ));
        }
        let i = &l.inertial.inertia;
        for (k, v) in [
            ("ixx", i.ixx),
            ("ixy", i.ixy),
            ("ixz", i.ixz),
            ("iyy", i.iyy),
            ("iyz", i.iyz),
            ("izz", i.izz),
        ] {
            if !v.is_finite() {
                return Err(self.err(
                    format!("{what} <inertia {k}>"),
                    format!("must be finite, got {v}"),
                ));
            }
        }
        if i.ixx < 0.0 || i.iyy < 0.0 || i.izz < 0.0 {
            return Err(self.err(format!("{what} <inertia>"), "diagonal entries must be >= 0"));
        }
        for (k, v) in l
            .inertial
            .origin
            .xyz
            .iter()
            .chain(l.inertial.origin.rpy.iter())
            .enumerate()
        {
            if !v.is_finite() {
                return Err(self.err(
                    format!("{what} <inertial><origin>"),
                    format!("entry {k} is not finite"),
                ));
            }
        }
        Ok(())
    }

    /// Every number of a joint is finite: `<origin>`, `<axis>`, `<limit>`
    /// and `<dynamics>` (damping and friction also ≥ 0).
    fn check_joint_numbers(&self, j: &urdf_rs::Joint) -> Result<(), ModelError> {
        let what = |e: &str| format!("joint \"{}\" <{e}>", j.name);
        finite_pose(&j.origin).map_err(|m| self.err(what("origin"), m))?;
        if j.axis.xyz.iter().any(|v| !v.is_finite()) {
            return Err(self.err(what("axis"), "entries must be finite"));
        }
        let lim = &j.limit;
        for (k, v) in [
            ("lower", lim.lower),
            ("upper", lim.upper),
            ("effort", lim.effort),
            ("velocity", lim.velocity),
        ] {
            if !v.is_finite() {
                return Err(self.err(what("limit"), format!("{k} must be finite, got {v}")));
            }
        }
        if let Some(d) = &j.dynamics {
            for (k, v) in [("damping", d.damping), ("friction", d.friction)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(self.err(
                        what("dynamics"),
                        format!("{k} must be a finite number >= 0, got {v}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every `<visual>` and `<collision>` of a link has a finite `<origin>`
    /// and finite, positive sizes.
    fn check_geometry_numbers(&self, l: &urdf_rs::Link) -> Result<(), ModelError> {
        let shapes = l
            .visual
            .iter()
            .map(|v| ("visual", &v.origin, &v.geometry))
            .chain(
                l.collision
                    .iter()
                    .map(|c| ("collision", &c.origin, &c.geometry)),
            );
        for (i, (kind, origin, geometry)) in shapes.enumerate() {
            let what = |e: &str| format!("link \"{}\" <{kind}> {i} {e}", l.name);
            finite_pose(origin).map_err(|m| self.err(what("<origin>"), m))?;
            let sizes: Vec<f64> = match geometry {
                urdf_rs::Geometry::Box { size } => size.to_vec(),
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
                urdf_rs::Geometry::Sphere { radius } => vec![*radius],
                urdf_rs::Geometry::Mesh { scale, .. } => {
                    scale.as_ref().map(|s| s.to_vec()).unwrap_or_default()
                }
            };
            if let Some(v) = sizes.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(self.err(
                    what("<geometry>"),
                    format!("sizes must be finite numbers > 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}
