//! The objective's weights: what one run of a tune costs (eq. 29-30,
//! the paper's headline bounds as scales).

use serde::{Deserialize, Serialize};

use crate::runtime::RunResult;

/// The objective's weights. A complete run costs
/// `hip · RMSE_hip / 0.02 rad + knee · RMSE_knee / 0.04 rad +
/// energy · E / 1000 N·m·s + torque_rate · (Δτ_hip + Δτ_knee) / 1 N·m` (eq. 29-30; the scales are
/// the paper's headline bounds, 1000 N·m·s, the order of E in a 30 s run,
/// and Δτ the RMS change of the commanded torque between samples over the
/// trajectory, [`torque_rate`]: the chatter a drive and a person
/// feel, which tracking bought with gain below the sensor's noise costs),
/// capped at 99. A run that stops costs
/// `100 + 100 · (1 − coverage)`, coverage the share of the trajectory it
/// ran: every failure costs more than any complete run, and one that got
/// further less than one that stopped early.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Weight of RMSE hip / 0.02 rad.
    pub hip: f64,
    /// Weight of RMSE knee / 0.04 rad.
    pub knee: f64,
    /// Weight of E / 1000 N·m·s.
    pub energy: f64,
    /// Weight of (Δτ_hip + Δτ_knee) / 1 N·m.
    pub torque_rate: f64,
}

impl Default for Weights {
    /// 1, 1, 0.1 and 0.1: tracking first; effort and chatter as
    /// tie-breakers, until the chatter is several N·m a sample (the shipped
    /// TSC-LADRC gains: 1.6 N·m at 1 mrad of encoder noise; gains tuned
    /// without the term: 14).
    fn default() -> Self {
        Self {
            hip: 1.0,
            knee: 1.0,
            energy: 0.1,
            torque_rate: 0.1,
        }
    }
}

/// The cost of a run that failed to build or run at all.
pub const COST_ERROR: f64 = 200.0;

impl Weights {
    /// The cost of one run (see [`Weights`]).
    pub fn cost(&self, run: &RunResult) -> f64 {
        match (&run.metrics, run.stop.is_some()) {
            (Some(m), false) => {
                let rate = torque_rate(&run.trace);
                (self.hip * m.joints[0].rmse / 0.02
                    + self.knee * m.joints[1].rmse / 0.04
                    + self.energy * m.energy / 1000.0
                    + self.torque_rate * (rate[0] + rate[1]))
                    .min(99.0)
            }
            _ => 100.0 + 100.0 * (1.0 - run.partial.map_or(0.0, |p| p.coverage)),
        }
    }
}

/// The RMS change of the commanded torque between consecutive samples
/// over the trajectory window, N·m, hip and knee.
pub fn torque_rate(tr: &crate::trace::Trace) -> [f64; 2] {
    let w = tr.window.clone();
    let tau = tr.tau.get(w.start..w.end.min(tr.tau.len())).unwrap_or(&[]);
    let mut sum = [0.0, 0.0];
    let mut n = 0usize;
    for pair in tau.windows(2) {
        for (j, acc) in sum.iter_mut().enumerate() {
            *acc += (pair[1][j] - pair[0][j]).powi(2);
        }
        n += 1;
    }
    if n == 0 {
        return [0.0, 0.0];
    }
    sum.map(|x| (x / n as f64).sqrt())
}
