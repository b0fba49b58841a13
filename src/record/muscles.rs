//! The muscles drawn in the 3D view: each a line through its path points
//! ([`crate::muscle::points`]) on the subject's thigh and shank, coloured
//! by its activation, at every recorded sample of a run with a patient of
//! muscles on a plant that has the subject's body (rapier with `[human]`).
//!
//! The model's bones are scaled to the exo's links the subject hangs from
//! (femur by l1 over its 0.396 m, tibia by l2 over its 0.43 m), the pelvis
//! upright at the hip (the rig holds it), the heel on the shank with the
//! ankle at 0, as the muscle model has it. A drawing: the moving
//! quadriceps insertion interpolated linearly, conditional points always
//! on.

use nalgebra::{Isometry3, Point3, Vector3};
use re_log_types::TimePoint;
use re_sdk_types::archetypes::LineStrips3D;
use re_sdk_types::components::Color;

use super::stream::{duration_secs, Res, RrdFile};
use super::{BACKEND_TIMELINE, TIMELINE};
use crate::model::{winter_segments, ExoModel};
use crate::muscle::points::{Body, MusclePoints};
use crate::muscle::MuscleSet;
use crate::scenario::Scenario;
use crate::trace::Trace;

/// The entity of the muscles' lines.
pub const MUSCLE_LINES: &str = "world/muscles";

/// The lines' radius, m.
const RADIUS: f32 = 0.004;

/// OpenSim's (x forward, y up, z right) as the testbed's (x forward, y
/// left, z up), × `s`.
fn flu(p: [f64; 3], s: f64) -> Vector3<f64> {
    Vector3::new(s * p[0], -s * p[2], s * p[1])
}

/// A muscle's colour at activation `a`: pale blue relaxed, red at full.
fn colour(a: f64) -> Color {
    let a = if a.is_finite() {
        a.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let mix = |lo: f64, hi: f64| (lo + a * (hi - lo)).round() as u8;
    Color::from_rgb(mix(120.0, 230.0), mix(160.0, 30.0), mix(255.0, 30.0))
}

/// Logs [`MUSCLE_LINES`] at the recorded samples `idx` (times `times`,
/// backend times `backend`) of `tr`, if it has muscles and the subject's
/// thigh and shank poses; `Ok(false)` when there is nothing to draw.
pub(super) fn log_muscle_lines(
    rec: &mut RrdFile,
    model: &ExoModel,
    scenario: &Scenario,
    tr: &Trace,
    samples: (&[usize], &[f64], &[f64]),
) -> Res<bool> {
    let (idx, times, backend) = samples;
    let (Some(m), Some(human)) = (&tr.muscles, scenario.human) else {
        return Ok(false);
    };
    let points = MusclePoints::gait2392()?;
    let bones = MuscleSet::gait2392()?.segments;
    let [thigh, shank, _] = winter_segments(human.mass_kg, human.height_m);
    let (s_femur, s_tibia) = (model.params.l1 / bones[0], model.params.l2 / bones[1]);
    let n = m.names.len();
    let mut rows = Vec::new();
    for (i, poses) in tr.poses.iter().enumerate().take(idx.len()) {
        let pose = |name: &str| poses.iter().find(|p| p.name == name).map(|p| p.pose);
        let (Some(tp), Some(sp)) = (pose("human/thigh"), pose("human/shank")) else {
            continue;
        };
        let k = idx[i];
        let Some(knee) = tr.theta.get(k).map(|q| q[1]) else {
            continue;
        };
        let at = |t: &Isometry3<f64>, v: Vector3<f64>| t * Point3::from(v);
        let hip = at(&tp, Vector3::new(0.0, 0.0, thigh.com_depth));
        let ankle = Vector3::new(0.0, 0.0, shank.com_depth - model.params.l2);
        let mut strips = Vec::with_capacity(n);
        let mut colours = Vec::with_capacity(n);
        for path in &points.muscles {
            let line: Vec<[f32; 3]> = path
                .points
                .iter()
                .map(|(body, p)| {
                    let p = p.at(knee);
                    let w = match body {
                        Body::Pelvis => {
                            let d = [0, 1, 2].map(|c| p[c] - points.hip_in_pelvis[c]);
                            hip + flu(d, s_femur)
                        }
                        Body::Femur => at(
                            &tp,
                            flu(p, s_femur) + Vector3::new(0.0, 0.0, thigh.com_depth),
                        ),
                        Body::Tibia => at(
                            &sp,
                            flu(p, s_tibia) + Vector3::new(0.0, 0.0, shank.com_depth),
                        ),
                        Body::Calcn => {
                            let d = [0, 1, 2].map(|c| p[c] + points.calcn_in_talus[c]);
                            at(&sp, flu(d, s_tibia) + ankle)
                        }
                    };
                    [w.x as f32, w.y as f32, w.z as f32]
                })
                .collect();
            strips.push(line);
            let a = m
                .names
                .iter()
                .position(|x| *x == path.name)
                .and_then(|j| m.activation.get(k * n + j))
                .map_or(f64::NAN, |x| f64::from(*x));
            colours.push(colour(a));
        }
        let time = TimePoint::from([
            (TIMELINE, duration_secs(times[i])),
            (BACKEND_TIMELINE, duration_secs(backend[i])),
        ]);
        let lines = LineStrips3D::new(strips)
            .with_colors(colours)
            .with_radii([RADIUS]);
        rows.push((time, lines));
    }
    let drawn = !rows.is_empty();
    if drawn {
        rec.log_rows(
            MUSCLE_LINES,
            rows.iter()
                .map(|(t, l)| (t.clone(), l as &dyn re_sdk_types::AsComponents)),
        )?;
    }
    Ok(drawn)
}
