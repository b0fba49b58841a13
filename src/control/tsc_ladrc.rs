//! TSC-LADRC, eq. (6), (7), (11)-(20).

use super::gains::{LadrcGains, VelocitySource};
use nalgebra::{Matrix2, Vector2};

use super::{gains_of, saturate, Controller, ControllerInfo, EncoderVelocity, Leso};
use crate::model::{Dynamics, TwoLinkParams};
use crate::plant::Measurement;
use crate::reference::RefSample;

/// TSC-LADRC, eq. (20):
/// τ = M̂ b b0⁻¹ (KLp Z1 + KLd Z2 + Z3) + M̂ θ̈r + Ĉ(θ,θ̇)θ̇ + Ĝ.
///
/// Each joint has its own [`Leso`] on ë = d + b0 u, fed with the applied
/// u = −b0⁻¹(kLp z1 + kLd z2 + z3), eq. (18). When the torque saturates,
/// the u fed back to the observer is the one the saturated torque really
/// applies, so the estimate does not wind up.
#[derive(Debug, Clone)]
pub struct TscLadrc {
    model: TwoLinkParams,
    gains: LadrcGains,
    leso: [Leso; 2],
    effort: [f64; 2],
    h: f64,
    u_prev: Vector2<f64>,
    /// The encoder velocity, for [`VelocitySource::Encoder`].
    encoder: EncoderVelocity,
    /// The last update's torque, M̂, and model terms, to recompute the
    /// observer's input when less torque was applied ([`Controller::applied`]).
    last: Option<(Vector2<f64>, Matrix2<f64>, Vector2<f64>)>,
}

impl TscLadrc {
    /// A TSC-LADRC with nominal model `model`, sample time `h` (s) and
    /// effort limits `effort` (N·m).
    pub fn new(model: TwoLinkParams, gains: LadrcGains, h: f64, effort: [f64; 2]) -> Self {
        let leso =
            [0, 1].map(|i| Leso::new(gains.omega_o[i], gains.b0[i], h, gains.discretisation));
        Self {
            model,
            gains,
            leso,
            effort,
            h,
            u_prev: Vector2::zeros(),
            encoder: EncoderVelocity::default(),
            last: None,
        }
    }

    /// Eq. (20) at angle `theta` from the observers' current state, with
    /// `encoder` the encoder velocity (for [`VelocitySource::Encoder`]).
    fn law(&mut self, theta: &Vector2<f64>, encoder: &Vector2<f64>, r: &RefSample) -> Vector2<f64> {
        let z = [self.leso[0].z(), self.leso[1].z()];
        let g = &self.gains;
        let theta_dot = match g.velocity_source {
            VelocitySource::Observer => r.theta_dot - Vector2::new(z[0][1], z[1][1]),
            VelocitySource::Encoder => *encoder,
        };
        // v = −u = b0⁻¹ (kLp z1 + kLd z2 + z3), eq. (18).
        let v = Vector2::from_fn(|i, _| {
            let (wc, zi) = (g.omega_c[i], z[i]);
            (wc * wc * zi[0] + 2.0 * wc * zi[1] + zi[2]) / g.b0[i]
        });
        let mhat: Matrix2<f64> = self.model.mass_matrix(theta);
        let b = Vector2::new(g.b[0], g.b[1]);
        let model_terms = mhat * r.theta_ddot
            + self.model.coriolis_times(theta, &theta_dot, &theta_dot)
            + self.model.gravity(theta);
        let raw = model_terms + mhat * b.component_mul(&v);
        let tau = saturate(raw, &self.effort);
        self.u_prev = if tau == raw {
            -v
        } else {
            self.input_for(tau, &mhat, &model_terms).unwrap_or(-v)
        };
        self.last = Some((tau, mhat, model_terms));
        tau
    }

    /// The observer input u that torque `tau` applies:
    /// M̂ b (−u) = τ − model terms, eq. (20) solved for u.
    fn input_for(
        &self,
        tau: Vector2<f64>,
        mhat: &Matrix2<f64>,
        model_terms: &Vector2<f64>,
    ) -> Option<Vector2<f64>> {
        let b = Vector2::from(self.gains.b);
        let bv = mhat.cholesky()?.solve(&(tau - model_terms));
        Some(-bv.component_div(&b))
    }

    /// Sets joint `i`'s observer bandwidth ωo and controller bandwidth ωc
    /// (rad/s), the observer's estimate kept ([`Leso::retune`]).
    pub fn set_bandwidth(&mut self, i: usize, omega_o: f64, omega_c: f64) {
        let g = &mut self.gains;
        g.omega_o[i] = omega_o;
        g.omega_c[i] = omega_c;
        self.leso[i].retune(omega_o, g.b0[i], self.h, g.discretisation);
    }

    /// The observers, `[hip, knee]`: their states z = [z1, z2, z3].
    pub fn leso(&self) -> &[Leso; 2] {
        &self.leso
    }
}

impl Controller for TscLadrc {
    fn name(&self) -> &str {
        "tsc-ladrc"
    }

    fn reset(&mut self) {
        self.leso.iter_mut().for_each(Leso::reset);
        self.u_prev = Vector2::zeros();
        self.encoder.reset();
        self.last = None;
    }

    fn update(&mut self, dt: f64, r: &RefSample, m: &Measurement) -> Vector2<f64> {
        let theta = m.theta;
        let e = r.theta - theta;
        // The observer over the time that really passed (a late sample,
        // ticks the clock dropped: one longer step).
        for i in 0..2 {
            self.leso[i].update_over(dt, self.u_prev[i], e[i]);
        }
        let encoder = self.encoder.update(&theta, dt);
        self.law(&theta, &encoder, r)
    }

    fn applied(&mut self, tau: Vector2<f64>) {
        // Less torque than commanded reached the joints (the safety
        // monitor's soft-start envelope, a stop): feed the observer the
        // input that torque really applies, as for saturation.
        if let Some((commanded, mhat, model_terms)) = self.last {
            if tau != commanded {
                if let Some(u) = self.input_for(tau, &mhat, &model_terms) {
                    self.u_prev = u;
                }
            }
        }
    }

    fn predict(&mut self, dt: f64, r: &RefSample) -> Vector2<f64> {
        if self.last.is_none() {
            return Vector2::zeros();
        }
        // No measurement this period: the observer steps its model under
        // the input held over it, and the law acts on that prediction
        // (θ̂ = θr − ê).
        for i in 0..2 {
            self.leso[i].predict_over(dt, self.u_prev[i]);
        }
        // The encoder velocity spans this period when the next angle comes.
        self.encoder.skip(dt);
        let theta = r.theta - Vector2::new(self.leso[0].z()[0], self.leso[1].z()[0]);
        let encoder = self.encoder.last();
        self.law(&theta, &encoder, r)
    }

    fn disturbance_estimate(&self) -> Option<Vector2<f64>> {
        Some(Vector2::new(self.leso[0].z()[2], self.leso[1].z()[2]))
    }

    fn info(&self) -> ControllerInfo {
        ControllerInfo {
            controller: self.name().to_string(),
            sample_time: Some(self.h),
            effort_limits: Some(self.effort),
            gains: gains_of(&self.gains),
            nominal_model: Some(self.model),
        }
    }
}
