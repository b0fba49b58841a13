//! A URDF `<origin>`: as an isometry, and checked finite.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion};

/// A URDF `<origin>` (xyz, m; roll-pitch-yaw, rad) as the isometry from the
/// child's frame to the parent's.
pub(crate) fn iso(pose: &urdf_rs::Pose) -> Isometry3<f64> {
    let rot = Rotation3::from_euler_angles(pose.rpy[0], pose.rpy[1], pose.rpy[2]);
    Isometry3::from_parts(
        Translation3::new(pose.xyz[0], pose.xyz[1], pose.xyz[2]),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

/// `Err` naming the first non-finite entry of an `<origin>`.
pub(super) fn finite_pose(pose: &urdf_rs::Pose) -> Result<(), String> {
    let names = ["x", "y", "z", "roll", "pitch", "yaw"];
    for (name, v) in names.iter().zip(pose.xyz.iter().chain(pose.rpy.iter())) {
        if !v.is_finite() {
            return Err(format!("{name} must be finite, got {v}"));
        }
    }
    Ok(())
}
