//! What `testbed validate` reports: a check's row, the terms at one pose,
//! an open-loop trajectory of both plants, and the whole report.

use std::path::Path;

use serde::Serialize;

use crate::model::TwoLinkParams;
use crate::plot::{lines_png, Panel};

/// One row of the report.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// `mass_matrix`, `gravity`, `coriolis`, `passive_swing`, `multisine`,
    /// `closed_loop`.
    pub name: &'static str,
    /// What the figure is.
    pub what: &'static str,
    /// The measured figure.
    pub figure: f64,
    /// The bound.
    pub tolerance: f64,
    /// figure ≤ tolerance.
    pub pass: bool,
}

impl Check {
    /// A check of `figure` against `tolerance`: passes when figure ≤
    /// tolerance (a NaN figure fails).
    pub fn new(name: &'static str, what: &'static str, figure: f64, tolerance: f64) -> Self {
        Self {
            name,
            what,
            figure,
            tolerance,
            pass: figure <= tolerance,
        }
    }
}

/// The terms at one pose, both models, for the documented units and signs.
#[derive(Debug, Clone, Serialize)]
pub struct TermSample {
    /// Pose (rad) and velocity (rad/s).
    pub theta: [f64; 2],
    /// Velocity, rad/s.
    pub theta_dot: [f64; 2],
    /// Analytic M, row-major, kg·m².
    pub m_analytic: [f64; 4],
    /// Rapier M, row-major, kg·m².
    pub m_rapier: [f64; 4],
    /// Analytic G, N·m.
    pub g_analytic: [f64; 2],
    /// Rapier G, N·m.
    pub g_rapier: [f64; 2],
    /// Analytic C·θ̇, N·m.
    pub c_analytic: [f64; 2],
    /// Rapier C·θ̇, N·m.
    pub c_rapier: [f64; 2],
}

/// An open-loop trajectory of both plants.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Trajectory {
    /// Time, s.
    pub t: Vec<f64>,
    /// Analytic `[hip, knee]`, rad.
    pub analytic: Vec<[f64; 2]>,
    /// Rapier `[hip, knee]`, rad.
    pub rapier: Vec<[f64; 2]>,
}

impl Trajectory {
    /// Max |θ_rapier − θ_analytic| over time and joints, rad.
    pub fn max_difference(&self) -> f64 {
        self.analytic
            .iter()
            .zip(&self.rapier)
            .flat_map(|(a, r)| [(a[0] - r[0]).abs(), (a[1] - r[1]).abs()])
            .fold(0.0, f64::max)
    }

    /// Writes a two-panel plot (hip over knee) of both plants' angles.
    pub fn png(&self, path: &Path, title: &str) -> Result<(), String> {
        let panels: Vec<Panel> = (0..2)
            .map(|j| Panel {
                title: ["hip θ1", "knee θ2"][j].to_string(),
                x_label: "t [s]".into(),
                y_label: "angle [rad]".into(),
                series: [
                    ("analytic (eq. 3-5)", &self.analytic),
                    ("rapier", &self.rapier),
                ]
                .into_iter()
                .map(|(name, q)| {
                    (
                        name.to_string(),
                        self.t.iter().zip(q).map(|(t, v)| (*t, v[j])).collect(),
                    )
                })
                .collect(),
                markers: false,
            })
            .collect();
        lines_png(path, title, &panels, 1)
    }

    /// CSV: `t,analytic_hip,analytic_knee,rapier_hip,rapier_knee`.
    pub fn csv(&self) -> String {
        let mut w = crate::table::Writer::new([
            "t",
            "analytic_hip",
            "analytic_knee",
            "rapier_hip",
            "rapier_knee",
        ]);
        for k in 0..self.t.len() {
            w.row([
                format!("{:.4}", self.t[k]),
                format!("{:.8}", self.analytic[k][0]),
                format!("{:.8}", self.analytic[k][1]),
                format!("{:.8}", self.rapier[k][0]),
                format!("{:.8}", self.rapier[k][1]),
            ]);
        }
        w.finish()
    }
}

/// Everything `testbed validate` measured.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Where the analytic parameters came from.
    pub params_source: String,
    /// The analytic parameters.
    pub params: TwoLinkParams,
    /// One row per check.
    pub checks: Vec<Check>,
    /// Terms at a few poses.
    pub samples: Vec<TermSample>,
    /// Closed loop: TSC-LADRC RMSE `[hip, knee]` on the analytic plant, rad.
    pub closed_loop_rmse_analytic: [f64; 2],
    /// Closed loop: TSC-LADRC RMSE `[hip, knee]` on the rapier plant, rad.
    pub closed_loop_rmse_rapier: [f64; 2],
    /// The passive swing.
    #[serde(skip)]
    pub passive_swing: Trajectory,
    /// The multi-sine drive.
    #[serde(skip)]
    pub multisine: Trajectory,
}

impl Report {
    /// True when every check passed.
    pub fn all_pass(&self) -> bool {
        self.checks.iter().all(|c| c.pass)
    }

    /// The console table.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:<14} {:>12} {:>10}  {:<4}  what\n",
            "check", "figure", "tolerance", ""
        );
        for c in &self.checks {
            s += &format!(
                "{:<14} {:>12.3e} {:>10.1e}  {:<4}  {}\n",
                c.name,
                c.figure,
                c.tolerance,
                if c.pass { "pass" } else { "FAIL" },
                c.what
            );
        }
        let (a, r) = (self.closed_loop_rmse_analytic, self.closed_loop_rmse_rapier);
        s += &format!(
            "closed loop, TSC-LADRC at load I, RMSE hip/knee: analytic {:.6}/{:.6} rad, rapier {:.6}/{:.6} rad\n",
            a[0], a[1], r[0], r[1]
        );
        s
    }
}
