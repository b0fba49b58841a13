//! A scenario read and completed: the file or the embedded default, a gains
//! file merged over it, its fitted reference, and its checks against the
//! exo's model.

use std::path::Path;

use crate::control::Registry;
use crate::error::Error;
use crate::model::{winter_segments, ExoModel};
use crate::reference::{GaitReference, Recording, ReferenceError, EMBEDDED_MOT};
use crate::scenario::{Scenario, ScenarioError, JOINTS, STRAP_LENGTH_MISMATCH};

/// The scenario's checks and reference that need more than the spec: its
/// fitted reference and the exo's model.
impl Scenario {
    /// Checks the scenario's durations against its fitted reference: the
    /// run (the reference's duration) must hold more than one control
    /// sample, and more than the settling window.
    pub fn check_run_length(&self, reference: &GaitReference) -> Result<(), ScenarioError> {
        let run = reference.duration();
        let what = if let Some(d) = self.time.duration {
            format!("time.duration = {d} s")
        } else if reference.is_periodic() {
            format!(
                "reference.period x reference.cycles = {} s x {}",
                self.reference.period, self.reference.cycles
            )
        } else {
            "the reference's own time span".to_string()
        };
        if self.time.sample_time >= run / 2.0 {
            return Err(self.field_err(
                "time.sample_time",
                format!(
                    "{} s leaves fewer than 2 control samples in the {run} s run ({what})",
                    self.time.sample_time
                ),
            ));
        }
        if self.reference.lead_in >= run {
            return Err(self.field_err(
                "reference.lead_in",
                format!(
                    "{} s is not shorter than the {run} s run ({what})",
                    self.reference.lead_in
                ),
            ));
        }
        if self.time.settle_window >= run {
            return Err(self.field_err(
                "time.settle_window",
                format!(
                    "{} s is not shorter than the {run} s run ({what}): no settled samples would remain",
                    self.time.settle_window
                ),
            ));
        }
        Ok(())
    }

    /// Reads the reference and fits it with the scenario's settings: the
    /// file `override_file` (the CLI's `--reference`), else `[reference]
    /// file`, else the shipped `data/normal_gait.mot`; ends it at `[time]
    /// duration` if set; then checks the
    /// scenario's durations against it ([`Scenario::check_run_length`]).
    pub fn load_reference(
        &self,
        override_file: Option<&Path>,
    ) -> Result<(Recording, GaitReference), Error> {
        let (rec, fitted) = self.fit_reference(override_file)?;
        let fitted = match self.time.duration {
            Some(d) if d > fitted.duration() * (1.0 + 1e-9) => {
                return Err(self
                    .field_err(
                        "time.duration",
                        format!(
                            "{d} s is longer than the reference ({} s)",
                            fitted.duration()
                        ),
                    )
                    .into())
            }
            Some(d) => fitted.ended_at(d),
            None => fitted,
        };
        self.check_run_length(&fitted)?;
        Ok((rec, fitted))
    }

    fn fit_reference(
        &self,
        override_file: Option<&Path>,
    ) -> Result<(Recording, GaitReference), ReferenceError> {
        let map = self.reference.column_map();
        let path = override_file
            .map(Path::to_path_buf)
            .or_else(|| self.reference_path());
        let rec = match &path {
            Some(p) => Recording::from_file(p, &map)?,
            None => Recording::parse_mot(EMBEDDED_MOT, "embedded:data/normal_gait.mot", &map)?,
        };
        let r = &self.reference;
        let fitted = GaitReference::fit(&rec, r.fit, r.period, r.cycles, r.harmonics)?
            .stretched(r.time_scale)
            .with_lead_in(r.lead_in);
        Ok((rec, fitted))
    }

    /// Checks what only the exo's model can tell: `[safety] rest` inside
    /// the URDF joint ranges, and a `[human]` subject whose thigh and shank
    /// (Winter's segment lengths from the height) are within
    /// [`STRAP_LENGTH_MISMATCH`] of the exo's links, so that the straps can
    /// hold them. Called before anything runs.
    pub fn check_against(&self, model: &ExoModel) -> Result<(), ScenarioError> {
        let l = &model.limits;
        for (i, joint) in JOINTS.iter().enumerate() {
            let q = self.safety.rest[i];
            if !(q >= l.lower[i] && q <= l.upper[i]) {
                return Err(self.field_err(
                    &format!("safety.rest[{i}]"),
                    format!(
                        "the {joint} rest angle {q} rad is outside the URDF joint range [{:.4}, {:.4}] rad",
                        l.lower[i], l.upper[i]
                    ),
                ));
            }
        }
        if let Some(h) = &self.human {
            let links = [("thigh", model.params.l1), ("shank", model.params.l2)];
            for seg in winter_segments(h.mass_kg, h.height_m) {
                let Some((_, link)) = links.iter().find(|(n, _)| *n == seg.name) else {
                    continue;
                };
                let off = (seg.length - link) / link;
                if off.abs() > STRAP_LENGTH_MISMATCH {
                    return Err(self.field_err(
                        "human.height_m",
                        format!(
                            "a {} m subject's {} is {:.3} m, {:+.0} % of the exo's {:.3} m link (at most ±{:.0} %): the straps cannot hold it to the link",
                            h.height_m,
                            seg.name,
                            seg.length,
                            off * 100.0,
                            link,
                            STRAP_LENGTH_MISMATCH * 100.0
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Reads a scenario file (or, with `None`, the embedded default) and
/// resolves its controllers against the process's registry
/// ([`Registry::resolve`]): the scenario every command runs.
pub fn load_scenario(path: Option<&Path>) -> Result<Scenario, ScenarioError> {
    let mut sc = match path {
        Some(p) => Scenario::from_file(p)?,
        None => Scenario::embedded_default()?,
    };
    Registry::current().resolve(&mut sc)?;
    Ok(sc)
}

/// Merges the `[controller.NAME]` tables of the gains file at `path` (a
/// `tuned.toml` of `testbed tune`) over `sc`'s, key by key, and resolves
/// the result. The file holds nothing else; its tables are checked as a
/// scenario's (an error names the file, the line and the field).
pub fn merge_gains(sc: &mut Scenario, path: &Path) -> Result<(), ScenarioError> {
    let source_name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
        source_name: source_name.clone(),
        line: None,
        field: None,
        message: if e.kind() == std::io::ErrorKind::NotFound {
            "no such file (a gains file: the tuned.toml testbed tune writes)".into()
        } else {
            format!("cannot read: {e}")
        },
    })?;
    merge_gains_text(sc, &text, &source_name)
}

/// [`merge_gains`] of a gains file's `text`, named `source_name` in errors
/// (the report's shipped per-case gains are embedded, not read).
pub fn merge_gains_text(
    sc: &mut Scenario,
    text: &str,
    source_name: &str,
) -> Result<(), ScenarioError> {
    let mut gains = Scenario::from_toml(text, source_name, None, "gains")?;
    let table: toml::Table = text.parse().unwrap_or_default();
    if let Some(other) = table.keys().find(|k| k.as_str() != "controller") {
        return Err(gains.located_err(
            other,
            "a gains file holds only [controller.NAME] tables (what testbed tune writes as tuned.toml); put other settings in the scenario".into(),
        ));
    }
    let raw = gains.controller.clone();
    Registry::current().resolve(&mut gains)?;
    for (name, keys) in raw {
        let into = sc.controller.entry(name).or_default();
        for (k, v) in keys {
            into.insert(k, v);
        }
    }
    Registry::current().resolve(sc)
}
