//! The run's plan: soft start, trajectory, soft stop, lifted over a deck;
//! a deploy's, moved at the rig's speed cap.

use nalgebra::Vector2;

use crate::model::ExoModel;
use crate::reference::GaitReference;
use crate::runtime::{move_speed_cap, Compliance, Deck, Plan};
use crate::scenario::{PlantKind, Scenario};

/// The time plan of a scenario: `[safety]` soft start and stop around the
/// reference's duration, the moves at most [`move_speed_cap`].
pub fn build_plan(sc: &Scenario, model: &ExoModel, reference: &GaitReference) -> Plan {
    let plan = unlifted_plan(sc, model, reference);
    if sc.contact.enabled && sc.plant.kind == PlantKind::Rapier {
        plan.over_deck(Deck::new(
            model,
            sc.contact.ground_height,
            sc.ankle.rest_angle,
        ))
    } else {
        plan
    }
}

/// The scenario's plan before any deck lift: its soft start and stop
/// around the reference, from rest, under the move speed caps.
fn unlifted_plan(sc: &Scenario, model: &ExoModel, reference: &GaitReference) -> Plan {
    Plan::new(
        sc.time.sample_time,
        reference,
        sc.safety.soft_start,
        sc.safety.soft_stop,
        initial_state(sc, reference).0,
        move_speed_cap(model),
    )
    .with_compliance(Compliance::new(
        crate::model::nominal_params(model.params, sc.human.as_ref()),
        model.limits,
    ))
}

/// The plan `testbed deploy` plays on a rig: [`build_plan`]'s, its moves
/// lifted over the rig's own deck (`[rig] deck_height`), never over the
/// simulated plant's `[contact]`.
pub fn build_deploy_plan(sc: &Scenario, model: &ExoModel, reference: &GaitReference) -> Plan {
    let plan = unlifted_plan(sc, model, reference);
    match sc.rig.deck_height {
        Some(deck) => plan.over_deck(Deck::new(model, deck, sc.ankle.rest_angle)),
        None => plan,
    }
}

/// Where the plant starts: `[initial_state]`; else, with a soft start, at
/// rest in `[safety] rest` (default hanging straight down), from where the
/// soft start brings it to the reference; else at rest on the reference's
/// first pose.
pub fn initial_state(sc: &Scenario, reference: &GaitReference) -> (Vector2<f64>, Vector2<f64>) {
    match sc.initial_state {
        Some(s) => (Vector2::from(s.theta), Vector2::from(s.theta_dot)),
        None if sc.safety.soft_start > 0.0 => (Vector2::from(sc.safety.rest), Vector2::zeros()),
        None => (reference.sample(0.0).theta, Vector2::zeros()),
    }
}
