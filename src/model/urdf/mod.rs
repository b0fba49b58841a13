//! Deriving the two-link parameters from the exoskeleton URDF (urdf-rs).
//!
//! The URDF must hold a single tree with the joints `hip` and `knee`
//! (revolute, driven) and `ankle` (revolute, passive). Everything rigidly
//! attached below `hip` and above `knee` is lumped into link 1 (the thigh);
//! everything below `knee`, the foot included with the ankle at rest, is
//! lumped into link 2 (the shank) with the parallel-axis theorem.
//!
//! Here the model and where it comes from; the derivation is `derive.rs`
//! (the tree, the chain, the sagittal frame, the lumping), the checks of
//! every number in the file `numbers.rs`, a URDF pose `pose.rs`, and why a
//! URDF is refused `error.rs`.

mod derive;
mod error;
mod numbers;
mod pose;

use std::path::Path;

use nalgebra::Isometry3;

use super::{JointLimits, TwoLinkParams};
use derive::Deriver;
pub use derive::LinkGroups;
use error::one_line;
pub use error::ModelError;
pub(crate) use pose::iso;

/// The shipped exoskeleton URDF, embedded so the binary works on its own.
pub const EMBEDDED_URDF: &str = include_str!("../../../urdf/exo.urdf");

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
