//! The rapier plant: the URDF exoskeleton in rapier multibody joints, with
//! a passive spring ankle, the subject's limb, and foot contact.
//!
//! Physics is rapier's f32; everything at this module's boundary is f64.
//! Frames as in the URDF: x forward, y left, z up, gravity −z.

use crate::scenario::{AnkleSpec, ContactSpec, Friction, HumanSpec, SensorConfig};
use ::nalgebra::Vector2;
use rapier3d::prelude::*;

use super::drives::SimDrives;
use super::strap_bound::{StrapLink, StrapStability};
use super::{ActuatorError, BodyShape, Disturbances, DriveTrain, SensorModel};
use crate::model::{ExoModel, JointLimits, ModelError, GRAVITY};

/// Half extents of the ground (treadmill deck) box, m: its top face is at
/// `[contact] ground_height`.
pub const GROUND_HALF_EXTENTS: [f64; 3] = [1.0, 0.5, 0.05];

/// Everything the rapier plant needs.
#[derive(Debug, Clone)]
pub struct RapierPlantConfig {
    /// The exoskeleton (URDF and derived limits).
    pub model: ExoModel,
    /// "Actual" masses = URDF × this, `[thigh group, shank group]`.
    pub mass_scale: [f64; 2],
    /// "Actual" inertias = URDF × this.
    pub inertia_scale: [f64; 2],
    /// Physics step, s.
    pub physics_dt: f64,
    /// Rapier solver iterations per step.
    pub solver_iterations: usize,
    /// τHR and τL, injected as joint torques as in the analytic plant.
    pub disturbances: Disturbances,
    /// Joint friction, as in the analytic plant.
    pub friction: Friction,
    /// Encoder model.
    pub sensor: SensorConfig,
    /// Initial hip/knee angles (rad) and velocities (rad/s).
    pub initial: (Vector2<f64>, Vector2<f64>),
    /// The passive ankle.
    pub ankle: AnkleSpec,
    /// The subject's limb, if any.
    pub human: Option<HumanSpec>,
    /// The ground.
    pub contact: ContactSpec,
    /// Motor, gear and drive per joint ([`DriveTrain`]): its reflected
    /// inertia is rapier's per-DoF armature; ideal: the commanded torque
    /// acts on the joint.
    pub drive_train: DriveTrain,
    /// Reflected inertia at `[hip, knee]` besides the drive train's,
    /// kg·m².
    pub armature: [f64; 2],
    /// The patient's own torques (`[patient]`), if any.
    pub patient: Option<super::PatientLimb>,
}

impl RapierPlantConfig {
    /// The bare exo as the two-link model sees it: nominal masses, ankle
    /// locked, no disturbances, friction, noise, subject or ground, one
    /// substep per step of `physics_dt` (s).
    pub fn bare_exo(
        model: ExoModel,
        physics_dt: f64,
        initial: (Vector2<f64>, Vector2<f64>),
    ) -> Self {
        Self {
            model,
            mass_scale: [1.0, 1.0],
            inertia_scale: [1.0, 1.0],
            physics_dt,
            solver_iterations: 1,
            disturbances: Disturbances::NONE,
            friction: Friction::default(),
            sensor: SensorConfig::default(),
            initial,
            ankle: AnkleSpec {
                locked: true,
                ..AnkleSpec::default()
            },
            human: None,
            contact: ContactSpec::default(),
            drive_train: DriveTrain::default(),
            armature: [0.0, 0.0],
            patient: None,
        }
    }
}

/// A strap: a human segment body held to an exo link by a spring-damper in
/// the sagittal plane (x, z and rotation about the joint axis).
#[derive(Debug, Clone)]
struct Strap {
    /// Segment name ("thigh", "shank", "foot").
    name: &'static str,
    human: RigidBodyHandle,
    exo: RigidBodyHandle,
    /// Exo link index: 0 thigh, 1 shank, 2 foot.
    exo_link: usize,
    /// Attachment point (the segment's centre of mass at rest) in the exo
    /// link's frame.
    anchor: Vector,
    /// The strap's stiffness and damping.
    spec: HumanSpec,
}

impl Strap {
    /// What the stability bound needs of it.
    fn link(&self) -> StrapLink {
        let sp = &self.spec;
        StrapLink {
            human: self.human,
            exo: self.exo,
            anchor: self.anchor,
            k: [
                sp.strap_stiffness,
                sp.strap_stiffness,
                sp.strap_rotational_stiffness,
            ],
            c: [
                sp.strap_damping,
                sp.strap_damping,
                sp.strap_rotational_damping,
            ],
        }
    }
}

/// A revolute multibody joint keeps its one free coordinate on the joint
/// frame's angular x axis (rapier's `JointAxis::AngX`).
const REVOLUTE_COORD: usize = JointAxis::AngX as usize;

/// Where one revolute joint's degree of freedom lives in the multibody: the
/// multibody link whose parent joint it is. Its index in the generalized
/// velocities (rapier's `assembly_id`) is read from the link at each use:
/// rapier renumbers them when it first assembles the multibody (the fixed
/// root's six DoFs drop out).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Dof {
    link: usize,
}

impl Dof {
    /// The link, checked to exist when the plant was built.
    fn of(self, mb: &Multibody) -> &MultibodyLink {
        mb.link(self.link)
            .expect("the exo's links were checked at construction")
    }

    /// Index in the generalized velocities, accelerations, damping and
    /// friction of `mb`, now.
    fn index(self, mb: &Multibody) -> usize {
        self.of(mb).assembly_id()
    }

    /// The joint coordinate, rad.
    fn coord(self, mb: &Multibody) -> Real {
        self.of(mb).joint().coords()[REVOLUTE_COORD]
    }
}

/// The degree of freedom of the URDF joint `name`, loaded as the multibody
/// joint `handle`: an error naming the joint when rapier has no such link
/// or the joint is not a one-DoF revolute about its x axis.
fn revolute_dof(
    world: &PhysicsWorld,
    handle: MultibodyJointHandle,
    name: &str,
    model: &ExoModel,
) -> Result<Dof, ModelError> {
    let what = format!("joint \"{name}\"");
    let (mb, link) = world
        .multibody_joints
        .get(handle)
        .ok_or_else(|| invalid(model, &what, "has no rapier multibody".into()))?;
    let l = mb.link(link).ok_or_else(|| {
        invalid(
            model,
            &what,
            format!("multibody link {link} does not exist"),
        )
    })?;
    let locked = l.joint().data.locked_axes;
    if l.joint().ndofs() != 1 || locked.contains(JointAxesMask::ANG_X) {
        return Err(invalid(
            model,
            &what,
            format!(
                "rapier loaded it with {} degrees of freedom (locked axes {locked:?}); a revolute joint about its x axis was expected",
                l.joint().ndofs()
            ),
        ));
    }
    Ok(Dof { link })
}

/// The rapier backend of [`Actuator`](crate::plant::Actuator).
pub struct RapierPlant {
    world: PhysicsWorld,
    hip: MultibodyJointHandle,
    /// The hip's and the knee's degrees of freedom.
    dofs: [Dof; 2],
    /// The ankle's, unless it is locked.
    ankle: Option<Dof>,
    exo_bodies: [RigidBodyHandle; 3],
    foot_collider: Option<ColliderHandle>,
    ground_collider: Option<ColliderHandle>,
    /// The compliant deck's body and its spring (rest top height, k, c).
    deck: Option<(RigidBodyHandle, f64, f64, f64)>,
    straps: Vec<Strap>,
    /// Every URDF link's body, by link name (for [`Simulation::body_poses`]).
    link_bodies: Vec<(String, RigidBodyHandle)>,
    /// `rigid` segments: (name, exo link body, centre of mass in its frame).
    rigid_segments: Vec<(&'static str, RigidBodyHandle, Vector)>,
    /// The ground (deck) body.
    ground_body: Option<RigidBodyHandle>,
    /// The shapes of the subject's segments and the ground, as built.
    shapes: Vec<BodyShape>,
    /// World joint axis (normal to the sagittal plane).
    axis: Vector,
    limits: JointLimits,
    disturbances: Disturbances,
    friction: Friction,
    sensor: SensorModel,
    dt: f64,
    steps: u64,
    t: f64,
    /// Time asked of [`Simulation::advance`] not yet stepped (under half a
    /// physics step), s: a period that is not a whole number of steps
    /// (a late sample) is carried, not rounded away.
    owed: f64,
    /// The drives and the torque they apply.
    drives: SimDrives,
    drive_train: DriveTrain,
    foot_force: f64,
    strap_torque: Vector2<f64>,
    /// The patient's own torques (`[patient]`), if any.
    patient: Option<super::PatientLimb>,
    /// Substeps of each physics step, for the straps' stability
    /// ([`StrapStability::substeps`]).
    substeps: u32,
    /// The straps' stability at `physics_dt`, at the initial pose.
    stability: StrapStability,
}

/// An f64 point or direction, m, as rapier's f32 `Vector` (URDF frame).
fn rapier_vector(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32, y as f32, z as f32)
}

/// The model's error for a part of it (`what`) the plant cannot build.
fn invalid(model: &ExoModel, what: &str, message: String) -> ModelError {
    ModelError::Invalid {
        source_name: model.source_name.clone(),
        what: what.to_string(),
        message,
    }
}

impl RapierPlant {
    /// The exo's multibody. Its handle and links were checked when the
    /// plant was built ([`revolute_dof`]) and nothing removes them.
    fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get(self.hip)
            .expect("the exo multibody was checked at construction")
            .0
    }

    /// True joint state: (hip, knee angles in rad; their velocities in rad/s).
    pub fn state(&self) -> (Vector2<f64>, Vector2<f64>) {
        let mb = self.multibody();
        let qd = mb.generalized_velocity();
        (
            Vector2::from_fn(|k, _| self.dofs[k].coord(mb) as f64),
            Vector2::from_fn(|k, _| qd[self.dofs[k].index(mb)] as f64),
        )
    }

    /// World position of the origin (proximal joint) of the thigh (0),
    /// shank (1) or foot (2) link, m.
    pub fn body_origin(&self, link: usize) -> [f64; 3] {
        let p = self
            .world
            .bodies
            .get(self.exo_bodies[link])
            .map(|b| b.translation())
            .unwrap_or(Vector::ZERO);
        [p.x as f64, p.y as f64, p.z as f64]
    }

    /// Puts the hip and knee at angles `q` (rad) with velocities `qd`
    /// (rad/s), the ankle at rest; for model validation.
    pub fn set_state(&mut self, q: Vector2<f64>, qd: Vector2<f64>) {
        let (q_now, _) = self.state();
        let ankle = self.ankle.map(|dof| (dof, dof.coord(self.multibody())));
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.hip)
            .expect("the exo multibody was checked at construction");
        let mut disp: Vec<Real> = vec![0.0; mb.ndofs()];
        mb.generalized_velocity_mut().fill(0.0);
        for (k, dof) in self.dofs.iter().enumerate() {
            let i = dof.index(mb);
            disp[i] = (q[k] - q_now[k]) as Real;
            mb.generalized_velocity_mut()[i] = qd[k] as Real;
        }
        if let Some((dof, now)) = ankle {
            disp[dof.index(mb)] = -now;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, false);
    }

    /// Switches gravity on (9.81 m/s² along −z) or off.
    pub fn set_gravity(&mut self, on: bool) {
        self.world.gravity = if on {
            rapier_vector(0.0, 0.0, -GRAVITY)
        } else {
            Vector::ZERO
        };
    }

    /// The generalized acceleration of hip and knee (rad/s²) that rapier
    /// computes at the current state under joint torques `tau` (N·m, not
    /// saturated, not through a drive train), by taking one step. The
    /// state moves by that step.
    pub fn probe_acceleration(&mut self, tau: Vector2<f64>) -> Vector2<f64> {
        // Joint torques straight onto the joints: a drive train's winding
        // is left out of the probe (its armature stays on the DoFs).
        let drive_train = std::mem::take(&mut self.drive_train);
        self.drives.tau = tau;
        self.step();
        self.drive_train = drive_train;
        let mb = self.multibody();
        let acc = mb.generalized_acceleration();
        Vector2::from_fn(|k, _| acc[self.dofs[k].index(mb)] as f64)
    }

    /// The straps' stability at `physics_dt` ([`StrapStability`], from the
    /// initial pose; [`StrapStability::NONE`] without straps).
    pub fn strap_stability(&self) -> StrapStability {
        self.stability
    }

    /// How many substeps each physics step takes so that the straps stay
    /// stable ([`StrapStability::substeps`]; 1 without straps, at most
    /// [`crate::plant::strap_bound::MAX_STRAP_SUBSTEPS`]).
    pub fn strap_substeps(&self) -> u32 {
        self.substeps
    }

    /// One rapier step of `physics_dt`.
    pub fn step(&mut self) {
        let (q, qd) = self.state();
        let enabled = self.drives.enabled();
        let tau = self
            .drive_train
            .torque(self.drives.at(&qd), qd, enabled, self.dt);
        let patient = match self.patient.as_mut() {
            Some(p) => p.step(self.t, &q, &qd),
            None => Vector2::zeros(),
        };
        let net = tau + patient - self.disturbances.total(self.t) - self.friction.torque(&qd);
        for _ in 0..self.substeps {
            self.substep(&net);
        }
        self.steps += 1;
        self.t = self.steps as f64 * self.dt;
    }

    /// One substep of the physics step ([`RapierPlant::strap_substeps`]
    /// of them, each `physics_dt` / n long): the joint torques `net`
    /// (held over the step), the straps and the deck from the substep's
    /// state, then rapier's step; the foot's contact force from it.
    fn substep(&mut self, net: &Vector2<f64>) {
        for h in self
            .exo_bodies
            .iter()
            .chain(self.straps.iter().map(|s| &s.human))
        {
            if let Some(b) = self.world.bodies.get_mut(*h) {
                b.reset_forces(false);
                b.reset_torques(false);
            }
        }
        // Generalized joint torques as equal and opposite body torques about
        // the joint axis: rapier projects body wrenches through the link
        // Jacobians, so the thigh's −τ_knee cancels the shank's +τ_knee on
        // the hip coordinate.
        let a = self.axis;
        let torques = [(0, net[0] - net[1]), (1, net[1])];
        for (link, t) in torques {
            if let Some(b) = self.world.bodies.get_mut(self.exo_bodies[link]) {
                b.add_torque(a * t as Real, true);
            }
        }
        self.strap_torque = self.apply_straps();
        if let Some((h, rest, k, c)) = self.deck {
            if let Some(b) = self.world.bodies.get_mut(h) {
                b.reset_forces(false);
                let (z, vz) = (b.translation().z as f64, b.linvel().z as f64);
                b.add_force(rapier_vector(0.0, 0.0, -k * (z - rest) - c * vz), true);
            }
        }
        self.world.step();
        let h = self.dt / f64::from(self.substeps);
        self.foot_force = match (self.foot_collider, self.ground_collider) {
            (Some(f), Some(g)) => self
                .world
                .narrow_phase
                .contact_pair(f, g)
                .map(|p| (p.total_impulse().z.abs() as f64) / h)
                .unwrap_or(0.0),
            _ => 0.0,
        };
    }

    /// Applies every strap's spring-damper and returns its generalized
    /// torque on the hip and knee.
    fn apply_straps(&mut self) -> Vector2<f64> {
        let a = self.axis;
        let mut q = Vector2::zeros();
        let joint_pos = [self.joint_origin(0), self.joint_origin(1)];
        for s in &self.straps {
            let (Some(exo), Some(hum)) =
                (self.world.bodies.get(s.exo), self.world.bodies.get(s.human))
            else {
                continue;
            };
            let anchor = exo.position().transform_point(s.anchor);
            let v_anchor = exo.velocity_at_point(anchor);
            let dp = hum.translation() - anchor; // the segment body's origin is its centre of mass
            let dv = hum.linvel() - v_anchor;
            let rel = exo.rotation().inverse() * *hum.rotation();
            let (ax, ang) = rel.to_axis_angle();
            let phi = ang * ax.dot(exo.rotation().inverse() * a);
            let omega = (hum.angvel() - exo.angvel()).dot(a);
            let sp = &s.spec;
            let mut f_h = -(dp * sp.strap_stiffness as Real) - dv * sp.strap_damping as Real;
            f_h -= a * f_h.dot(a); // in the sagittal plane only
            let m_h = -(sp.strap_rotational_stiffness as Real) * phi
                - (sp.strap_rotational_damping as Real) * omega;
            // Reaction on the exo link: −f_h at the anchor and −m_h about a.
            for (j, jp) in joint_pos.iter().enumerate() {
                let distal = s.exo_link >= j;
                if distal {
                    let moment = (anchor - *jp).cross(-f_h).dot(a) - m_h;
                    q[j] += moment as f64;
                }
            }
            let (exo_h, hum_h) = (s.exo, s.human);
            if let Some(b) = self.world.bodies.get_mut(hum_h) {
                b.add_force(f_h, true);
                b.add_torque(a * m_h, true);
            }
            if let Some(b) = self.world.bodies.get_mut(exo_h) {
                b.add_force_at_point(-f_h, anchor, true);
                b.add_torque(a * -m_h, true);
            }
        }
        q
    }

    /// World position of the hip (0) or knee (1) joint.
    fn joint_origin(&self, j: usize) -> Vector {
        self.world
            .bodies
            .get(self.exo_bodies[j])
            .map(|b| b.translation())
            .unwrap_or(Vector::ZERO)
    }

    fn check(&self) -> Result<(), ActuatorError> {
        let (q, qd) = self.state();
        super::check_divergence(self.t, &q, &qd, &self.limits)
    }
}

mod backend;
mod world;
