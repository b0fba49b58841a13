//! `testbed excite` and `testbed identify`: an excitation trajectory, and
//! the two-link model identified from logged runs.

use std::path::PathBuf;

use crate::identify::{identify as identify_logs, Options, RunLog};
use crate::output::{check_parent, write_file, OutDir};
use crate::reference::{Excitation, ExcitationSpec};
use crate::safety::SafetyLimits;
use crate::Error;

use super::load;

#[derive(clap::Args)]
pub struct ExciteArgs {
    /// Scenario whose `[safety]` margins bound the angles [default: the
    /// embedded default].
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Set a scenario key over the scenario's: KEY=VALUE with KEY a dotted
    /// key of docs/scenarios.md (`human.height_m=1.8`; `KEY[i]` one entry
    /// of a pair) and VALUE a TOML value; repeatable, checked as a scenario
    /// file is.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Exoskeleton URDF: its joint ranges, velocity and effort limits
    /// [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// The reference CSV to write (time, hip_flexion_r, knee_angle_r in
    /// rad; one period).
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
    /// Period of the Fourier series, s.
    #[arg(long, default_value_t = 10.0, value_parser = super::bounds::above(0.0, 600.0, "s"))]
    pub period: f64,
    /// Harmonics per joint.
    #[arg(long, default_value_t = 5, value_parser = super::bounds::count(1, 50))]
    pub harmonics: usize,
    /// Fraction of the URDF velocity limit the joints may reach (at most
    /// the share every planned motion keeps to, 0.5).
    #[arg(long, default_value_t = 0.5, value_parser = super::bounds::above(0.0, crate::runtime::MOVE_SPEED_FRACTION, ""))]
    pub velocity_fraction: f64,
    /// Distance kept from each end of a joint's range, rad.
    #[arg(long, default_value_t = 0.1, value_parser = super::bounds::within(0.0, 1.0, "rad"))]
    pub margin: f64,
    /// Fraction of the URDF effort limit the model may need.
    #[arg(long, default_value_t = 0.5, value_parser = super::bounds::above(0.0, 1.0, ""))]
    pub effort_fraction: f64,
    /// Nelder–Mead iterations.
    #[arg(long, default_value_t = 1500, value_parser = super::bounds::count(1, 100_000))]
    pub iterations: usize,
}

/// `testbed excite`.
pub fn excite(args: ExciteArgs) -> Result<(), Error> {
    let (sc, model) = load(args.scenario.as_deref(), args.urdf.as_deref(), &args.set)?;
    for (name, v, lo, hi) in [
        ("--velocity-fraction", args.velocity_fraction, 0.0, 1.0),
        ("--effort-fraction", args.effort_fraction, 0.0, 1.0),
    ] {
        if !above(v, lo) || v > hi {
            return Err(Error::Usage(format!("{name} {v}: must be in ({lo}, {hi}]")));
        }
    }
    if !above(args.period, 0.0) || args.harmonics == 0 || !at_least(args.margin, 0.0) {
        return Err(Error::Usage(
            "--period must be > 0, --harmonics >= 1 and --margin >= 0".into(),
        ));
    }
    check_parent("--out", &args.out)?;
    // The monitor's range is the URDF's widened by [safety]; stay inside
    // the narrower of the two, less the margin.
    let safe = SafetyLimits::new(&model.limits, &sc.safety);
    let l = &model.limits;
    let spec = ExcitationSpec {
        period: args.period,
        harmonics: args.harmonics,
        lower: [0, 1].map(|j| l.lower[j].max(safe.lower[j]) + args.margin),
        upper: [0, 1].map(|j| l.upper[j].min(safe.upper[j]) - args.margin),
        max_velocity: l.velocity.map(|v| args.velocity_fraction * v),
        max_torque: l.effort.map(|e| args.effort_fraction * e),
        params: model.params,
        iterations: args.iterations as u64,
    };
    let e = Excitation::design(&spec).map_err(|m| Error::Usage(format!("excite: {m}")))?;
    write_file(&args.out, e.csv(0.01))?;
    outln!(
        "excitation: {} harmonics per joint, period {} s; cond(Y) {:.1} (columns scaled)",
        args.harmonics,
        args.period,
        e.cond
    );
    for (j, name) in ["hip", "knee"].iter().enumerate() {
        let (lo, hi) = (0..1000).fold((f64::MAX, f64::MIN), |(lo, hi), k| {
            let q = e.sample(args.period * k as f64 / 1000.0).0[j];
            (lo.min(q), hi.max(q))
        });
        outln!(
            "  {name:<4} {lo:+.3} .. {hi:+.3} rad (allowed {:+.3} .. {:+.3}), peak |θ̇| {:.2} rad/s (≤ {:.2}), peak |τ| {:.1} N m (model)",
            spec.lower[j], spec.upper[j], e.peak_velocity[j], spec.max_velocity[j], e.peak_torque[j]
        );
    }
    outln!(
        "wrote {}; play it with [reference] file = \"{}\", units = \"rad\", period = {}, harmonics = {}",
        args.out.display(),
        args.out.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(),
        args.period,
        args.harmonics.max(8)
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct IdentifyArgs {
    /// Logged runs (run-<controller>.csv of `testbed run` or `deploy`).
    #[arg(required = true, value_name = "RUN.csv")]
    pub logs: Vec<PathBuf>,
    /// Exoskeleton URDF: the prior (its lengths, gravity and centres of
    /// mass are kept) [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Write DIR/identified.toml, DIR/identify.json and DIR/identify.png.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Zero-phase low-pass cutoff, Hz.
    #[arg(long, default_value_t = Options::default().cutoff, value_parser = super::bounds::above(0.0, 1000.0, "Hz"))]
    pub cutoff: f64,
    /// Seconds dropped at each end of an evenly spaced stretch of a log.
    #[arg(long, default_value_t = Options::default().edge, value_parser = super::bounds::within(0.0, 60.0, "s"))]
    pub edge: f64,
    /// The largest cond(Y) (columns scaled) identified from.
    #[arg(long, default_value_t = Options::default().max_cond, value_parser = super::bounds::above(1.0, 1e15, ""))]
    pub max_cond: f64,
}

/// `testbed identify`.
pub fn identify(args: IdentifyArgs) -> Result<(), Error> {
    let model = super::model_of(args.urdf.as_deref())?;
    if !above(args.cutoff, 0.0) || !at_least(args.edge, 0.0) || !above(args.max_cond, 1.0) {
        return Err(Error::Usage(
            "--cutoff must be > 0, --edge >= 0 and --max-cond > 1".into(),
        ));
    }
    if let Some(d) = &args.out {
        check_parent("--out", d)?;
    }
    let logs: Vec<RunLog> = args
        .logs
        .iter()
        .map(|p| RunLog::read(p))
        .collect::<Result<_, _>>()?;
    let opts = Options {
        cutoff: args.cutoff,
        edge: args.edge,
        max_cond: args.max_cond,
    };
    let id = identify_logs(&logs, &model.params, &model.source_name, &opts)?;
    out!("{}", id.table());
    if let Some(d) = &args.out {
        let dir = OutDir::create(d)?;
        dir.write("identified.toml", id.to_toml())?;
        dir.write("identify.json", id.to_json())?;
        dir.write_with("identify.png", |p| id.png(p))?;
        outln!(
            "wrote {0}/identified.toml, {0}/identify.json, {0}/identify.png",
            dir.path().display()
        );
    }
    Ok(())
}

/// `v > lo`, false for NaN.
fn above(v: f64, lo: f64) -> bool {
    v.partial_cmp(&lo) == Some(std::cmp::Ordering::Greater)
}

/// `v >= lo`, false for NaN.
fn at_least(v: f64, lo: f64) -> bool {
    matches!(
        v.partial_cmp(&lo),
        Some(std::cmp::Ordering::Greater | std::cmp::Ordering::Equal)
    )
}
