//! The derivation: the URDF's tree, its three named joints, the chain
//! hip -> knee -> ankle, the sagittal frame, and the links lumped into the
//! thigh and the shank (the numbers are checked first, `numbers.rs`).

use std::collections::{HashMap, HashSet};

use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

use super::error::ModelError;
use super::pose::iso;
use crate::model::{JointLimits, TwoLinkParams, GRAVITY};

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
pub(super) struct Derived {
    pub(super) params: TwoLinkParams,
    pub(super) limits: JointLimits,
    pub(super) groups: LinkGroups,
    pub(super) axis_world: Vector3<f64>,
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

/// Derives the two-link model from one URDF, naming `source_name` in
/// every error.
pub(super) struct Deriver<'a> {
    pub(super) robot: &'a urdf_rs::Robot,
    pub(super) source_name: &'a str,
}

const GEOM_TOL: f64 = 1e-4;

impl Deriver<'_> {
    pub(super) fn err(&self, what: impl Into<String>, message: impl Into<String>) -> ModelError {
        ModelError::Invalid {
            source_name: self.source_name.to_string(),
            what: what.into(),
            message: message.into(),
        }
    }

    /// The two-link model of the URDF, in the order a reader checks one:
    /// the tree, the three named joints, the numbers, the chain, the
    /// sagittal frame, then the lumped links.
    pub(super) fn derive(&self) -> Result<Derived, ModelError> {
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
