//! Building the rapier plant's world: the URDF through rapier3d-urdf into
//! multibody joints, the masses scaled, the ankle spring and the URDF's
//! damping, the subject's segments (rigid or strapped), the ground.

use crate::model::{winter_segments, Segment};
use crate::scenario::{Attachment, ContactSpec, HumanSpec};
use ::nalgebra::{Isometry3, Point3, Vector2};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};

use super::{
    invalid, rapier_vector, revolute_dof, Dof, RapierPlant, RapierPlantConfig, Strap,
    GROUND_HALF_EXTENTS, REVOLUTE_COORD,
};
use crate::model::{ExoModel, LinkGroups, ModelError, GRAVITY};
use crate::plant::drives::SimDrives;
use crate::plant::strap_bound::{self, StrapStability};
use crate::plant::{BodyShape, SensorModel, Shape};

impl RapierPlant {
    /// Builds the world: the URDF through rapier3d-urdf into multibody
    /// joints (root fixed, self-contacts off, every body kept awake), then
    /// the ankle spring, the URDF damping, the limb and the ground.
    pub fn new(cfg: RapierPlantConfig) -> Result<Self, ModelError> {
        let model = &cfg.model;
        let robot = robot_to_load(&cfg);
        let options = UrdfLoaderOptions {
            make_roots_fixed: true,
            rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
            ..UrdfLoaderOptions::default()
        };
        let urdf = UrdfRobot::from_robot(&robot, options, std::path::Path::new("."));
        let joint_names: Vec<String> = urdf
            .joints
            .iter()
            .map(|j| robot.joints[j.urdf_joint_index].name.clone())
            .collect();
        let link_names: Vec<String> = urdf
            .links
            .iter()
            .map(|l| robot.links[l.urdf_link_index].name.clone())
            .collect();
        let mut world = new_world(&cfg);
        let handles = urdf.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let loaded = Loaded {
            model,
            joint_names: &joint_names,
            link_names: &link_names,
            handles: &handles,
        };
        let hip = loaded.joint("hip")?;
        let knee = loaded.joint("knee")?;
        let ankle = if cfg.ankle.locked {
            None
        } else {
            Some(loaded.joint("ankle")?)
        };
        let [thigh, shank, foot] = &model.groups.children;
        let exo_bodies = [loaded.body(thigh)?, loaded.body(shank)?, loaded.body(foot)?];
        let foot_collider = keep_only_the_foot_collider(&mut world, &loaded, foot, &cfg.contact);
        let dofs = [
            revolute_dof(&world, hip, "hip", model)?,
            revolute_dof(&world, knee, "knee", model)?,
        ];
        let ankle_dof = ankle
            .map(|a| revolute_dof(&world, a, "ankle", model))
            .transpose()?;
        set_dynamics_and_pose(&mut world, &robot, &cfg, hip, dofs, ankle_dof)?;
        let axis = {
            let a = model.axis_world;
            rapier_vector(a[0], a[1], a[2])
        };
        let mut shapes = vec![];
        let (straps, rigid_segments) = match cfg.human {
            Some(h) => add_subject(&mut world, model, &h, exo_bodies, &mut shapes),
            None => (vec![], vec![]),
        };
        let ground = cfg
            .contact
            .enabled
            .then(|| add_ground(&mut world, &cfg.contact, &mut shapes));
        let mut plant = Self {
            owed: 0.0,
            world,
            hip,
            dofs,
            ankle: ankle_dof,
            exo_bodies,
            foot_collider,
            ground_collider: ground.as_ref().map(|g| g.collider),
            deck: ground.as_ref().and_then(|g| g.deck),
            straps,
            link_bodies: link_names
                .iter()
                .zip(&handles.links)
                .map(|(n, l)| (n.clone(), l.body))
                .collect(),
            rigid_segments,
            ground_body: ground.as_ref().map(|g| g.body),
            shapes,
            axis,
            limits: model.limits,
            disturbances: cfg.disturbances,
            friction: cfg.friction,
            sensor: SensorModel::new(cfg.sensor),
            dt: cfg.physics_dt,
            steps: 0,
            t: 0.0,
            drives: SimDrives::default(),
            drive_train: cfg.drive_train,
            foot_force: 0.0,
            strap_torque: Vector2::zeros(),
            patient: cfg.patient,
            substeps: 1,
            stability: StrapStability::NONE,
        };
        let links: Vec<_> = plant.straps.iter().map(Strap::link).collect();
        plant.stability =
            strap_bound::strap_stability(&mut plant.world, plant.hip, &links, plant.axis, plant.dt);
        // Refused by the scenario's check (`setup::build_plant`) past the
        // most substeps; run at the most meanwhile.
        plant.substeps = plant
            .stability
            .substeps()
            .unwrap_or(strap_bound::MAX_STRAP_SUBSTEPS);
        plant.world.integration_parameters.dt = (plant.dt / f64::from(plant.substeps)) as Real;
        Ok(plant)
    }
}

/// Multiplies the masses (and inertias) of the model's thigh group and
/// shank group ([`LinkGroups`], the grouping the analytic lumping used).
fn scale_masses(
    robot: &mut urdf_rs::Robot,
    groups: &LinkGroups,
    mass: [f64; 2],
    inertia: [f64; 2],
) {
    for link in robot.links.iter_mut() {
        if let Some(g) = groups.group_of(&link.name) {
            link.inertial.mass.value *= mass[g];
            let i = &mut link.inertial.inertia;
            for x in [
                &mut i.ixx, &mut i.ixy, &mut i.ixz, &mut i.iyy, &mut i.iyz, &mut i.izz,
            ] {
                *x *= inertia[g];
            }
        }
    }
}

/// The segment's centre of mass in its exo link's frame.
fn seg_com(seg: &Segment) -> Vector {
    rapier_vector(seg.com_forward, seg.com_lateral, -seg.com_depth)
}

/// The foot drawn lying on the exo's foot plate (`pose`, `half` sizes, in
/// the foot link's frame), heel to toe, `lateral` m to the side of the
/// plate's middle (beside the bar, where the shank is drawn), in the foot
/// segment's own frame (origin at its centre of mass). Only the drawing:
/// the foot's mass stays where Winter's table puts it.
fn foot_on_plate(seg: &Segment, pose: &Isometry3<f64>, half: [f64; 3], lateral: f64) -> Shape {
    let r = seg.radius();
    let com = Point3::new(seg.com_forward, seg.com_lateral, -seg.com_depth);
    let at = |x: f64| {
        let p = pose * Point3::new(x, 0.0, half[2] + r) - com;
        [p.x, p.y + lateral, p.z]
    };
    Shape::Capsule {
        from: at(-half[0] + r),
        to: at(half[0] - r),
        radius: r,
    }
}

/// The shank drawn from the knee down to the exo's ankle (`l2` m below the
/// knee), where the foot is drawn, in the segment's own frame (origin at
/// its centre of mass): Winter's shank is shorter than the exo's (0.416 m
/// against 0.464 m for the default subject) and would end above the
/// foot. Only the drawing: its mass stays where Winter's table puts it.
fn shank_to_ankle(seg: &Segment, l2: f64) -> Shape {
    let r = seg.radius();
    Shape::Capsule {
        from: [0.0, 0.0, seg.com_depth - r],
        to: [0.0, 0.0, seg.com_depth - l2],
        radius: r,
    }
}

/// The segment's mass properties, centred at `com` in its body's frame.
fn segment_mprops(seg: &Segment, com: Vector) -> MassProperties {
    let i = seg.inertia;
    MassProperties::new(com, seg.mass as Real, rapier_vector(i, i, 0.2 * i))
}

/// The URDF as the plant loads it: the "actual" masses and inertias
/// (scaled per link group), the ankle fixed when `[ankle] locked`.
fn robot_to_load(cfg: &RapierPlantConfig) -> urdf_rs::Robot {
    let model = &cfg.model;
    let mut robot = model.robot.clone();
    scale_masses(&mut robot, &model.groups, cfg.mass_scale, cfg.inertia_scale);
    if cfg.ankle.locked {
        if let Some(j) = robot.joints.iter_mut().find(|j| j.name == "ankle") {
            j.joint_type = urdf_rs::JointType::Fixed;
        }
    }
    robot
}

/// An empty world: gravity along −z, the physics step, the solver's
/// iterations.
fn new_world(cfg: &RapierPlantConfig) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = rapier_vector(0.0, 0.0, -GRAVITY);
    world.integration_parameters.dt = cfg.physics_dt as Real;
    world.integration_parameters.num_solver_iterations = cfg.solver_iterations.max(1);
    world
}

/// What rapier3d-urdf inserted, looked up by URDF name.
struct Loaded<'a> {
    model: &'a ExoModel,
    joint_names: &'a [String],
    link_names: &'a [String],
    handles: &'a rapier3d_urdf::UrdfRobotHandles<Option<MultibodyJointHandle>>,
}

impl Loaded<'_> {
    /// The multibody joint of the URDF joint `name`.
    fn joint(&self, name: &str) -> Result<MultibodyJointHandle, ModelError> {
        self.joint_names
            .iter()
            .position(|n| n == name)
            .and_then(|i| self.handles.joints[i].joint)
            .ok_or_else(|| {
                invalid(
                    self.model,
                    &format!("joint \"{name}\""),
                    "was not loaded as a multibody joint by rapier3d-urdf".into(),
                )
            })
    }

    /// The rigid body of the URDF link `name`.
    fn body(&self, name: &str) -> Result<RigidBodyHandle, ModelError> {
        self.link_names
            .iter()
            .position(|n| n == name)
            .map(|i| self.handles.links[i].body)
            .ok_or_else(|| {
                invalid(
                    self.model,
                    &format!("link \"{name}\""),
                    "was not loaded by rapier3d-urdf".into(),
                )
            })
    }
}

/// Only the foot plate can touch anything (self-contacts are off and the
/// ground is the only other collider), so every other collider would only
/// cost broad- and narrow-phase time: they are removed (they carry no
/// mass: the URDF <inertial> sets the mass properties). The foot's first
/// collider, with contact on.
fn keep_only_the_foot_collider(
    world: &mut PhysicsWorld,
    loaded: &Loaded,
    foot: &str,
    contact: &ContactSpec,
) -> Option<ColliderHandle> {
    let mut foot_collider = None;
    for (name, link) in loaded.link_names.iter().zip(&loaded.handles.links) {
        for c in &link.colliders {
            if name == foot && contact.enabled && foot_collider.is_none() {
                foot_collider = Some(c.handle);
            } else {
                world.colliders.remove(
                    c.handle,
                    &mut world.islands,
                    &mut world.bodies,
                    &mut world.soft_bodies,
                    false,
                );
            }
        }
    }
    foot_collider
}

/// Per DoF, the URDF's <dynamics damping friction>, which rapier3d-urdf
/// ignores: viscous damping (replacing rapier's default 0.1 N·m·s/rad) and
/// dry friction (rapier's `frictions`, MuJoCo's frictionloss); then the
/// ankle spring and the initial pose and velocity.
fn set_dynamics_and_pose(
    world: &mut PhysicsWorld,
    robot: &urdf_rs::Robot,
    cfg: &RapierPlantConfig,
    hip: MultibodyJointHandle,
    dofs: [Dof; 2],
    ankle_dof: Option<Dof>,
) -> Result<(), ModelError> {
    let model = &cfg.model;
    let dynamics_of = |name: &str| {
        robot
            .joints
            .iter()
            .find(|j| j.name == name)
            .and_then(|j| j.dynamics.as_ref())
            .map(|d| (d.damping as Real, d.friction as Real))
            .unwrap_or((0.0, 0.0))
    };
    let damping_of = |name: &str| dynamics_of(name).0;
    let friction_of = |name: &str| dynamics_of(name).1;
    let (mb, _) = world
        .multibody_joints
        .get_mut(hip)
        .ok_or_else(|| invalid(model, "joint \"hip\"", "has no multibody".into()))?;
    let mut disp: Vec<Real> = vec![0.0; mb.ndofs()];
    let named = [
        ("hip", Some(dofs[0])),
        ("knee", Some(dofs[1])),
        ("ankle", ankle_dof),
    ];
    for (name, dof) in named {
        let Some(dof) = dof else { continue };
        let i = dof.index(mb);
        mb.damping_mut()[i] = damping_of(name);
        mb.frictions_mut()[i] = friction_of(name);
    }
    let drive = cfg.drive_train.armature();
    let armature = [0, 1].map(|k| drive[k] + cfg.armature[k]);
    for (k, dof) in dofs.iter().enumerate() {
        let i = dof.index(mb);
        disp[i] = cfg.initial.0[k] as Real;
        mb.generalized_velocity_mut()[i] = cfg.initial.1[k] as Real;
        // The motor's reflected rotor inertia N² J_r (MuJoCo's armature).
        if armature[k] != 0.0 {
            mb.armature_mut()[i] = armature[k] as Real;
        }
    }
    if let Some(dof) = ankle_dof {
        let l = mb
            .link_mut(dof.link)
            .ok_or_else(|| invalid(model, "joint \"ankle\"", "lost its multibody link".into()))?;
        l.joint.set_spring(
            REVOLUTE_COORD,
            cfg.ankle.stiffness as Real,
            cfg.ankle.rest_angle as Real,
        );
    }
    mb.apply_displacements(&disp);
    mb.forward_kinematics(&world.bodies, false);
    mb.update_rigid_bodies(&mut world.bodies, false);
    Ok(())
}

/// The subject's thigh, shank and foot (Winter's segments) on their exo
/// links, rigid or strapped, and their drawn shapes; the straps and the
/// rigid segments.
#[allow(clippy::type_complexity)]
fn add_subject(
    world: &mut PhysicsWorld,
    model: &ExoModel,
    h: &HumanSpec,
    exo_bodies: [RigidBodyHandle; 3],
    shapes: &mut Vec<BodyShape>,
) -> (Vec<Strap>, Vec<(&'static str, RigidBodyHandle, Vector)>) {
    let mut straps = vec![];
    let mut rigid_segments = vec![];
    // Where the shank is drawn beside its bar: the foot is drawn there too.
    let mut shank_lateral = 0.0;
    for mut seg in winter_segments(h.mass_kg, h.height_m) {
        // The exo's bars run along the outside (−y) of the limb:
        // thigh and shank sit beside their bar, on its +y side.
        // Sagittal dynamics do not depend on y.
        if seg.exo_link < 2 {
            // tidy: zero is a link drawn without a box: no bar to sit beside.
            let bar = model
                .link_box(&model.groups.children[seg.exo_link])
                .map_or(0.0, |(_, half)| half[1]);
            seg.com_lateral = seg.radius() + bar;
        }
        if seg.exo_link == 1 {
            shank_lateral = seg.com_lateral;
        }
        let shape = match (seg.exo_link, model.link_box(&model.groups.children[2])) {
            (2, Some((pose, half))) => foot_on_plate(&seg, &pose, half, shank_lateral),
            (1, _) => shank_to_ankle(&seg, model.params.l2),
            _ => seg.capsule(),
        };
        shapes.push(BodyShape {
            name: format!("human/{}", seg.name),
            shape,
        });
        let exo = exo_bodies[seg.exo_link];
        match h.attach {
            Attachment::Rigid => {
                add_rigid_segment(world, exo, &seg);
                rigid_segments.push((seg.name, exo, seg_com(&seg)));
            }
            Attachment::Strap => straps.push(add_strap_segment(world, exo, &seg, *h)),
        }
    }
    (straps, rigid_segments)
}

/// The ground a contact scenario adds: a fixed slab, or a deck on a
/// vertical spring; its drawn shape.
struct Ground {
    body: RigidBodyHandle,
    collider: ColliderHandle,
    /// (body, rest height of its centre, stiffness, damping) of a deck.
    deck: Option<(RigidBodyHandle, f64, f64, f64)>,
}

fn add_ground(world: &mut PhysicsWorld, c: &ContactSpec, shapes: &mut Vec<BodyShape>) -> Ground {
    let [hx, hy, hz] = GROUND_HALF_EXTENTS;
    let centre = rapier_vector(0.0, 0.0, c.ground_height - hz);
    let builder = if c.deck_stiffness > 0.0 {
        RigidBodyBuilder::dynamic()
            .translation(centre)
            .can_sleep(false)
            .gravity_scale(0.0)
            .enabled_translations(false, false, true)
            .lock_rotations()
    } else {
        RigidBodyBuilder::fixed().translation(centre)
    };
    let body = world.bodies.insert(builder);
    shapes.push(BodyShape {
        name: "ground".into(),
        shape: Shape::Cuboid {
            half_extents: GROUND_HALF_EXTENTS,
        },
    });
    let collider = ColliderBuilder::cuboid(hx as Real, hy as Real, hz as Real)
        .friction(c.friction as Real)
        .mass(c.deck_mass.max(0.1) as Real)
        .build();
    let deck = (c.deck_stiffness > 0.0).then_some((
        body,
        c.ground_height - hz,
        c.deck_stiffness,
        c.deck_damping,
    ));
    let collider = world
        .colliders
        .insert_with_parent(collider, body, &mut world.bodies);
    Ground {
        body,
        collider,
        deck,
    }
}

/// `rigid`: the segment's mass and inertia become part of the exo link.
fn add_rigid_segment(world: &mut PhysicsWorld, exo: RigidBodyHandle, seg: &Segment) {
    let com = seg_com(seg);
    if let Some(b) = world.bodies.get_mut(exo) {
        // local_mprops is computed lazily: bring it up to date first (the
        // colliders are massless, so it is the URDF <inertial>).
        b.recompute_mass_properties_from_colliders(&world.colliders);
        let total = b.mass_properties().local_mprops + segment_mprops(seg, com);
        b.set_additional_mass_properties(total, false);
    }
}

/// `strap`: the segment is a planar body of its own, held by a strap.
fn add_strap_segment(
    world: &mut PhysicsWorld,
    exo: RigidBodyHandle,
    seg: &Segment,
    spec: HumanSpec,
) -> Strap {
    let anchor = seg_com(seg);
    let exo_pose = *world.bodies[exo].position();
    let body = RigidBodyBuilder::dynamic()
        .pose(Pose::from_parts(
            exo_pose.transform_point(anchor),
            exo_pose.rotation,
        ))
        .can_sleep(false)
        .enabled_translations(true, false, true)
        .enabled_rotations(false, true, false)
        .additional_mass_properties(segment_mprops(seg, Vector::ZERO))
        .build();
    let h = world.bodies.insert(body);
    Strap {
        name: seg.name,
        human: h,
        exo,
        exo_link: seg.exo_link,
        anchor,
        spec,
    }
}
