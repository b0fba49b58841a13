//! The safety monitor a scenario sets up (simulation or rig) and the
//! torque the trajectory needs against the drives' limits.

use nalgebra::Vector2;

use super::plants::plant_model;
use crate::model::{Dynamics, ExoModel};
use crate::plant::Disturbances;
use crate::reference::GaitReference;
use crate::safety::{SafetyLimits, SafetyMonitor};
use crate::scenario::{Scenario, JOINTS};

/// The monitor of a scenario: the URDF limits with the `[safety]` margins,
/// for encoders of `[sensors] counts_per_rev`.
pub fn build_monitor(sc: &Scenario, model: &ExoModel) -> SafetyMonitor {
    SafetyMonitor::new(
        SafetyLimits::new(&model.limits, &sc.safety),
        crate::safety::Watch::from_enabled(sc.safety.enabled),
    )
    .with_encoder(sc.sensors.counts_per_rev)
    .with_interaction_limit(sc.safety.interaction_limit)
    .with_torque_rate(torque_rate(sc, model), sc.time.sample_time)
}

/// The scenario's `[safety] torque_rate`, N·m/s: as written, else each
/// joint's URDF effort limit over [`DEFAULT_TORQUE_RISE`].
///
/// [`DEFAULT_TORQUE_RISE`]: crate::scenario::DEFAULT_TORQUE_RISE
pub fn torque_rate(sc: &Scenario, model: &ExoModel) -> [f64; 2] {
    sc.safety.torque_rate.unwrap_or(
        model
            .limits
            .effort
            .map(|e| e / crate::scenario::DEFAULT_TORQUE_RISE),
    )
}

/// The monitor of a rig ([`build_monitor`]'s), which also checks the
/// rig's velocity sensor against its encoders
/// ([`SafetyMonitor::with_velocity_check`], the encoders' noise taken from
/// `[sensors] noise_std`). Not for a simulated plant, whose velocity is
/// the truth: there the check could only trip on the physics itself (a
/// strapped limb or a foot's impact accelerates a joint past what its own
/// effort limit could).
pub fn build_rig_monitor(sc: &Scenario, model: &ExoModel) -> SafetyMonitor {
    build_monitor(sc, model).with_velocity_check(max_acceleration(model), sc.sensors.noise_std)
}

/// The largest acceleration each joint of `model` can reach, rad/s², for
/// the monitor's velocity check: twice the URDF's effort limit over the
/// smallest inertia the joint has on the bare exo (M₁₁ over the knee's
/// range, M₂₂), so that gravity, the loads, a strapped limb's torques and
/// a foot's impact are all inside it.
pub fn max_acceleration(model: &ExoModel) -> [f64; 2] {
    use crate::model::Dynamics;
    let p = &model.params;
    let (lo, hi) = (model.limits.lower[1], model.limits.upper[1]);
    let smallest = |i: usize| {
        (0..=64)
            .map(|k| {
                let knee = lo + (hi - lo) * k as f64 / 64.0;
                p.mass_matrix(&Vector2::new(0.0, knee))[(i, i)]
            })
            .fold(f64::INFINITY, f64::min)
    };
    [0, 1].map(|i| 2.0 * model.limits.effort[i] / smallest(i))
}

/// Refuses a trajectory the drives cannot carry: one a joint needs more
/// than its URDF effort limit for ([`torque_need`]). No controller tracks
/// it, and a heavy subject's leg then rests on a joint's stop with the
/// drive saturated into it and whips when the soft stop releases it (a
/// 200 kg subject on the default scenario: TSC-LADRC, TSC and
/// TSC-LADRC-AAN end in a knee-speed stop at 31.9 s). The error names
/// the key that makes the difference: the subject's mass where the bare
/// exo's need would fit, else the load, else τHR where the bare exo with
/// no disturbance would, else the gait's period. `[safety]
/// allow_saturation = true` runs it anyway (a study of saturating
/// drives); `deploy` never does.
pub fn check_torque_need(
    sc: &Scenario,
    model: &ExoModel,
    reference: &GaitReference,
) -> Result<(), crate::scenario::ScenarioError> {
    let need = torque_need(sc, model, reference);
    let Some(i) = (0..2).find(|&i| need.over[i] > 0.0) else {
        return Ok(());
    };
    let fits = |s: &Scenario| {
        torque_need(s, model, reference)
            .over
            .iter()
            .all(|o| *o == 0.0)
    };
    let bare = Scenario {
        human: None,
        ..sc.clone()
    };
    let mut unloaded = bare.clone();
    unloaded.disturbance.load = crate::scenario::LoadCase::None;
    let mut undisturbed = unloaded.clone();
    undisturbed.disturbance.interaction = crate::scenario::PairedSinusoid::ZERO;
    let field = if sc.human.is_some() && fits(&bare) {
        "human.mass_kg"
    } else if fits(&unloaded) {
        "disturbance.load"
    } else if fits(&undisturbed) {
        "disturbance.interaction"
    } else {
        "reference.period"
    };
    Err(sc.field_err(
        field,
        format!(
            "the drives cannot carry this trajectory: the {} needs up to {:.1} N·m (at {:.2} s of the exercise; the plant's inverse dynamics with the subject's limb, τHR and τL), over its {:.0} N·m effort limit for {:.2} s of it, and no controller tracks that; a lighter subject (human.mass_kg), lighter disturbances (disturbance.load, disturbance.interaction) or a slower gait (reference.period) fits; [safety] allow_saturation = true runs it in simulation (deploy refuses it always)",
            JOINTS[i],
            need.peak[i],
            need.at[i],
            model.limits.effort[i],
            need.over[i]
        ),
    ))
}

/// What the drives must give along a scenario's trajectory
/// ([`torque_need`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueNeed {
    /// The largest |τ| each joint needs, N·m.
    pub peak: [f64; 2],
    /// When each peak is, s of exercise time.
    pub at: [f64; 2],
    /// How long each joint needs more than its URDF effort limit, s.
    pub over: [f64; 2],
}

/// The torque the trajectory asks of each drive: the inverse dynamics
/// of eq. (1), τ = M θ̈r + C θ̇r + G + τHR + τL, along the reference every
/// sample, of the plant's model ([`plant_model`]) with the subject's limb
/// lumped into the links however it is attached (a strap holds it to its
/// link all the same); joint friction left out. A subject the drives
/// cannot carry is seen before anything runs (a 200 kg subject on the
/// default scenario: the hip needs 75.7 N·m against its 60).
pub fn torque_need(sc: &Scenario, model: &ExoModel, reference: &GaitReference) -> TorqueNeed {
    let rigid = Scenario {
        human: sc.human.map(|h| crate::scenario::HumanSpec {
            attach: crate::scenario::Attachment::Rigid,
            ..h
        }),
        ..sc.clone()
    };
    let (p, _) = plant_model(&rigid, model);
    let disturbances =
        Disturbances::always(sc.disturbance.interaction, sc.disturbance.load.torque());
    let h = sc.time.sample_time;
    let samples = (reference.duration() / h).round() as usize;
    let mut need = TorqueNeed {
        peak: [0.0; 2],
        at: [0.0; 2],
        over: [0.0; 2],
    };
    for k in 0..=samples {
        let x = k as f64 * h;
        let r = reference.sample(x);
        let tau = p.mass_matrix(&r.theta) * r.theta_ddot
            + p.coriolis_times(&r.theta, &r.theta_dot, &r.theta_dot)
            + p.gravity(&r.theta)
            + disturbances.total(x);
        for i in 0..2 {
            let a = tau[i].abs();
            if a > need.peak[i] {
                (need.peak[i], need.at[i]) = (a, x);
            }
            if a > model.limits.effort[i] {
                need.over[i] += h;
            }
        }
    }
    need
}
