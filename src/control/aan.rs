//! `tsc-ladrc-aan`: TSC-LADRC whose observer bandwidth adapts to the
//! patient, assist-as-needed (the paper's future work, after Wolbrecht et
//! al. 2008).

use nalgebra::Vector2;

use super::gains::AanGains;
use super::{gains_of, Controller, ControllerInfo, TscLadrc};
use crate::model::TwoLinkParams;
use crate::plant::Measurement;
use crate::reference::RefSample;

/// TSC-LADRC (eq. 20) with ωo adapted per joint every sample from the
/// tracking error e = θr − θ:
///
/// ω̇o = sat_ρ( γ |e| / e_s − (ωo − ωmin) / τf ),  ωo ∈ [ωmin, ωmax],
///
/// ωc = r ωo (the paper's r = 1/3). The first term raises the bandwidth,
/// so the observer rejects more of the total disturbance (the patient's
/// torque among it), when the patient does not track on their own; the
/// second, the forgetting term, lowers it toward ωmin when they do, so
/// the robot stops cancelling the patient's own effort. ρ is kept under
/// the LESO's stability rate bound c ωmin² ([`super::Leso::rate_bound`]).
#[derive(Debug, Clone)]
pub struct TscLadrcAan {
    inner: TscLadrc,
    gains: AanGains,
    h: f64,
    omega: [f64; 2],
}

impl TscLadrcAan {
    /// On nominal model `model`, sample time `h` (s), effort limits
    /// `effort` (N·m).
    pub fn new(model: TwoLinkParams, gains: AanGains, h: f64, effort: [f64; 2]) -> Self {
        Self {
            inner: TscLadrc::new(model, gains.ladrc(), h, effort),
            gains,
            h,
            omega: gains.omega_o,
        }
    }

    /// One step of the adaptation law over `dt` s with error `e` (rad).
    fn adapt(&mut self, dt: f64, e: &Vector2<f64>) {
        let g = &self.gains;
        for i in 0..2 {
            let w = self.omega[i];
            let need = g.gain[i] * e[i].abs() / g.error_scale[i];
            let forget = (w - g.omega_min[i]) / g.forgetting_time[i];
            let rate = (need - forget).clamp(-g.rate_limit[i], g.rate_limit[i]);
            let next = (w + rate * dt).clamp(g.omega_min[i], g.omega_max[i]);
            if next != w {
                self.omega[i] = next;
                self.inner.set_bandwidth(i, next, next * g.omega_c_ratio);
            }
        }
    }
}

impl Controller for TscLadrcAan {
    fn name(&self) -> &str {
        "tsc-ladrc-aan"
    }

    fn reset(&mut self) {
        self.inner.reset();
        let g = self.gains;
        self.omega = g.omega_o;
        for i in 0..2 {
            self.inner
                .set_bandwidth(i, g.omega_o[i], g.omega_o[i] * g.omega_c_ratio);
        }
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let e = r.theta - m.theta;
        if e.iter().all(|x| x.is_finite()) {
            self.adapt(dt.max(self.h), &e);
        }
        self.inner.update(dt, r, m)
    }

    fn applied(&mut self, tau: Vector2<f64>) {
        self.inner.applied(tau);
    }

    fn predict(&mut self, dt: f64, r: &RefSample) -> Vector2<f64> {
        self.inner.predict(dt, r)
    }

    fn disturbance_estimate(&self) -> Option<Vector2<f64>> {
        self.inner.disturbance_estimate()
    }

    fn bandwidth(&self) -> Option<Vector2<f64>> {
        Some(Vector2::from(self.omega))
    }

    fn info(&self) -> ControllerInfo {
        ControllerInfo {
            controller: self.name().to_string(),
            gains: gains_of(&self.gains),
            ..self.inner.info()
        }
    }
}
