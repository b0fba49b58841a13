//! The viewer layout stored in every recording: the 3D scene, framed from
//! the subject's side, beside the joint plots (two columns, each with
//! headroom above its data where the legend sits), with the text
//! documents in a tab.

use re_sdk::blueprint::components::PanelState;
use re_sdk::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, Grid, Horizontal, SelectionPanel,
    Spatial3DView, Tabs, TextDocumentView, TimePanel, TimeSeriesView, Vertical,
};
use re_sdk::log::{Chunk, LogMsg};
use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::blueprint::archetypes::{EyeControls3D, PlotLegend, ScalarAxis, ViewBlueprint};
use re_sdk_types::blueprint::components::{Corner2D, Eye3DKind};
use re_sdk_types::components::{Name, Range1D};
use re_sdk_types::AsComponents;

use super::{
    APPLICATION_ID, FOOT_FORCE_SCALAR, INFO_CONTROLLER, INFO_SAFETY, INFO_SCENARIO, INFO_SUMMARY,
    WORLD,
};
use crate::scenario::JOINTS;
use crate::trace::Trace;

/// Where the 3D view's eye is, m in the world frame (x forward, y left, z
/// up; the hip at 0.92 m, the deck at 0.02 m): on the subject's side of
/// the leg (+y, where the limb sits beside the exo's bars), about level
/// with the knee, near enough that the leg fills the view and far enough
/// to hold the hip, the foot, the deck and the force arrow; 26°
/// forward of the sagittal plane's normal, so that the arrow, on the
/// plate's outer (−y) side, shows past the shank at mid-stance.
pub const EYE_POSITION: [f32; 3] = [0.8, 1.45, 0.62];

/// What the eye looks at: the middle of the leg's sweep, m.
pub const EYE_TARGET: [f32; 3] = [0.1, 0.0, 0.5];

/// The fraction of a plot's data range left empty above its data, where
/// its legend sits (top right): with two columns of three plots at
/// 1920 × 1080 and the side and time panels collapsed a plot is about
/// 250 px high, and a two-entry legend about 45 px, under a fifth of it;
/// more headroom would thin the labelled ticks (the viewer labels a tick
/// only some 22 px from the next).
pub const LEGEND_HEADROOM: f64 = 0.35;

/// One time-series plot: its name, the entities it shows and the range of
/// their values.
struct Plot {
    name: &'static str,
    paths: Vec<String>,
    range: (f64, f64),
    /// Whether its legend shows (not for the fifteen muscles: hover names
    /// them).
    legend: bool,
}

/// The smallest and largest finite value of `values`.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        })
}

/// The plots of a run's recording and their data ranges.
fn plots(tr: &Trace, contact: bool) -> Vec<Plot> {
    let joint_paths = |leaf: &str| -> Vec<String> {
        JOINTS
            .iter()
            .map(|j| format!("/joints/{j}/{leaf}"))
            .collect()
    };
    let both = |v: &[[f64; 2]]| range(v.iter().flat_map(|x| x.iter().copied()));
    let angle = |j: usize| range(tr.theta.iter().chain(&tr.theta_r).map(|x| x[j]));
    let mut out = vec![
        Plot {
            name: "hip angle (rad)",
            paths: vec!["/joints/hip/angle/**".into()],
            range: angle(0),
            legend: true,
        },
        Plot {
            name: "knee angle (rad)",
            paths: vec!["/joints/knee/angle/**".into()],
            range: angle(1),
            legend: true,
        },
        Plot {
            name: "error (rad)",
            paths: joint_paths("error"),
            range: both(&tr.e),
            legend: true,
        },
        Plot {
            name: "torque (N·m)",
            paths: joint_paths("torque"),
            range: both(&tr.tau),
            legend: true,
        },
    ];
    if tr.dhat.iter().any(Option::is_some) {
        let z3: Vec<[f64; 2]> = tr.dhat.iter().flatten().copied().collect();
        out.push(Plot {
            name: "LESO z3 (rad/s²)",
            paths: joint_paths("z3"),
            range: both(&z3),
            legend: true,
        });
    }
    let finite = |v: &[[f64; 2]]| -> Vec<[f64; 2]> {
        v.iter()
            .filter(|x| x[0].is_finite() && x[1].is_finite())
            .copied()
            .collect()
    };
    if super::has_any(&tr.tau_patient) {
        out.push(Plot {
            name: "patient torque (N·m)",
            paths: joint_paths("patient_torque"),
            range: both(&finite(&tr.tau_patient)),
            legend: true,
        });
    }
    if super::has_any(&tr.omega_o) {
        out.push(Plot {
            name: "observer bandwidth ωo (rad/s)",
            paths: joint_paths("omega_o"),
            range: both(&finite(&tr.omega_o)),
            legend: true,
        });
    }
    if let Some(m) = &tr.muscles {
        let muscles = super::MUSCLES;
        let all = |v: &[f32]| range(v.iter().map(|x| f64::from(*x)));
        out.push(Plot {
            name: "muscle activation",
            paths: vec![format!("/{muscles}/activation/**")],
            range: all(&m.activation),
            legend: false,
        });
        out.push(Plot {
            name: "muscle force (N)",
            paths: vec![format!("/{muscles}/force/**")],
            range: all(&m.force),
            legend: false,
        });
    }
    if contact {
        out.push(Plot {
            name: "foot normal force (N)",
            paths: vec![format!("/{FOOT_FORCE_SCALAR}")],
            range: range(tr.foot_force.iter().copied()),
            legend: true,
        });
    }
    out
}

/// The layout.
fn layout(plots: &[Plot]) -> Blueprint {
    let series = plots
        .iter()
        .map(|p| {
            TimeSeriesView::new(p.name)
                .with_contents(p.paths.clone())
                .into()
        })
        .collect::<Vec<_>>();
    let docs = Tabs::new([
        TextDocumentView::new("summary")
            .with_origin(format!("/{INFO_SUMMARY}"))
            .into(),
        TextDocumentView::new("scenario")
            .with_origin(format!("/{INFO_SCENARIO}"))
            .into(),
        TextDocumentView::new("controller")
            .with_origin(format!("/{INFO_CONTROLLER}"))
            .into(),
        TextDocumentView::new("safety")
            .with_origin(format!("/{INFO_SAFETY}"))
            .into(),
    ]);
    Blueprint::new(
        Horizontal::new([
            Vertical::new([
                Spatial3DView::new("3D")
                    .with_origin(format!("/{WORLD}"))
                    .into(),
                docs.into(),
            ])
            .with_row_shares([3.0, 1.0])
            .into(),
            // Two columns of plots: each about three times the height of
            // one in a column of six (70 px at 1920 x 1080, a single tick).
            Grid::new(series).with_grid_columns(3).into(),
        ])
        .with_column_shares([1.0, 1.2]),
    )
    // The scene and the plots get the window: the side panels and the time
    // panel start collapsed (one click opens each).
    .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
    .with_time_panel(TimePanel::new().with_state(PanelState::Collapsed))
}

/// The view properties re_sdk 0.36 has no setter for, by view name: the 3D
/// view's eye, and each plot's value range (its data, with
/// [`LEGEND_HEADROOM`] above) and legend corner.
fn properties(plots: &[Plot]) -> Vec<(&'static str, &'static str, Box<dyn AsComponents>)> {
    let mut out: Vec<(&'static str, &'static str, Box<dyn AsComponents>)> = vec![(
        "3D",
        "EyeControls3D",
        Box::new(
            EyeControls3D::new()
                .with_kind(Eye3DKind::Orbital)
                .with_position(EYE_POSITION)
                .with_look_target(EYE_TARGET)
                .with_eye_up([0.0, 0.0, 1.0]),
        ),
    )];
    for p in plots {
        let (lo, hi) = p.range;
        if lo.is_finite() && hi.is_finite() {
            let span = (hi - lo).max(1e-6);
            let (lo, hi) = (lo - 0.05 * span, hi + LEGEND_HEADROOM * span);
            out.push((
                p.name,
                "ScalarAxis",
                Box::new(ScalarAxis::new().with_range(Range1D::new(lo, hi))),
            ));
        }
        out.push((
            p.name,
            "PlotLegend",
            Box::new(
                PlotLegend::new()
                    .with_corner(Corner2D::RightTop)
                    .with_visible(p.legend),
            ),
        ));
    }
    out
}

/// Sends the layout of `tr`'s recording to `rec` as the active blueprint,
/// with [`properties`]. re_sdk 0.36 has no setters for those (the Python
/// SDK's `eye_controls`, `axis_y`, `plot_legend`), so the blueprint's
/// messages are taken from a memory stream and each property is logged
/// into the same blueprint store at its view's `view/<id>/<archetype>`,
/// where the Python SDK logs it, before the activation.
pub(super) fn send(
    rec: &RecordingStream,
    tr: &Trace,
    contact: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let plots = plots(tr, contact);
    let (mem, storage) = RecordingStreamBuilder::new(APPLICATION_ID).memory()?;
    layout(&plots).send(&mem, BlueprintActivation::default())?;
    mem.flush_blocking()?;
    let msgs = storage.take();
    drop(mem);
    // The blueprint store, and each view's entity by its name.
    let mut store = None;
    let mut views = std::collections::BTreeMap::new();
    let name = ViewBlueprint::descriptor_display_name().component;
    for msg in &msgs {
        let LogMsg::ArrowMsg(id, arrow) = msg else {
            continue;
        };
        if id.is_recording() {
            continue;
        }
        store = Some(id.clone());
        let chunk = Chunk::from_arrow_msg(arrow)?;
        for names in chunk.iter_component::<Name>(name) {
            for n in names.iter() {
                views.insert(n.0 .0.to_string(), chunk.entity_path().clone());
            }
        }
    }
    let store = store.ok_or("the layout has no blueprint store")?;
    let (props, props_storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .recording_id(store.recording_id().clone())
        .blueprint()
        .memory()?;
    props.set_time_sequence("blueprint", 0);
    for (view, archetype, value) in properties(&plots) {
        let path = views
            .get(view)
            .ok_or_else(|| format!("the layout has no view named {view:?}"))?;
        props.log(format!("{path}/{archetype}"), value.as_ref())?;
    }
    props.flush_blocking()?;
    let extra: Vec<LogMsg> = props_storage
        .take()
        .into_iter()
        .filter(|m| matches!(m, LogMsg::ArrowMsg(..)))
        .collect();
    drop(props);
    for msg in msgs {
        if matches!(msg, LogMsg::BlueprintActivationCommand(_)) {
            for m in &extra {
                rec.record_msg(m.clone());
            }
        }
        // Not the memory stream's own recording (its store info and
        // properties): the blueprint's messages only.
        let ours = match &msg {
            LogMsg::SetStoreInfo(info) => info.info.store_id.is_recording(),
            LogMsg::ArrowMsg(id, _) => id.is_recording(),
            LogMsg::BlueprintActivationCommand(_) => false,
        };
        if !ours {
            rec.record_msg(msg);
        }
    }
    Ok(())
}
