//! Forward kinematics of the URDF tree: the world pose of every link for
//! given joint angles (for recordings and the analytic plant's 3D pose).
//!
//! Frames as in the URDF: x forward, y left, z up; a link's frame is its
//! parent joint's frame. Revolute and continuous joints rotate about their
//! `<axis>`, prismatic joints slide along it, every other type is fixed.

use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};

use super::urdf::iso;

/// One joint of the chain, in the order parents come before children.
#[derive(Debug, Clone)]
struct ChainJoint {
    name: String,
    child: String,
    /// Index of the parent link in `LinkChain::links`.
    parent: usize,
    /// `<origin>`: child frame in the parent frame at zero angle.
    origin: Isometry3<f64>,
    axis: Unit<Vector3<f64>>,
    kind: Motion,
}

impl ChainJoint {
    /// The child's displacement from `origin` at joint position `q` (rad
    /// or m).
    fn motion(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            Motion::Rotate => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            Motion::Slide => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
            Motion::Fixed => Isometry3::identity(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Rotate,
    Slide,
    Fixed,
}

/// The URDF's links in tree order with the joints between them.
#[derive(Debug, Clone)]
pub struct LinkChain {
    /// Link names; `links[0]` is the root.
    links: Vec<String>,
    /// `joints[k]` has `links[k + 1]` as its child.
    joints: Vec<ChainJoint>,
}

/// The world pose of one body.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyPose {
    /// Entity-style name: `exo/<urdf link>`, `human/<segment>` or `ground`.
    pub name: String,
    /// The body frame in the world frame (m, unit quaternion).
    pub pose: Isometry3<f64>,
}

impl LinkChain {
    /// The chain of `robot`, rooted at the link that is no joint's child.
    /// Links not reachable from the root (a malformed tree) are left out;
    /// [`crate::model::ExoModel`] rejects such files before this is built.
    pub fn from_robot(robot: &urdf_rs::Robot) -> Self {
        let is_child = |l: &str| robot.joints.iter().any(|j| j.child.link == l);
        let root = robot
            .links
            .iter()
            .find(|l| !is_child(&l.name))
            .map(|l| l.name.clone())
            .unwrap_or_default();
        let mut links = vec![root];
        let mut joints = Vec::new();
        let mut k = 0;
        while k < links.len() {
            let parent = links[k].clone();
            for j in robot.joints.iter().filter(|j| j.parent.link == parent) {
                let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                let kind = match j.joint_type {
                    urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => Motion::Rotate,
                    urdf_rs::JointType::Prismatic => Motion::Slide,
                    _ => Motion::Fixed,
                };
                joints.push(ChainJoint {
                    name: j.name.clone(),
                    child: j.child.link.clone(),
                    parent: k,
                    origin: iso(&j.origin),
                    axis: Unit::try_new(axis, 1e-9).unwrap_or(Vector3::y_axis()),
                    kind,
                });
                links.push(j.child.link.clone());
            }
            k += 1;
        }
        Self { links, joints }
    }

    /// World poses of every link, root first (the root at the world
    /// origin), with each moving joint at `angle(joint name)` (rad or m).
    pub fn poses(&self, angle: impl Fn(&str) -> f64) -> Vec<Isometry3<f64>> {
        let mut out = Vec::with_capacity(self.links.len());
        out.push(Isometry3::identity());
        for j in &self.joints {
            let motion = j.motion(angle(&j.name));
            out.push(out[j.parent] * j.origin * motion);
        }
        debug_assert!(self
            .joints
            .iter()
            .zip(&self.links[1..])
            .all(|(j, l)| j.child == *l));
        out
    }

    /// The world pose of link `link` (its index in [`Self::poses`]) alone,
    /// the same product as there, allocating nothing (a controlled stop's
    /// deck clearance runs it on the control thread).
    pub fn pose_of(&self, link: usize, angle: &impl Fn(&str) -> f64) -> Isometry3<f64> {
        match link.checked_sub(1).and_then(|k| self.joints.get(k)) {
            None => Isometry3::identity(),
            Some(j) => self.pose_of(j.parent, angle) * j.origin * j.motion(angle(&j.name)),
        }
    }

    /// The tree as paths: for every link, root first, its path from the
    /// root (`frame/thigh/shank`), the pose of its frame in its parent's at
    /// the joint angles `angle(joint name)` (rad or m; the root's is the
    /// identity), and whether that pose moves with a joint.
    pub fn relative_poses(
        &self,
        angle: impl Fn(&str) -> f64,
    ) -> Vec<(String, Isometry3<f64>, bool)> {
        let mut out = vec![(self.links[0].clone(), Isometry3::identity(), false)];
        for j in &self.joints {
            let motion = j.motion(angle(&j.name));
            let path = format!("{}/{}", out[j.parent].0, j.child);
            out.push((path, j.origin * motion, j.kind != Motion::Fixed));
        }
        out
    }

    /// The position of `link` in [`Self::poses`], if the chain has it.
    pub fn link_index(&self, link: &str) -> Option<usize> {
        self.links.iter().position(|l| l == link)
    }

    /// [`Self::poses`] as named [`BodyPose`]s (`exo/<link>`).
    pub fn body_poses(&self, angle: impl Fn(&str) -> f64) -> Vec<BodyPose> {
        self.links
            .iter()
            .zip(self.poses(angle))
            .map(|(l, pose)| BodyPose {
                name: format!("exo/{l}"),
                pose,
            })
            .collect()
    }
}
