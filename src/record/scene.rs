//! The static 3D scene: the exo links' URDF shapes with their colours, the
//! subject's segments and the ground, each under its body's entity so that
//! the body's transform on the timeline moves it.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use re_sdk_types::archetypes::{Boxes3D, Capsules3D, Cylinders3D, Ellipsoids3D, ViewCoordinates};
use re_sdk_types::components::{Color, FillMode};
use re_sdk_types::datatypes::Quaternion;

use super::stream::{Res, RrdFile};
use crate::model::{ExoModel, LinkChain};
use crate::plant::{BodyShape, Shape};

const DEFAULT_COLOR: [f64; 4] = [0.6, 0.6, 0.6, 1.0];
const HUMAN_RGBA: [f64; 4] = [0.88, 0.67, 0.55, 0.6];
const GROUND_RGBA: [f64; 4] = [0.35, 0.43, 0.35, 1.0];

fn f32x3(v: Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: &UnitQuaternion<f64>) -> Quaternion {
    Quaternion::from_xyzw([q.i as f32, q.j as f32, q.k as f32, q.w as f32])
}

fn color(rgba: [f64; 4]) -> Color {
    let c = |x: f64| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    Color::from_unmultiplied_rgba(c(rgba[0]), c(rgba[1]), c(rgba[2]), c(rgba[3]))
}

/// The colour of a `<visual>`: its own `<material><color>`, else the named
/// robot-level material's, else grey.
fn visual_color(robot: &urdf_rs::Robot, material: Option<&urdf_rs::Material>) -> [f64; 4] {
    let Some(m) = material else {
        return DEFAULT_COLOR;
    };
    m.color
        .as_ref()
        .or_else(|| {
            robot
                .materials
                .iter()
                .find(|g| g.name == m.name)
                .and_then(|g| g.color.as_ref())
        })
        .map(|c| [c.rgba[0], c.rgba[1], c.rgba[2], c.rgba[3]])
        .unwrap_or(DEFAULT_COLOR)
}

/// Logs one URDF shape at `origin` in its link's frame. Meshes are not
/// drawn (returns false).
fn log_shape(
    rec: &mut RrdFile,
    path: &str,
    geometry: &urdf_rs::Geometry,
    origin: &Isometry3<f64>,
    rgba: [f64; 4],
) -> Res<bool> {
    let c = f32x3(origin.translation.vector);
    let q = quat(&origin.rotation);
    let col = color(rgba);
    match geometry {
        urdf_rs::Geometry::Box { size } => rec.log_static(
            path,
            &Boxes3D::from_centers_and_half_sizes(
                [c],
                [[
                    size[0] as f32 / 2.0,
                    size[1] as f32 / 2.0,
                    size[2] as f32 / 2.0,
                ]],
            )
            .with_quaternions([q])
            .with_colors([col])
            .with_fill_mode(FillMode::Solid),
        )?,
        // URDF cylinders are centred on their origin along its z axis, as
        // rerun's.
        urdf_rs::Geometry::Cylinder { radius, length } => rec.log_static(
            path,
            &Cylinders3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                .with_centers([c])
                .with_quaternions([q])
                .with_colors([col])
                .with_fill_mode(FillMode::Solid),
        )?,
        // URDF capsules are centred too; rerun's start at the origin.
        urdf_rs::Geometry::Capsule { radius, length } => {
            let start = origin * Point3::new(0.0, 0.0, -length / 2.0);
            rec.log_static(
                path,
                &Capsules3D::from_lengths_and_radii([*length as f32], [*radius as f32])
                    .with_translations([f32x3(start.coords)])
                    .with_quaternions([q])
                    .with_colors([col])
                    .with_fill_mode(FillMode::Solid),
            )?
        }
        urdf_rs::Geometry::Sphere { radius } => rec.log_static(
            path,
            &Ellipsoids3D::from_centers_and_half_sizes([c], [[*radius as f32; 3]])
                .with_colors([col])
                .with_fill_mode(FillMode::Solid),
        )?,
        urdf_rs::Geometry::Mesh { .. } => return Ok(false),
    }
    Ok(true)
}

/// Logs the static scene. Entity paths: `world` (view coordinates),
/// `world/exo/<link>/visual_<i>` (the link's `<visual>` shapes, or its
/// `<collision>` shapes when it has no visual), and `world/<body>/shape`
/// for every other body the plant built (`human/<segment>`, `ground`), as
/// the plant reports it ([`crate::plant::Actuator::body_shapes`]), or, in
/// a deploy's recording, as the scenario says the rig has them
/// (`scenario/human/<segment>`, `scenario/ground`: drawn, not measured).
pub(super) fn log_scene(rec: &mut RrdFile, model: &ExoModel, shapes: &[BodyShape]) -> Res {
    // The URDF's frame (REP 103): x forward, y left, z up.
    rec.log_static(super::WORLD, &ViewCoordinates::FLU())?;
    log_links(rec, model, &|l| format!("{}/exo/{l}", super::WORLD), None)?;
    // The ghost's entities are nested as the URDF tree (see write.rs).
    let tree: Vec<String> = LinkChain::from_robot(&model.robot)
        .relative_poses(|_| 0.0)
        .into_iter()
        .map(|(path, _, _)| path)
        .collect();
    let ghost_path = |link: &str| {
        let path = tree
            .iter()
            .find(|p| p.rsplit('/').next() == Some(link))
            .map_or(link, String::as_str);
        format!("{}/{path}", super::REFERENCE_ROOT)
    };
    log_links(rec, model, &ghost_path, Some(GHOST_ALPHA))?;
    log_bodies(rec, shapes)
}

/// Opacity of the reference ("ghost") leg.
const GHOST_ALPHA: f64 = 0.3;

/// Logs every URDF link's `<visual>` shapes (or its `<collision>` shapes
/// when it has no visual) under `entity(link)/visual_<i>`, in their
/// colours, with their alpha replaced by `alpha` if given.
fn log_links(
    rec: &mut RrdFile,
    model: &ExoModel,
    entity: &dyn Fn(&str) -> String,
    alpha: Option<f64>,
) -> Res {
    let robot = &model.robot;
    for link in &robot.links {
        let mut visuals: Vec<(&urdf_rs::Geometry, &urdf_rs::Pose, [f64; 4])> = link
            .visual
            .iter()
            .map(|v| {
                (
                    &v.geometry,
                    &v.origin,
                    visual_color(robot, v.material.as_ref()),
                )
            })
            .collect();
        if visuals.is_empty() {
            visuals = link
                .collision
                .iter()
                .map(|c| (&c.geometry, &c.origin, DEFAULT_COLOR))
                .collect();
        }
        for (i, (g, o, mut rgba)) in visuals.into_iter().enumerate() {
            if let Some(a) = alpha {
                rgba[3] = a;
            }
            let path = format!("{}/visual_{i}", entity(&link.name));
            log_shape(rec, &path, g, &crate::model::urdf_pose(o), rgba)?;
        }
    }
    Ok(())
}

/// Logs the plant's other bodies (subject, ground) under
/// `world/<body>/shape`.
fn log_bodies(rec: &mut RrdFile, shapes: &[BodyShape]) -> Res {
    for body in shapes {
        let rgba = if body.name.contains("human/") {
            HUMAN_RGBA
        } else {
            GROUND_RGBA
        };
        let path = format!("{}/{}/shape", super::WORLD, body.name);
        match body.shape {
            Shape::Capsule { from, to, radius } => rec.log_static(
                path,
                &capsule(from, to, radius)
                    .with_colors([color(rgba)])
                    .with_fill_mode(FillMode::Solid),
            )?,
            Shape::Cuboid { half_extents } => rec.log_static(
                path,
                &Boxes3D::from_half_sizes([half_extents.map(|x| x as f32)])
                    .with_colors([color(rgba)])
                    .with_fill_mode(FillMode::Solid),
            )?,
        }
    }
    Ok(())
}

/// A capsule from `from` to `to` (m, in its body's frame) of `radius` (m):
/// its length along its own +z, turned onto the segment by the shortest
/// rotation (half a turn about +y when the segment points down −z), the
/// shape rerun's `Capsules3D::from_endpoints_and_radii` draws (that one
/// needs the archetypes' glam feature).
fn capsule(from: [f64; 3], to: [f64; 3], radius: f64) -> Capsules3D {
    let (a, b) = (Vector3::from(from), Vector3::from(to));
    let d = b - a;
    let turn = if d.norm() > 0.0 {
        // Antiparallel to +z: half a turn about +y.
        UnitQuaternion::rotation_between(&Vector3::z(), &d).unwrap_or_else(|| {
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::PI)
        })
    } else {
        UnitQuaternion::identity()
    };
    Capsules3D::from_lengths_and_radii([d.norm() as f32], [radius as f32])
        .with_translations([f32x3(a)])
        .with_quaternions([quat(&turn)])
}

/// Where the foot-force arrow starts, in the foot link's frame: at the
/// sole's height (the bottom face of the foot link's first box), beside the
/// plate's outer (−y) edge so that it is not hidden inside the foot; else
/// the link origin. The foot link is the ankle joint's child. Returns
/// (link name, point).
pub(super) fn sole_point(model: &ExoModel) -> (String, Point3<f64>) {
    let foot = model.groups.children[2].clone();
    let point = match model.link_box(&foot) {
        Some((pose, half)) => pose * Point3::new(0.0, -half[1] - 2.0 * ARROW_RADIUS, -half[2]),
        None => Point3::origin(),
    };
    (foot, point)
}

/// Radius of the foot-force arrow's shaft, m.
pub(super) const ARROW_RADIUS: f64 = 0.008;
