//! `testbed validate`: the analytic two-link model against the rapier
//! model of the same URDF.

use std::path::PathBuf;

use crate::model::params_from_file;
use crate::output::OutDir;
use crate::validate::{validate_drive_train, Tolerances};
use crate::Error;

use super::model_of;

#[derive(clap::Args)]
pub struct ValidateArgs {
    /// Exoskeleton URDF [default: the shipped urdf/exo.urdf, embedded].
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// Hand-written analytic parameters (TOML: m1 m2 l1 l2 d1 d2 i1 i2,
    /// optional armature and [friction]; `testbed identify` writes one)
    /// instead of the ones derived from the URDF.
    #[arg(long, value_name = "FILE.toml")]
    pub params: Option<PathBuf>,
    /// Override a bound, e.g. `--tolerance gravity=0.005` (repeatable).
    /// Checks: mass_matrix, gravity, coriolis, passive_swing, multisine,
    /// closed_loop; with --against: replay_angle, inverse_torque.
    #[arg(long, value_name = "NAME=VALUE")]
    pub tolerance: Vec<String>,
    /// Write DIR/validate.json, DIR/passive-swing.csv, DIR/multisine.csv and
    /// DIR/passive-swing.png.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// A scenario whose `[actuator]` drive trains are checked too (the
    /// reflected inertia in M, a voltage step, a swing braked by the
    /// back-EMF); its other sections are not used. With --against: the
    /// plant the log is replayed on [default: the embedded default].
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Set a scenario key over the scenario's: KEY=VALUE with KEY a dotted
    /// key of docs/scenarios.md (`human.height_m=1.8`; `KEY[i]` one entry
    /// of a pair) and VALUE a TOML value; repeatable, checked as a scenario
    /// file is.
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "scenario")]
    pub set: Vec<String>,
    /// Instead of the model checks, compare a model with a logged run
    /// (run-<controller>.csv): replay its torques open loop in windows
    /// and take the inverse model's torque residual. The model: --params
    /// on the analytic plant, else the scenario's plant. Writes
    /// DIR/against.json and DIR/against.png with --out.
    #[arg(long, value_name = "RUN.csv")]
    pub against: Option<PathBuf>,
    /// With --against: the replay window, s.
    #[arg(long, default_value_t = 2.0, value_name = "S", value_parser = super::bounds::above(0.0, 60.0, "s"), requires = "against")]
    pub window: f64,
}

/// `testbed validate`: Ok(true) when every check passes.
pub fn validate(args: ValidateArgs) -> Result<bool, Error> {
    let mut tol = Tolerances::default();
    for t in &args.tolerance {
        tol.set(t).map_err(|e| Error::Usage(e.to_string()))?;
    }
    let model = model_of(args.urdf.as_deref())?;
    if let Some(log) = &args.against {
        return against(&args, log, &model, &tol);
    }
    let (params, source) = match &args.params {
        Some(p) => (params_from_file(p)?, p.display().to_string()),
        None => (
            model.params,
            format!("{} (two-link lumping)", model.source_name),
        ),
    };
    let out = args.out.as_ref().map(OutDir::create_probed).transpose()?;
    let mut report = crate::validate::validate(&model, &params, &source, &tol)?;
    if let Some(path) = &args.scenario {
        let sc = super::with_set(crate::scenario::Scenario::from_file(path)?, &args.set)?;
        let motors = sc
            .actuator
            .resolve()
            .map_err(|(field, message)| sc.field_err(&field, message))?;
        if motors.iter().all(Option::is_none) {
            return Err(Error::Usage(format!(
                "--scenario {}: has no [actuator] drive train to check",
                path.display()
            )));
        }
        report
            .checks
            .extend(validate_drive_train(&model, &params, motors, motors, &tol)?);
    }
    if args.json {
        outln!("{}", super::pretty_json(&report));
    } else {
        outln!(
            "validate {} against rapier; analytic parameters: {source}",
            model.source_name
        );
        outln!();
        out!("{}", report.table());
        let failed: Vec<&str> = report
            .checks
            .iter()
            .filter(|c| !c.pass)
            .map(|c| c.name)
            .collect();
        outln!();
        if failed.is_empty() {
            outln!("all checks pass");
        } else {
            outln!("FAILED: {}", failed.join(", "));
        }
    }
    if let Some(dir) = &out {
        dir.write("validate.json", super::pretty_json(&report) + "\n")?;
        dir.write("passive-swing.csv", report.passive_swing.csv())?;
        dir.write("multisine.csv", report.multisine.csv())?;
        dir.write_with("passive-swing.png", |png| {
            report
                .passive_swing
                .png(png, "Passive swing, 2 s: analytic vs rapier")
        })?;
        if !args.json {
            outln!(
                "wrote {}/validate.json, passive-swing.csv, multisine.csv, passive-swing.png",
                dir.path().display()
            );
        }
    }
    Ok(report.all_pass())
}

/// `testbed validate --against RUN.csv`.
fn against(
    args: &ValidateArgs,
    log: &std::path::Path,
    model: &crate::model::ExoModel,
    tol: &Tolerances,
) -> Result<bool, Error> {
    use crate::identify::RunLog;
    use crate::model::model_from_file;
    use crate::validate::{against, AgainstOptions, ReplayModel};
    let sc = match &args.scenario {
        Some(p) => crate::scenario::Scenario::from_file(p)?,
        None => crate::scenario::Scenario::embedded_default()?,
    };
    let sc = super::with_set(sc, &args.set)?;
    let which = match &args.params {
        Some(p) => {
            let (params, friction) = model_from_file(p)?;
            ReplayModel::Params(params, friction)
        }
        None => ReplayModel::Scenario,
    };
    let run = RunLog::read(log)?;
    let out = args.out.as_ref().map(OutDir::create_probed).transpose()?;
    let opts = AgainstOptions {
        window: args.window,
        angle_tolerance: tol.replay_angle,
        torque_tolerance: tol.inverse_torque,
        ..AgainstOptions::default()
    };
    let report = against(&run, &sc, model, &which, &opts)?;
    if args.json {
        outln!("{}", super::pretty_json(&report));
    } else {
        outln!("validate {} against {}", report.model, report.log);
        if sc.disturbance.load != crate::scenario::LoadCase::None {
            outln!(
                "note: the scenario's load {} is not replayed (a log does not record it); it shows as residual",
                sc.disturbance.load.name()
            );
        }
        outln!();
        out!("{}", report.table());
        outln!();
        outln!(
            "{}",
            if report.pass() {
                "all checks pass"
            } else {
                "FAILED"
            }
        );
    }
    if let Some(dir) = &out {
        dir.write("against.json", super::pretty_json(&report) + "\n")?;
        dir.write_with("against.png", |png| report.png(png))?;
        if !args.json {
            outln!(
                "wrote {0}/against.json, {0}/against.png",
                dir.path().display()
            );
        }
    }
    Ok(report.pass())
}
