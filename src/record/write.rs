//! Writing one run as a `.rrd` file ([`super::stream::RrdFile`]): no
//! viewer is spawned, nothing needs a display.

use std::collections::BTreeMap;
use std::path::Path;

use re_chunk::TimeColumn;
use re_sdk_types::archetypes::{Arrows3D, Scalars, TextDocument, Transform3D};
use re_sdk_types::components::{Color, MediaType};
use re_sdk_types::datatypes::Quaternion;

use super::stream::{Res, RrdFile};
use super::{
    has_any, RecordError, APPLICATION_ID, ARROW_M_PER_N, BACKEND_TIMELINE, FOOT_FORCE_ARROW,
    FOOT_FORCE_SCALAR, INFO_CONTROLLER, INFO_SAFETY, INFO_SCENARIO, INFO_SUMMARY, MUSCLES,
    REFERENCE_ROOT, TIMELINE, TORQUE_SCALE, WORLD,
};
use crate::model::ExoModel;
use crate::model::LinkChain;
use crate::runtime::RunResult;
use crate::scenario::Scenario;
use crate::scenario::JOINTS;
use crate::trace::Trace;

/// What a recording needs besides the run itself.
#[derive(Debug, Clone, Copy)]
pub struct RunRecording<'a> {
    /// The exoskeleton (URDF shapes, the foot's sole).
    pub model: &'a ExoModel,
    /// The scenario as run (after command-line overrides).
    pub scenario: &'a Scenario,
    /// Record every `every`-th control sample ([`record_every`]).
    pub every: usize,
}

/// The decimation for a record rate of `record_hz` at control sample time
/// `sample_time` (s): the control rate divided by the record rate, which
/// must be a whole number ≥ 1 (poses and signals exist at control samples).
pub fn record_every(sample_time: f64, record_hz: f64) -> Result<usize, String> {
    let rate = 1.0 / sample_time;
    if !(record_hz.is_finite() && record_hz > 0.0) {
        return Err(format!(
            "--record-hz {record_hz}: must be a positive number of samples per second"
        ));
    }
    let ratio = rate / record_hz;
    let k = ratio.round();
    if k < 1.0 || (ratio - k).abs() > 1e-6 * k {
        return Err(format!(
            "--record-hz {record_hz}: must divide the control rate {rate} Hz (h = {sample_time} s) into a whole number of samples, e.g. {rate}, {} or {}",
            rate / 2.0,
            rate / 10.0
        ));
    }
    Ok(k as usize)
}

fn quat(q: &nalgebra::UnitQuaternion<f64>) -> Quaternion {
    Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

/// The reference ("ghost") leg as recorded, with hip and knee at θr
/// `[hip, knee]` (rad) and every other joint (the ankle) at 0: every link's
/// path in the tree, its pose in its parent's, and whether that moves
/// ([`LinkChain::relative_poses`]).
pub fn reference_tree(
    chain: &LinkChain,
    theta_r: [f64; 2],
) -> Vec<(String, nalgebra::Isometry3<f64>, bool)> {
    chain.relative_poses(|joint| match joint {
        "hip" => theta_r[0],
        "knee" => theta_r[1],
        _ => 0.0,
    })
}

/// Writes `run` to `path`. `summary_json` is stored as `info/summary`.
pub fn write_run(
    path: &Path,
    ctx: &RunRecording,
    run: &RunResult,
    summary_json: &str,
) -> Result<(), RecordError> {
    let fail = |e: &dyn std::fmt::Display| RecordError::Write {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let sc = ctx.scenario;
    let tr = &run.trace;
    let name = format!("{} / {}", sc.name, run.controller.name());
    let mut rec = RrdFile::create(path, APPLICATION_ID, &name).map_err(|e| fail(&*e))?;
    let written = (move || {
        let contact = sc.contact.enabled;
        rec.blueprint(|bp| super::blueprint::write(bp, tr, contact))?;
        log_static(&mut rec, ctx, run, summary_json)?;
        log_series(&mut rec, ctx, run)?;
        rec.finish()
    })();
    // A recording cut short is no recording: the encoder's drop ends it
    // with a footer, and `inspect` would take it for a whole one. The file
    // is the one created above, so it is ours to remove.
    written.map_err(|e| {
        let removed = std::fs::remove_file(path).map_or_else(
            |r| format!(" (the partial file could not be removed: {r})"),
            |()| " (the partial file was removed)".to_string(),
        );
        fail(&format!("{e}{removed}"))
    })
}

fn log_static(rec: &mut RrdFile, ctx: &RunRecording, run: &RunResult, summary_json: &str) -> Res {
    super::scene::log_scene(rec, ctx.model, &run.shapes)?;
    let scenario_toml = toml::to_string(ctx.scenario)?;
    // The controller as built: its own account of its gains and model.
    let controller_toml = toml::to_string(&run.controller_info)?;
    let text = |s: String| TextDocument::new(s).with_media_type(MediaType::plain_text());
    rec.log_static(INFO_SCENARIO, &text(scenario_toml))?;
    rec.log_static(INFO_CONTROLLER, &text(controller_toml))?;
    rec.log_static(INFO_SUMMARY, &text(summary_json.to_string()))?;
    let safety = match &run.stop {
        None => "complete: the run went through its whole plan without a stop".to_string(),
        Some(stop) => format!(
            "STOPPED ({}) at t = {:.3} s: {stop}\nThe recording ends at the stop; zero torque, drives off from that sample on.",
            stop.reason(),
            run.trace.t.last().copied().unwrap_or(0.0)
        ),
    };
    rec.log_static(INFO_SAFETY, &text(safety))?;
    if ctx.scenario.contact.enabled {
        rec.log_static(
            FOOT_FORCE_ARROW,
            &Arrows3D::update_fields()
                .with_colors([Color::from_rgb(220, 40, 40)])
                .with_radii([super::scene::ARROW_RADIUS as f32]),
        )?;
    }
    Ok(())
}

/// The time series of a run, every `ctx.every`-th sample: scalars, body
/// transforms, the reference leg, the foot force.
fn log_series(rec: &mut RrdFile, ctx: &RunRecording, run: &RunResult) -> Res {
    let tr = &run.trace;
    let every = ctx.every.max(1);
    if !tr.poses.is_empty() && tr.pose_every != every {
        return Err(format!(
            "the run took body poses every {} samples, the recording is every {every}",
            tr.pose_every
        )
        .into());
    }
    let idx: Vec<usize> = (0..tr.t.len()).step_by(every).collect();
    let cols = Columns {
        times: idx.iter().map(|&k| tr.t[k]).collect(),
        // The backend's timestamps, where the trace has them (else the loop's).
        backend: idx
            .iter()
            .map(|&k| tr.t_backend.get(k).copied().unwrap_or(tr.t[k]))
            .collect(),
        idx,
    };
    log_scalars(rec, &cols, tr)?;
    let sole = log_bodies(rec, &cols, ctx, tr)?;
    log_reference_leg(rec, &cols, ctx, tr)?;
    super::muscles::log_muscle_lines(
        rec,
        ctx.model,
        ctx.scenario,
        tr,
        (&cols.idx, &cols.times, &cols.backend),
    )?;
    if ctx.scenario.contact.enabled {
        log_foot_force(rec, &cols, tr, sole)?;
    }
    Ok(())
}

/// The recorded samples' indices into the trace and their times on both
/// timelines.
struct Columns {
    idx: Vec<usize>,
    times: Vec<f64>,
    backend: Vec<f64>,
}

impl Columns {
    /// Both timelines over the first `n` samples.
    fn time(&self, n: usize) -> [TimeColumn; 2] {
        [
            TimeColumn::new_duration_secs(TIMELINE, self.times[..n].iter().copied()),
            TimeColumn::new_duration_secs(BACKEND_TIMELINE, self.backend[..n].iter().copied()),
        ]
    }

    /// A scalar series at `path`, `value(k)` at trace sample k.
    fn scalar(&self, rec: &mut RrdFile, path: String, value: &dyn Fn(usize) -> f64) -> Res {
        let values: Vec<f64> = self.idx.iter().map(|&k| value(k)).collect();
        rec.send_columns(
            path,
            self.time(self.times.len()),
            Scalars::new(values).columns_of_unit_batches()?,
        )?;
        Ok(())
    }
}

/// The torque envelope and each joint's angles, error, torque and (for
/// an observer) z3.
fn log_scalars(rec: &mut RrdFile, cols: &Columns, tr: &Trace) -> Res {
    cols.scalar(rec, TORQUE_SCALE.to_string(), &|k| tr.torque_scale[k])?;
    for (j, name) in JOINTS.iter().enumerate() {
        cols.scalar(rec, format!("joints/{name}/angle/reference"), &|k| {
            tr.theta_r[k][j]
        })?;
        cols.scalar(rec, format!("joints/{name}/angle/measured"), &|k| {
            tr.theta[k][j]
        })?;
        cols.scalar(rec, format!("joints/{name}/error"), &|k| tr.e[k][j])?;
        cols.scalar(rec, format!("joints/{name}/torque"), &|k| tr.tau[k][j])?;
        if tr.dhat.iter().any(Option::is_some) {
            cols.scalar(rec, format!("joints/{name}/z3"), &|k| {
                tr.dhat[k].map_or(f64::NAN, |d| d[j])
            })?;
        }
        if has_any(&tr.tau_patient) {
            cols.scalar(rec, format!("joints/{name}/patient_torque"), &|k| {
                tr.tau_patient.get(k).map_or(f64::NAN, |x| x[j])
            })?;
        }
        if has_any(&tr.omega_o) {
            cols.scalar(rec, format!("joints/{name}/omega_o"), &|k| {
                tr.omega_o.get(k).map_or(f64::NAN, |x| x[j])
            })?;
        }
    }
    if let Some(m) = &tr.muscles {
        let n = m.names.len();
        for (i, name) in m.names.iter().enumerate() {
            let at = |v: &[f32], k: usize| v.get(k * n + i).map_or(f64::NAN, |x| f64::from(*x));
            cols.scalar(rec, format!("{MUSCLES}/activation/{name}"), &|k| {
                at(&m.activation, k)
            })?;
            cols.scalar(rec, format!("{MUSCLES}/force/{name}"), &|k| at(&m.force, k))?;
        }
    }
    Ok(())
}

/// Every body's transform at the samples its poses were taken (the same
/// as the series'); the sole's world point at each, for the force arrow.
fn log_bodies(
    rec: &mut RrdFile,
    cols: &Columns,
    ctx: &RunRecording,
    tr: &Trace,
) -> Res<Vec<[f32; 3]>> {
    let mut bodies: BTreeMap<&str, (Vec<[f32; 3]>, Vec<Quaternion>)> = BTreeMap::new();
    let mut sole = Vec::with_capacity(cols.idx.len());
    let sole_in_foot = super::scene::sole_point(ctx.model);
    let pose_times = &cols.times[..tr.poses.len().min(cols.times.len())];
    for poses in tr.poses.iter().take(pose_times.len()) {
        for p in poses {
            let e = bodies.entry(p.name.as_str()).or_default();
            let t = p.pose.translation.vector;
            e.0.push([t.x as f32, t.y as f32, t.z as f32]);
            e.1.push(quat(&p.pose.rotation));
        }
        let point = {
            let (link, local) = &sole_in_foot;
            let name = format!("exo/{link}");
            poses
                .iter()
                .find(|p| p.name == name)
                .map(|p| p.pose * local)
        };
        sole.push(point.map_or([0.0; 3], |p| [p.x as f32, p.y as f32, p.z as f32]));
    }
    for (name, (translations, rotations)) in bodies {
        if translations.len() != pose_times.len() {
            continue; // a body that was not reported at every sample
        }
        rec.send_columns(
            format!("{WORLD}/{name}"),
            cols.time(pose_times.len()),
            Transform3D::update_fields()
                .with_many_translation(translations)
                .with_many_quaternion(rotations)
                .columns_of_unit_batches()?,
        )?;
    }
    Ok(sole)
}

/// The reference leg: the URDF's kinematic tree at θr(t) (ankle at 0),
/// one entity per link nested as the tree is (world/reference/frame/
/// thigh/...), each with its pose in its parent's. A link that moves gets
/// its whole pose, the joint's fixed origin with the rotation, in every
/// row: the viewer takes an entity's latest temporal Transform3D row as
/// its whole transform and would drop a static translation (the ghost's
/// hip then sat at the world origin).
fn log_reference_leg(rec: &mut RrdFile, cols: &Columns, ctx: &RunRecording, tr: &Trace) -> Res {
    let chain = LinkChain::from_robot(&ctx.model.robot);
    let trees: Vec<_> = cols
        .idx
        .iter()
        .map(|&k| reference_tree(&chain, tr.theta_r[k]))
        .collect();
    // Only the hip's and the knee's children move (the ankle is held at 0).
    let driven = &ctx.model.groups.children[..2];
    let first = trees.first().cloned().unwrap_or_default();
    for (i, (path, pose0, moves)) in first.into_iter().enumerate() {
        let link = path.rsplit('/').next().unwrap_or(&path);
        let moves = moves && driven.iter().any(|c| c == link);
        let entity = format!("{REFERENCE_ROOT}/{path}");
        let t = pose0.translation.vector;
        let fixed =
            Transform3D::update_fields().with_translation([t.x as f32, t.y as f32, t.z as f32]);
        if moves {
            let rotations: Vec<Quaternion> =
                trees.iter().map(|tree| quat(&tree[i].1.rotation)).collect();
            let translations = vec![[t.x as f32, t.y as f32, t.z as f32]; rotations.len()];
            rec.send_columns(
                entity,
                cols.time(cols.times.len()),
                Transform3D::update_fields()
                    .with_many_translation(translations)
                    .with_many_quaternion(rotations)
                    .columns_of_unit_batches()?,
            )?;
        } else {
            rec.log_static(entity, &fixed.with_quaternion(quat(&pose0.rotation)))?;
        }
    }
    Ok(())
}

/// The deck's normal force: a scalar series and an arrow at the sole.
fn log_foot_force(rec: &mut RrdFile, cols: &Columns, tr: &Trace, sole: Vec<[f32; 3]>) -> Res {
    cols.scalar(rec, FOOT_FORCE_SCALAR.to_string(), &|k| tr.foot_force[k])?;
    if !sole.is_empty() {
        let vectors: Vec<[f32; 3]> = cols
            .idx
            .iter()
            .take(sole.len())
            .map(|&k| [0.0, 0.0, (tr.foot_force[k] * ARROW_M_PER_N) as f32])
            .collect();
        rec.send_columns(
            FOOT_FORCE_ARROW,
            cols.time(sole.len()),
            Arrows3D::update_fields()
                .with_vectors(vectors)
                .with_origins(sole)
                .columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}
