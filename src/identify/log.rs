//! A logged run as identification reads it: the run CSV that `testbed run`
//! and `testbed deploy` write (`run-<controller>.csv`).

use super::IdentifyError;
use crate::table;

/// The columns a log must have.
pub const NEEDED: [&str; 5] = ["t", "theta_hip", "theta_knee", "tau_hip", "tau_knee"];

/// One logged run: samples at the control rate, in the model's convention.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// The file it was read from.
    pub source: String,
    /// Loop time of each sample, s.
    pub t: Vec<f64>,
    /// Measured angles `[hip, knee]`, rad.
    pub theta: Vec<[f64; 2]>,
    /// Commanded torques, N·m, held from this sample to the next.
    pub tau: Vec<[f64; 2]>,
    /// Measured interaction torque τHR, N·m (0 where the log has none).
    pub tau_hr: Vec<[f64; 2]>,
}

impl RunLog {
    /// Reads a run CSV.
    pub fn read(path: &std::path::Path) -> Result<Self, IdentifyError> {
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| IdentifyError::Log {
            file: source.clone(),
            line: None,
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, &source)
    }

    /// Parses run-CSV text. The row a run stopped on (`stop` = 1) is left
    /// out (its torque was never held for a whole sample), and so are the
    /// rows of lost samples (`fresh` = 0). A `NaN` τHR (a rig without the
    /// sensor) is read as 0.
    pub fn parse(text: &str, source: &str) -> Result<Self, IdentifyError> {
        let err = |line: Option<usize>, message: String| IdentifyError::Log {
            file: source.to_string(),
            line,
            message,
        };
        let t = table::read(text).map_err(|e| err(e.line, e.message))?;
        let col = |name: &str| {
            t.column(name)
                .ok_or_else(|| err(Some(t.header_line), format!("no `{name}` column")))
        };
        let idx = NEEDED.map(col);
        let mut needed = [0; 5];
        for (slot, i) in needed.iter_mut().zip(idx) {
            *slot = i?;
        }
        let hr = [t.column("tau_hr_hip"), t.column("tau_hr_knee")];
        let stop = t.column("stop");
        let fresh = t.column("fresh");
        let mut log = RunLog {
            source: source.to_string(),
            ..Self::default()
        };
        for row in &t.rows {
            let cell = |i: usize, name: &str| -> Result<f64, IdentifyError> {
                let c = row.cells.get(i).ok_or_else(|| {
                    err(Some(row.line), format!("`{name}`: the row is too short"))
                })?;
                c.parse::<f64>()
                    .map_err(|_| err(Some(row.line), format!("`{name}`: not a number: {c:?}")))
            };
            if let Some(i) = stop {
                if cell(i, "stop")? != 0.0 {
                    continue;
                }
            }
            // A lost sample repeats an old angle: leave it out (the gap in
            // `t` then splits the stretch there).
            if let Some(i) = fresh {
                if cell(i, "fresh")? == 0.0 {
                    continue;
                }
            }
            let v: Vec<f64> = needed
                .iter()
                .zip(NEEDED)
                .map(|(&i, name)| cell(i, name))
                .collect::<Result<_, _>>()?;
            if let Some(name) = NEEDED.iter().zip(&v).find(|(_, x)| !x.is_finite()) {
                return Err(err(Some(row.line), format!("`{}` is not finite", name.0)));
            }
            if let Some(&prev) = log.t.last() {
                if v[0] <= prev {
                    return Err(err(
                        Some(row.line),
                        format!("t = {} does not increase (previous {prev})", v[0]),
                    ));
                }
            }
            let mut tau_hr = [0.0; 2];
            for (j, c) in hr.iter().enumerate() {
                if let Some(i) = *c {
                    // NaN: a rig without the sensor; nothing measured.
                    let v = cell(i, ["tau_hr_hip", "tau_hr_knee"][j])?;
                    tau_hr[j] = if v.is_nan() { 0.0 } else { v };
                }
            }
            log.t.push(v[0]);
            log.theta.push([v[1], v[2]]);
            log.tau.push([v[3], v[4]]);
            log.tau_hr.push(tau_hr);
        }
        Ok(log)
    }

    /// The sample time: the median step, s (`None` for fewer than 2 rows).
    pub fn sample_time(&self) -> Option<f64> {
        let mut d: Vec<f64> = self.t.windows(2).map(|w| w[1] - w[0]).collect();
        if d.is_empty() {
            return None;
        }
        d.sort_by(f64::total_cmp);
        Some(d[d.len() / 2])
    }

    /// The runs of evenly spaced samples (within 1 % of `h`): a log whose
    /// clock dropped ticks is split where it did.
    pub fn segments(&self, h: f64) -> Vec<std::ops::Range<usize>> {
        let mut out = Vec::new();
        let mut start = 0;
        for k in 1..=self.t.len() {
            let gap = k == self.t.len() || ((self.t[k] - self.t[k - 1]) - h).abs() > 0.01 * h;
            if gap {
                out.push(start..k);
                start = k;
            }
        }
        out
    }
}
