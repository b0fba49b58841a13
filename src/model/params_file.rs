//! Two-link parameter files: `--params FILE.toml`, `testbed identify`'s
//! `identified.toml`, a scenario's `[model] params`.

use serde::Deserialize;

use super::TwoLinkParams;
use crate::scenario::{Friction, ScenarioError};

/// Reads a hand-written parameter set (`--params FILE.toml`), as
/// [`model_from_file`], without its friction.
pub fn params_from_file(path: &std::path::Path) -> Result<TwoLinkParams, ScenarioError> {
    Ok(model_from_file(path)?.0)
}

/// Reads a parameter set (`--params FILE.toml`, or `testbed identify`'s
/// `identified.toml`): the keys of [`TwoLinkParams`] in the paper's
/// notation, SI units (`g` and `armature` optional), and an optional
/// `[friction]` table (`viscous`, `coulomb`, per joint; absent: none).
/// Errors name the file and the field.
pub fn model_from_file(path: &std::path::Path) -> Result<(TwoLinkParams, Friction), ScenarioError> {
    let name = path.display().to_string();
    let e = |field: Option<String>, message: String| ScenarioError {
        source_name: name.clone(),
        line: None,
        field,
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|x| e(None, format!("cannot read: {x}")))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|x| e(None, x.message().to_string()))?;
    let friction = match table.remove("friction") {
        Some(f) => Friction::deserialize(f)
            .map_err(|x| e(Some("friction".into()), x.message().to_string()))?,
        None => Friction::default(),
    };
    let p = TwoLinkParams::deserialize(table).map_err(|x| e(None, x.message().to_string()))?;
    check_physical(&p, &friction).map_err(|(field, message)| e(Some(field), message))?;
    Ok((p, friction))
}

/// Whether `p` and `friction` are a body's: every mass, length and
/// distance > 0, every inertia, armature and friction coefficient ≥ 0,
/// all finite, and the mass matrix M(θ), eq. (3), positive definite at
/// every knee angle (sampled each degree over a full turn).
/// `Err((field, message))`: what a parameter file must not hold, and what
/// `testbed identify` must not write.
pub fn check_physical(p: &TwoLinkParams, friction: &Friction) -> Result<(), (String, String)> {
    use super::Dynamics;
    for (f, v) in [("viscous", friction.viscous), ("coulomb", friction.coulomb)] {
        if !v.iter().all(|x| x.is_finite() && *x >= 0.0) {
            return Err((
                format!("friction.{f}"),
                format!("must be finite numbers >= 0, got {v:?}"),
            ));
        }
    }
    for (f, v) in p.keys() {
        let inertia = f == "i1" || f == "i2";
        let ok = v.is_finite() && if inertia { v >= 0.0 } else { v > 0.0 };
        if !ok {
            let bound = if inertia { ">= 0" } else { "> 0" };
            return Err((
                f.into(),
                format!("must be a finite number {bound}, got {v}"),
            ));
        }
    }
    for (f, e) in [("e1", p.e1), ("e2", p.e2)] {
        if !e.is_finite() {
            return Err((f.into(), format!("must be a finite number, got {e}")));
        }
    }
    if !p.armature.iter().all(|x| x.is_finite() && *x >= 0.0) {
        return Err((
            "armature".into(),
            format!("must be finite numbers >= 0, got {:?}", p.armature),
        ));
    }
    for deg in -180..=180 {
        let q2 = (deg as f64).to_radians();
        let m = p.mass_matrix(&nalgebra::Vector2::new(0.0, q2));
        if !(m[(0, 0)] > 0.0 && m.determinant() > 0.0) {
            return Err((
                "i1".into(),
                format!("the mass matrix is not positive definite at knee angle {q2:.3} rad (det {:.3e})", m.determinant()),
            ));
        }
    }
    Ok(())
}
