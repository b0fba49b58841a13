//! The viewer layout stored in every recording: the 3D scene, framed from
//! the subject's side, beside the joint plots (two columns, each with
//! headroom above its data where the legend sits), with the text
//! documents in a tab.

use std::collections::BTreeMap;

use re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, EyeControls3D, PanelBlueprint, PlotLegend, ScalarAxis, TimePanelBlueprint,
    ViewBlueprint, ViewContents, ViewportBlueprint,
};
use re_sdk_types::blueprint::components::{
    ColumnShare, ContainerKind, Corner2D, Eye3DKind, GridColumns, IncludedContent, PanelState,
    QueryExpression, RootContainer, RowShare, ViewClass,
};
use re_sdk_types::components::{Name, Range1D};
use re_sdk_types::datatypes::{Float32, UInt32};
use uuid::Uuid;

use super::stream::{Blueprint, Res};
use super::{FOOT_FORCE_SCALAR, INFO_CONTROLLER, INFO_SAFETY, INFO_SCENARIO, INFO_SUMMARY, WORLD};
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

/// A part of the layout as the viewer stores it: its id, under
/// `container/<id>` for a container, `view/<id>` for a view.
#[derive(Debug, Clone, Copy)]
enum Part {
    Container(Uuid),
    View(Uuid),
}

impl Part {
    fn path(self) -> String {
        match self {
            Part::Container(id) => format!("container/{id}"),
            Part::View(id) => format!("view/{id}"),
        }
    }
}

/// A view of class `class` ("3D", "TimeSeries", "TextDocument") named
/// `name`, rooted at `origin` and showing `contents` (query expressions,
/// "$origin/**" for the whole origin).
fn view(
    bp: &mut Blueprint,
    class: &str,
    name: &str,
    origin: &str,
    contents: &[String],
) -> Res<Part> {
    let part = Part::View(Uuid::new_v4());
    let queries = contents.iter().map(|q| QueryExpression(q.as_str().into()));
    bp.log(
        format!("{}/ViewContents", part.path()),
        &ViewContents::new(queries),
    )?;
    let blueprint = ViewBlueprint::new(ViewClass(class.into()))
        .with_display_name(Name(name.into()))
        .with_space_origin(origin);
    bp.log(part.path(), &blueprint)?;
    Ok(part)
}

/// A container of `kind` holding `contents`, in order.
fn container(
    bp: &mut Blueprint,
    kind: ContainerKind,
    contents: &[Part],
    shape: impl FnOnce(ContainerBlueprint) -> ContainerBlueprint,
) -> Res<Part> {
    let part = Part::Container(Uuid::new_v4());
    let children = contents
        .iter()
        .map(|c| IncludedContent(c.path().as_str().into()));
    bp.log(
        part.path(),
        &shape(ContainerBlueprint::new(kind).with_contents(children)),
    )?;
    Ok(part)
}

/// The layout, written into `bp`; each view's blueprint path by its name.
fn layout(bp: &mut Blueprint, plots: &[Plot]) -> Res<BTreeMap<&'static str, String>> {
    let mut views = BTreeMap::new();
    let all = ["$origin/**".to_string()];
    let scene = view(bp, "3D", "3D", &format!("/{WORLD}"), &all)?;
    views.insert("3D", scene.path());
    let mut docs = Vec::new();
    for (name, origin) in [
        ("summary", INFO_SUMMARY),
        ("scenario", INFO_SCENARIO),
        ("controller", INFO_CONTROLLER),
        ("safety", INFO_SAFETY),
    ] {
        docs.push(view(bp, "TextDocument", name, &format!("/{origin}"), &all)?);
    }
    let docs = container(bp, ContainerKind::Tabs, &docs, |c| c)?;
    let mut series = Vec::new();
    for p in plots {
        let part = view(bp, "TimeSeries", p.name, "/", &p.paths)?;
        views.insert(p.name, part.path());
        series.push(part);
    }
    let left = container(bp, ContainerKind::Vertical, &[scene, docs], |c| {
        c.with_row_shares([3.0, 1.0].map(|s| RowShare(Float32(s))))
    })?;
    // Two columns of plots: each about three times the height of one in
    // a column of six (70 px at 1920 x 1080, a single tick).
    let grid = container(bp, ContainerKind::Grid, &series, |c| {
        c.with_grid_columns(GridColumns(UInt32(3)))
    })?;
    let root = container(bp, ContainerKind::Horizontal, &[left, grid], |c| {
        c.with_col_shares([1.0, 1.2].map(|s| ColumnShare(Float32(s))))
    })?;
    let Part::Container(root) = root else {
        unreachable!("the root is a container")
    };
    bp.log(
        "viewport",
        &ViewportBlueprint::new().with_root_container(RootContainer(root.into())),
    )?;
    // The scene and the plots get the window: the side panels and the time
    // panel start collapsed (one click opens each).
    let collapsed = PanelBlueprint::new().with_state(PanelState::Collapsed);
    bp.log("blueprint_panel", &collapsed)?;
    bp.log("selection_panel", &collapsed)?;
    bp.log(
        "time_panel",
        &TimePanelBlueprint::new().with_state(PanelState::Collapsed),
    )?;
    Ok(views)
}

/// Each view's properties at its blueprint path, `view/<id>/<archetype>`,
/// where the Python SDK's `eye_controls`, `axis_y` and `plot_legend` put
/// them: the 3D view's eye, and each plot's value range (its data, with
/// [`LEGEND_HEADROOM`] above) and legend corner.
fn properties(bp: &mut Blueprint, plots: &[Plot], views: &BTreeMap<&str, String>) -> Res {
    let path = |name: &str| {
        views
            .get(name)
            .ok_or_else(|| format!("the layout has no view named {name:?}"))
    };
    let eye = EyeControls3D::new()
        .with_kind(Eye3DKind::Orbital)
        .with_position(EYE_POSITION)
        .with_look_target(EYE_TARGET)
        .with_eye_up([0.0, 0.0, 1.0]);
    bp.log(format!("{}/EyeControls3D", path("3D")?), &eye)?;
    for p in plots {
        let view = path(p.name)?;
        let (lo, hi) = p.range;
        if lo.is_finite() && hi.is_finite() {
            let span = (hi - lo).max(1e-6);
            let (lo, hi) = (lo - 0.05 * span, hi + LEGEND_HEADROOM * span);
            let axis = ScalarAxis::new().with_range(Range1D::new(lo, hi));
            bp.log(format!("{view}/ScalarAxis"), &axis)?;
        }
        let legend = PlotLegend::new()
            .with_corner(Corner2D::RightTop)
            .with_visible(p.legend);
        bp.log(format!("{view}/PlotLegend"), &legend)?;
    }
    Ok(())
}

/// Writes the layout of `tr`'s recording, with its [`properties`], as the
/// blueprint of `bp`.
pub(super) fn write(bp: &mut Blueprint, tr: &Trace, contact: bool) -> Res {
    let plots = plots(tr, contact);
    let views = layout(bp, &plots)?;
    properties(bp, &plots, &views)
}
