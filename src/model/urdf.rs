//! Deriving the two-link parameters from the exoskeleton URDF (urdf-rs).
//!
//! The URDF must hold a single tree with the joints `hip` and `knee`
//! (revolute, driven) and `ankle` (revolute, passive). Everything rigidly
//! attached below `hip` and above `knee` is lumped into link 1 (the thigh);
//! everything below `knee`, the foot included with the ankle at rest, is
//! lumped into link 2 (the shank) with the parallel-axis theorem.

use std::collections::{HashMap, HashSet};
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

use super::{JointLimits, TwoLinkParams, GRAVITY};

/// The shipped exoskeleton URDF, embedded so the binary works on its own.
pub const EMBEDDED_URDF: &str = include_str!("../../urdf/exo.urdf");

/// Why a URDF could not be turned into an exoskeleton model.
#[derive(Debug, Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{source_name}: cannot read: {error}")]
    Io {
        /// File path.
        source_name: String,
        /// The I/O error.
        error: std::io::Error,
    },
    /// urdf-rs could not parse the XML.
    #[error("{source_name}: not a valid URDF: {message}")]
    Parse {
        /// File path or "embedded".
        source_name: String,
        /// Parser message, on one line.
        message: String,
    },
    /// The URDF parses but does not describe a usable exoskeleton.
    #[error("{source_name}: {what}: {message}")]
    Invalid {
        /// File path or "embedded".
        source_name: String,
        /// The element, e.g. `joint "knee"` or `link "thigh" <mass>`.
        what: String,
        /// What is wrong with it.
        message: String,
    },
}

/// Which URDF links make up each link of the two-link model: the one
/// grouping that the analytic lumping and every simulated backend share (a
/// plant that scales "the thigh" must scale the links the model lumped
/// into m1).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LinkGroups {
    /// Link 1: the hip's child and every link fixed to it above the knee.
    pub thigh: Vec<String>,
    /// Link 2: the knee's child and everything below it, the foot (the
    /// ankle's subtree) included.
    pub shank: Vec<String>,
    /// The child links of the hip, the knee and the ankle: `[thigh, shank,
    /// foot]`.
    pub children: [String; 3],
}

impl LinkGroups {
    /// The model link (0 thigh, 1 shank) a URDF link belongs to; `None` for
    /// links above the hip (the fixed frame).
    pub fn group_of(&self, link: &str) -> Option<usize> {
        if self.thigh.iter().any(|l| l == link) {
            Some(0)
        } else if self.shank.iter().any(|l| l == link) {
            Some(1)
        } else {
            None
        }
    }
}

/// What [`Deriver::derive`] finds in a URDF.
struct Derived {
    params: TwoLinkParams,
    limits: JointLimits,
    groups: LinkGroups,
    axis_world: Vector3<f64>,
}

/// An exoskeleton model: the parsed URDF and the two-link parameters
/// derived from it.
#[derive(Debug, Clone)]
pub struct ExoModel {
    /// Where the URDF came from (a path, or `embedded:urdf/exo.urdf`).
    pub source_name: String,
    /// The parsed URDF, for backends that need the full geometry.
    pub robot: urdf_rs::Robot,
    /// Nominal two-link parameters, foot lumped into the shank.
    pub params: TwoLinkParams,
    /// Hip and knee limits.
    pub limits: JointLimits,
    /// The URDF links of the thigh and the shank (with the foot).
    pub groups: LinkGroups,
    /// The hip axis in the world frame (unit, along ±y).
    pub axis_world: [f64; 3],
}

impl ExoModel {
    /// The shipped `urdf/exo.urdf`, compiled into the binary.
    pub fn embedded() -> Result<Self, ModelError> {
        Self::from_urdf_str(EMBEDDED_URDF, "embedded:urdf/exo.urdf")
    }

    /// Reads and derives the model from a URDF file.
    pub fn from_urdf_file(path: &Path) -> Result<Self, ModelError> {
        let source_name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| ModelError::Io {
            source_name: source_name.clone(),
            error,
        })?;
        Self::from_urdf_str(&text, &source_name)
    }

    /// Parses URDF text; `source_name` is used in error messages.
    pub fn from_urdf_str(text: &str, source_name: &str) -> Result<Self, ModelError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse {
            source_name: source_name.to_string(),
            message: one_line(&e.to_string()),
        })?;
        Deriver {
            robot: &robot,
            source_name,
        }
        .derive()
        .map(|d| ExoModel {
            source_name: source_name.to_string(),
            robot: robot.clone(),
            params: d.params,
            limits: d.limits,
            groups: d.groups,
            axis_world: [d.axis_world.x, d.axis_world.y, d.axis_world.z],
        })
    }
}

/// `Err` naming the first non-finite entry of an `<origin>`.
fn finite_pose(pose: &urdf_rs::Pose) -> Result<(), String> {
    let names = ["x", "y", "z", "roll", "pitch", "yaw"];
    for (name, v) in names.iter().zip(pose.xyz.iter().chain(pose.rpy.iter())) {
        if !v.is_finite() {
            return Err(format!("{name} must be finite, got {v}"));
        }
    }
    Ok(())
}

impl ExoModel {
    /// The first box shape of link `link` (its `<collision>` boxes first,
    /// else its `<visual>` ones): its pose in the link's frame and its half
    /// sizes along its own x, y, z, m. The foot plate, the bars.
    pub fn link_box(&self, link: &str) -> Option<(Isometry3<f64>, [f64; 3])> {
        let l = self.robot.links.iter().find(|l| l.name == link)?;
        l.collision
            .iter()
            .map(|c| (&c.geometry, &c.origin))
            .chain(l.visual.iter().map(|v| (&v.geometry, &v.origin)))
            .find_map(|(g, o)| match g {
                urdf_rs::Geometry::Box { size } => {
                    Some((iso(o), [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0]))
                }
                _ => None,
            })
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

pub(crate) fn iso(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let rot = Rotation3::from_euler_angles(pose.rpy[0], pose.rpy[1], pose.rpy[2]);
    Isometry3::from_parts(
        Translation3::new(pose.xyz[0], pose.xyz[1], pose.xyz[2]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// Mass, centre of mass and inertia about an axis, accumulated over bodies.
#[derive(Default)]
struct Lump {
    mass: f64,
    /// Σ m·c
    moment: Vector3<f64>,
    /// (mass, com, inertia about the axis through its own com)
    parts: Vec<(f64, Point3<f64>, f64)>,
}

/// The URDF's links and joints by name.
struct Tree<'a> {
    links: HashMap<&'a str, &'a urdf_rs::Link>,
    joints: HashMap<&'a str, &'a urdf_rs::Joint>,
    /// Each link's parent joint.
    parent_of: HashMap<&'a str, &'a urdf_rs::Joint>,
    /// Each link's child joints.
    children: HashMap<&'a str, Vec<&'a urdf_rs::Joint>>,
}

/// The hip's frame as the two-link model sees it.
struct Frame {
    /// The joint axis, hip frame.
    axis: Vector3<f64>,
    /// The joint axis, world frame.
    axis_world: Vector3<f64>,
    /// Gravity's direction, hip frame.
    down: Vector3<f64>,
    /// Forward in the sagittal plane, hip frame.
    fwd: Vector3<f64>,
    /// The knee's origin, hip frame, m.
    knee_in_hip: Vector3<f64>,
    /// Hip to knee, knee to ankle, m.
    l1: f64,
    l2: f64,
}

struct Deriver<'a> {
    robot: &'a urdf_rs::Robot,
    source_name: &'a str,
}

const GEOM_TOL: f64 = 1e-4;

impl Deriver<'_> {
    fn err(&self, what: impl Into<String>, message: impl Into<String>) -> ModelError {
        ModelError::Invalid {
            source_name: self.source_name.to_string(),
            what: what.into(),
            message: message.into(),
        }
    }

    /// The two-link model of the URDF, in the order a reader checks one:
    /// the tree, the three named joints, the numbers, the chain, the
    /// sagittal frame, then the lumped links.
    fn derive(&self) -> Result<Derived, ModelError> {
        let tree = self.tree()?;
        let [hip, knee, ankle] = self.named_joints(&tree)?;
        self.check_connected(&tree)?;
        self.check_numbers()?;
        self.check_chain(hip, knee, ankle)?;
        let frame = self.sagittal_frame(&tree, hip, knee, ankle)?;
        let (lump1, lump2, groups) = self.lump_links(&tree, [hip, knee, ankle], &frame.axis)?;
        let thigh = tree.links[hip.child.link.as_str()];
        let shank = tree.links[knee.child.link.as_str()];
        for l in [thigh, shank] {
            if l.inertial.mass.value <= 0.0 {
                return Err(self.err(
                    format!("link \"{}\" <mass>", l.name),
                    format!("must be > 0, got {}", l.inertial.mass.value),
                ));
            }
        }
        let Frame {
            axis,
            axis_world,
            down,
            fwd,
            knee_in_hip,
            l1,
            l2,
        } = frame;
        let (m1, d1, i1) =
            self.collapse(&lump1, &Vector3::zeros(), &down, &fwd, &axis, &thigh.name)?;
        let (m2, d2, i2) = self.collapse(&lump2, &knee_in_hip, &down, &fwd, &axis, &shank.name)?;
        let params = TwoLinkParams {
            m1,
            m2,
            l1,
            l2,
            d1,
            d2,
            e1: 0.0,
            e2: 0.0,
            i1,
            i2,
            g: GRAVITY,
            armature: [0.0, 0.0],
        };
        let limits = JointLimits {
            lower: [hip.limit.lower, knee.limit.lower],
            upper: [hip.limit.upper, knee.limit.upper],
            effort: [hip.limit.effort, knee.limit.effort],
            velocity: [hip.limit.velocity, knee.limit.velocity],
        };
        Ok(Derived {
            params,
            limits,
            groups,
            axis_world,
        })
    }

    /// The links and joints by name, each link's parent joint and child
    /// joints: no name twice, no unknown link, no link with two parents.
    fn tree(&self) -> Result<Tree<'_>, ModelError> {
        let links: HashMap<&str, &urdf_rs::Link> = {
            let mut m = HashMap::new();
            for l in &self.robot.links {
                if m.insert(l.name.as_str(), l).is_some() {
                    return Err(self.err(format!("link \"{}\"", l.name), "declared twice"));
                }
            }
            m
        };
        if links.is_empty() {
            return Err(self.err("robot", "has no links"));
        }
        let mut parent_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        let mut joints: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        for j in &self.robot.joints {
            let what = format!("joint \"{}\"", j.name);
            if joints.insert(j.name.as_str(), j).is_some() {
                return Err(self.err(what, "declared twice"));
            }
            for l in [&j.parent.link, &j.child.link] {
                if !links.contains_key(l.as_str()) {
                    return Err(self.err(what, format!("refers to unknown link \"{l}\"")));
                }
            }
            if parent_of.insert(j.child.link.as_str(), j).is_some() {
                return Err(self.err(
                    format!("link \"{}\"", j.child.link),
                    "is the child of two joints (a cycle or a graph, not a tree)",
                ));
            }
        }
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        for j in &self.robot.joints {
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        Ok(Tree {
            links,
            joints,
            parent_of,
            children,
        })
    }

    /// `hip` and `knee` (driven) and `ankle` (revolute): their absence is
    /// the likeliest mistake, so they are looked for first.
    fn named_joints<'t>(&self, tree: &Tree<'t>) -> Result<[&'t urdf_rs::Joint; 3], ModelError> {
        let joints = &tree.joints;
        let hip = self.driven_joint(joints, "hip")?;
        let knee = self.driven_joint(joints, "knee")?;
        let ankle = joints.get("ankle").copied().ok_or_else(|| {
            self.err(
                "joint \"ankle\"",
                "is missing (the passive ankle, parent the shank)",
            )
        })?;
        if !matches!(ankle.joint_type, urdf_rs::JointType::Revolute) {
            return Err(self.err(
                "joint \"ankle\"",
                format!("must be revolute, found {:?}", ankle.joint_type).to_lowercase(),
            ));
        }
        Ok([hip, knee, ankle])
    }

    /// One root, and every link hanging off it (a cycle is unreachable).
    fn check_connected(&self, tree: &Tree) -> Result<(), ModelError> {
        let (links, parent_of, children) = (&tree.links, &tree.parent_of, &tree.children);
        let roots: Vec<&str> = self
            .robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_of.contains_key(n))
            .collect();
        match roots.len() {
            0 => return Err(self.err("robot", "has no root link (the joints form a cycle)")),
            1 => {}
            _ => {
                return Err(self.err(
                    "robot",
                    format!(
                        "has {} root links ({}); it must be one tree",
                        roots.len(),
                        roots.join(", ")
                    ),
                ))
            }
        }
        let mut seen = HashSet::new();
        let mut stack = vec![roots[0]];
        while let Some(l) = stack.pop() {
            seen.insert(l);
            for j in children.get(l).into_iter().flatten() {
                stack.push(j.child.link.as_str());
            }
        }
        if seen.len() != links.len() {
            let mut lost: Vec<&str> = links
                .keys()
                .copied()
                .filter(|l| !seen.contains(l))
                .collect();
            lost.sort();
            return Err(self.err(
                "robot",
                format!(
                    "links not connected to the root \"{}\" (a cycle): {}",
                    roots[0],
                    lost.join(", ")
                ),
            ));
        }
        Ok(())
    }

    /// Every number of every joint, geometry and inertial is usable.
    fn check_numbers(&self) -> Result<(), ModelError> {
        for j in &self.robot.joints {
            self.check_joint_numbers(j)?;
        }
        for l in &self.robot.links {
            self.check_geometry_numbers(l)?;
        }
        for l in &self.robot.links {
            self.check_inertial_numbers(l)?;
        }
        Ok(())
    }

    /// A link's mass ≥ 0, its inertia finite with a diagonal ≥ 0, its
    /// inertial origin finite.
    fn check_inertial_numbers(&self, l: &urdf_rs::Link) -> Result<(), ModelError> {
        let what = format!("link \"{}\"", l.name);
        let m = l.inertial.mass.value;
        if !m.is_finite() || m < 0.0 {
            return Err(self.err(
                format!("{what} <mass>"),
                format!("must be a finite number >= 0, got {m}"),
            ));
        }
        let i = &l.inertial.inertia;
        for (k, v) in [
            ("ixx", i.ixx),
            ("ixy", i.ixy),
            ("ixz", i.ixz),
            ("iyy", i.iyy),
            ("iyz", i.iyz),
            ("izz", i.izz),
        ] {
            if !v.is_finite() {
                return Err(self.err(
                    format!("{what} <inertia {k}>"),
                    format!("must be finite, got {v}"),
                ));
            }
        }
        if i.ixx < 0.0 || i.iyy < 0.0 || i.izz < 0.0 {
            return Err(self.err(format!("{what} <inertia>"), "diagonal entries must be >= 0"));
        }
        for (k, v) in l
            .inertial
            .origin
            .xyz
            .iter()
            .chain(l.inertial.origin.rpy.iter())
            .enumerate()
        {
            if !v.is_finite() {
                return Err(self.err(
                    format!("{what} <inertial><origin>"),
                    format!("entry {k} is not finite"),
                ));
            }
        }
        Ok(())
    }

    /// The knee hangs from the hip's child link, the ankle from the knee's.
    fn check_chain(
        &self,
        hip: &urdf_rs::Joint,
        knee: &urdf_rs::Joint,
        ankle: &urdf_rs::Joint,
    ) -> Result<(), ModelError> {
        if knee.parent.link != hip.child.link {
            return Err(self.err(
                "joint \"knee\"",
                format!(
                    "parent must be the hip's child link \"{}\", found \"{}\"",
                    hip.child.link, knee.parent.link
                ),
            ));
        }
        if ankle.parent.link != knee.child.link {
            return Err(self.err(
                "joint \"ankle\"",
                format!(
                    "parent must be the knee's child link \"{}\", found \"{}\"",
                    knee.child.link, ankle.parent.link
                ),
            ));
        }
        Ok(())
    }

    /// The hip frame (fixed to the root), the common joint axis normal to
    /// the sagittal plane, gravity's direction and the in-plane link
    /// lengths, the knee straight below the hip and the ankle below the
    /// knee at zero angles.
    fn sagittal_frame(
        &self,
        tree: &Tree,
        hip: &urdf_rs::Joint,
        knee: &urdf_rs::Joint,
        ankle: &urdf_rs::Joint,
    ) -> Result<Frame, ModelError> {
        let parent_of = &tree.parent_of;
        // The hip frame in the root frame: only fixed joints above the hip.
        let mut world_hip = iso(&hip.origin);
        let mut l = hip.parent.link.as_str();
        while let Some(j) = parent_of.get(l) {
            if !matches!(j.joint_type, urdf_rs::JointType::Fixed) {
                return Err(self.err(
                    "joint \"hip\"",
                    format!(
                        "must be fixed to the root, but joint \"{}\" above it moves",
                        j.name
                    ),
                ));
            }
            world_hip = iso(&j.origin) * world_hip;
            l = j.parent.link.as_str();
        }
        let axis = self.unit_axis(hip)?;
        let axis_w = world_hip.rotation * axis;
        if axis_w.y.abs() < 1.0 - 1e-6 {
            return Err(self.err(
                "joint \"hip\" <axis>",
                "must be normal to the sagittal plane (along y in the world frame)",
            ));
        }
        // Gravity in the hip frame.
        let down = world_hip.rotation.inverse() * Vector3::new(0.0, 0.0, -1.0);

        let knee_pose = iso(&knee.origin);
        let knee_axis = knee_pose.rotation * self.unit_axis(knee)?;
        if (knee_axis - axis).norm() > 1e-6 {
            return Err(self.err(
                "joint \"knee\" <axis>",
                "must point the same way as the hip axis (same sign convention)",
            ));
        }
        let ankle_pose = iso(&ankle.origin);
        let ankle_axis = knee_pose.rotation * ankle_pose.rotation * self.unit_axis(ankle)?;
        if (ankle_axis - axis).norm() > 1e-6 {
            return Err(self.err(
                "joint \"ankle\" <axis>",
                "must point the same way as the hip axis",
            ));
        }

        // In-plane coordinates: along `down` and along `fwd`, normal to the axis.
        let fwd = axis.cross(&down);
        let plane = |p: &Vector3<f64>| (p.dot(&down), p.dot(&fwd));
        let (l1, off1) = plane(&knee_pose.translation.vector);
        if l1 <= 0.0 || off1.abs() > GEOM_TOL {
            return Err(self.err(
                "joint \"knee\" <origin>",
                "the knee must lie straight below the hip at zero angles (thigh hanging down)",
            ));
        }
        let knee_rot_down = knee_pose.rotation.inverse() * down;
        let (l2, off2) = {
            let p = ankle_pose.translation.vector;
            (
                p.dot(&knee_rot_down),
                p.dot(&(knee_pose.rotation.inverse() * fwd)),
            )
        };
        if l2 <= 0.0 || off2.abs() > GEOM_TOL {
            return Err(self.err(
                "joint \"ankle\" <origin>",
                "the ankle must lie straight below the knee at zero angles",
            ));
        }

        Ok(Frame {
            axis,
            axis_world: axis_w,
            down,
            fwd,
            knee_in_hip: knee_pose.translation.vector,
            l1,
            l2,
        })
    }

    /// Lumps link 1 (the thigh subtree without the knee's subtree) and
    /// link 2 (the knee's subtree, ankle at rest), both in the hip frame,
    /// and names the links of each.
    fn lump_links(
        &self,
        tree: &Tree,
        [hip, knee, ankle]: [&urdf_rs::Joint; 3],
        axis: &Vector3<f64>,
    ) -> Result<(Lump, Lump, LinkGroups), ModelError> {
        let (links, children) = (&tree.links, &tree.children);
        let mut lump1 = Lump::default();
        let mut lump2 = Lump::default();
        let (mut thigh_links, mut shank_links) = (vec![], vec![]);
        let mut stack: Vec<(&str, Isometry3<f64>, bool)> =
            vec![(hip.child.link.as_str(), Isometry3::identity(), false)];
        while let Some((name, pose, in_shank)) = stack.pop() {
            let link = links[name];
            let (lump, group) = if in_shank {
                (&mut lump2, &mut shank_links)
            } else {
                (&mut lump1, &mut thigh_links)
            };
            self.add_body(lump, link, &pose, axis)?;
            group.push(name.to_string());
            for j in children.get(name).into_iter().flatten() {
                let child_in_shank = in_shank || j.name == "knee";
                let allowed = matches!(j.joint_type, urdf_rs::JointType::Fixed)
                    || j.name == "knee"
                    || j.name == "ankle";
                if !allowed {
                    return Err(self.err(
                        format!("joint \"{}\"", j.name),
                        "moving joints below the hip other than knee and ankle are not supported by the two-link model",
                    ));
                }
                stack.push((j.child.link.as_str(), pose * iso(&j.origin), child_in_shank));
            }
        }
        let groups = LinkGroups {
            thigh: thigh_links,
            shank: shank_links,
            children: [
                hip.child.link.clone(),
                knee.child.link.clone(),
                ankle.child.link.clone(),
            ],
        };
        Ok((lump1, lump2, groups))
    }

    /// Every number of a joint is finite: `<origin>`, `<axis>`, `<limit>`
    /// and `<dynamics>` (damping and friction also ≥ 0).
    fn check_joint_numbers(&self, j: &urdf_rs::Joint) -> Result<(), ModelError> {
        let what = |e: &str| format!("joint \"{}\" <{e}>", j.name);
        finite_pose(&j.origin).map_err(|m| self.err(what("origin"), m))?;
        if j.axis.xyz.iter().any(|v| !v.is_finite()) {
            return Err(self.err(what("axis"), "entries must be finite"));
        }
        let lim = &j.limit;
        for (k, v) in [
            ("lower", lim.lower),
            ("upper", lim.upper),
            ("effort", lim.effort),
            ("velocity", lim.velocity),
        ] {
            if !v.is_finite() {
                return Err(self.err(what("limit"), format!("{k} must be finite, got {v}")));
            }
        }
        if let Some(d) = &j.dynamics {
            for (k, v) in [("damping", d.damping), ("friction", d.friction)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(self.err(
                        what("dynamics"),
                        format!("{k} must be a finite number >= 0, got {v}"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every `<visual>` and `<collision>` of a link has a finite `<origin>`
    /// and finite, positive sizes.
    fn check_geometry_numbers(&self, l: &urdf_rs::Link) -> Result<(), ModelError> {
        let shapes = l
            .visual
            .iter()
            .map(|v| ("visual", &v.origin, &v.geometry))
            .chain(
                l.collision
                    .iter()
                    .map(|c| ("collision", &c.origin, &c.geometry)),
            );
        for (i, (kind, origin, geometry)) in shapes.enumerate() {
            let what = |e: &str| format!("link \"{}\" <{kind}> {i} {e}", l.name);
            finite_pose(origin).map_err(|m| self.err(what("<origin>"), m))?;
            let sizes: Vec<f64> = match geometry {
                urdf_rs::Geometry::Box { size } => size.to_vec(),
                urdf_rs::Geometry::Cylinder { radius, length }
                | urdf_rs::Geometry::Capsule { radius, length } => vec![*radius, *length],
                urdf_rs::Geometry::Sphere { radius } => vec![*radius],
                urdf_rs::Geometry::Mesh { scale, .. } => {
                    scale.as_ref().map(|s| s.to_vec()).unwrap_or_default()
                }
            };
            if let Some(v) = sizes.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(self.err(
                    what("<geometry>"),
                    format!("sizes must be finite numbers > 0, got {v}"),
                ));
            }
        }
        Ok(())
    }

    fn driven_joint<'j>(
        &self,
        joints: &HashMap<&str, &'j urdf_rs::Joint>,
        name: &str,
    ) -> Result<&'j urdf_rs::Joint, ModelError> {
        let what = format!("joint \"{name}\"");
        let j = joints.get(name).copied().ok_or_else(|| {
            self.err(
                &what,
                "is missing (the exoskeleton needs driven joints \"hip\" and \"knee\")",
            )
        })?;
        if !matches!(j.joint_type, urdf_rs::JointType::Revolute) {
            return Err(self.err(
                &what,
                format!(
                    "must be revolute, found {}",
                    format!("{:?}", j.joint_type).to_lowercase()
                ),
            ));
        }
        let lim = &j.limit;
        let vals = [lim.lower, lim.upper, lim.effort, lim.velocity];
        if vals.iter().any(|v| !v.is_finite()) || lim.lower >= lim.upper {
            return Err(self.err(format!("{what} <limit>"), "needs finite lower < upper"));
        }
        if lim.effort <= 0.0 || lim.velocity <= 0.0 {
            return Err(self.err(
                format!("{what} <limit>"),
                "effort and velocity must be > 0 for a driven joint",
            ));
        }
        Ok(j)
    }

    fn unit_axis(&self, j: &urdf_rs::Joint) -> Result<Vector3<f64>, ModelError> {
        let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
        let n = a.norm();
        if !n.is_finite() || n < 1e-9 {
            return Err(self.err(
                format!("joint \"{}\" <axis>", j.name),
                "must be a non-zero finite vector",
            ));
        }
        Ok(a / n)
    }

    /// Adds a link's inertial, given the link frame's pose in the hip frame.
    fn add_body(
        &self,
        lump: &mut Lump,
        link: &urdf_rs::Link,
        pose: &Isometry3<f64>,
        axis: &Vector3<f64>,
    ) -> Result<(), ModelError> {
        let m = link.inertial.mass.value;
        if m == 0.0 {
            return Ok(());
        }
        let inertial = pose * iso(&link.inertial.origin);
        let i = &link.inertial.inertia;
        let local = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        let r = inertial.rotation.to_rotation_matrix();
        let about_axis = axis.dot(&(r.matrix() * local * r.matrix().transpose() * axis));
        let com = inertial * Point3::origin();
        lump.mass += m;
        lump.moment += m * com.coords;
        lump.parts.push((m, com, about_axis));
        Ok(())
    }

    /// Lumped (mass, distance of the centre of mass from `joint` along the
    /// link, inertia about the lumped centre of mass).
    fn collapse(
        &self,
        lump: &Lump,
        joint: &Vector3<f64>,
        down: &Vector3<f64>,
        fwd: &Vector3<f64>,
        axis: &Vector3<f64>,
        link_name: &str,
    ) -> Result<(f64, f64, f64), ModelError> {
        let com = lump.moment / lump.mass;
        let rel = com - joint;
        let (d, off) = (rel.dot(down), rel.dot(fwd));
        if off.abs() > GEOM_TOL {
            return Err(self.err(
                format!("link \"{link_name}\" <inertial>"),
                format!("the lumped centre of mass is {off:.4} m off the link axis; the two-link model (eq. 3-5) needs it on the axis"),
            ));
        }
        let mut inertia = 0.0;
        for (m, c, i) in &lump.parts {
            let v = c.coords - com;
            let perp = v - axis * v.dot(axis);
            inertia += i + m * perp.norm_squared();
        }
        Ok((lump.mass, d, inertia))
    }
}
