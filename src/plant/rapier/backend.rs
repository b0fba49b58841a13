//! The rapier plant as a backend: the [`Actuator`] the loop reads and
//! commands, and the [`Simulation`] it advances and draws.

use ::nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector2};
use rapier3d::prelude::*;

use super::RapierPlant;
use crate::model::BodyPose;
use crate::plant::{
    Actuator, ActuatorError, BodyShape, Command, CommandInterface, Interfaces, Measurement,
    Simulation,
};

impl Actuator for RapierPlant {
    fn name(&self) -> &'static str {
        "rapier"
    }

    fn interfaces(&self) -> Interfaces {
        Interfaces {
            velocity: true,
            interaction_torque: true,
            foot_force: true,
            command: CommandInterface::Torque,
            damping: true,
        }
    }

    fn activate(&mut self) -> Result<(), ActuatorError> {
        self.drives.activate();
        Ok(())
    }

    fn deactivate(&mut self) -> Result<(), ActuatorError> {
        self.drives.deactivate();
        Ok(())
    }

    fn read(&mut self) -> Result<Measurement, ActuatorError> {
        let (q, qd) = self.state();
        Ok(Measurement {
            t: self.t,
            theta: self.sensor.measure(&q),
            theta_dot: Some(qd),
            // τHR enters subtracted (eq. 2); the straps' generalized force
            // adds to τ, so it reads as −Q in τHR's sign.
            // The patient's torque reads on the straps as −τ_P too.
            tau_hr: self.disturbances.interaction_at(self.t)
                - self.strap_torque
                - self
                    .patient
                    .as_ref()
                    .map_or_else(Vector2::zeros, |p| p.last().total()),
            foot_normal_force: self.foot_force,
            status: self.drives.status(),
            fresh: true,
        })
    }

    fn write(&mut self, command: &Command) -> Result<(), ActuatorError> {
        self.drives.write(command, &self.limits.effort);
        Ok(())
    }
}

impl Simulation for RapierPlant {
    fn end_exercise(&mut self, fade: crate::plant::Fade) {
        self.disturbances.fade = fade;
    }

    fn electrical_energy(&self) -> Option<[f64; 2]> {
        self.drive_train.energy()
    }

    fn patient_torque(&self) -> Option<crate::plant::PatientTorque> {
        self.patient.as_ref().map(crate::plant::PatientLimb::last)
    }

    fn muscles(&self) -> Option<&crate::plant::MuscleLimb> {
        self.patient
            .as_ref()
            .and_then(crate::plant::PatientLimb::muscles)
    }

    fn advance(&mut self, period: f64) -> Result<(), ActuatorError> {
        self.owed += period;
        let n = (self.owed / self.dt).round().max(0.0);
        self.owed -= n * self.dt;
        let n = n as u64;
        for _ in 0..n {
            self.step();
            self.check()?;
        }
        Ok(())
    }

    fn body_poses(&self) -> Vec<BodyPose> {
        let pose = |h: RigidBodyHandle| self.world.bodies.get(h).map(|b| f64_pose(b.position()));
        let mut out = Vec::with_capacity(self.link_bodies.len() + 4);
        for (name, h) in &self.link_bodies {
            out.extend(pose(*h).map(|pose| BodyPose {
                name: format!("exo/{name}"),
                pose,
            }));
        }
        for (name, exo, com) in &self.rigid_segments {
            out.extend(pose(*exo).map(|p| BodyPose {
                name: format!("human/{name}"),
                pose: p * Translation3::new(com.x as f64, com.y as f64, com.z as f64),
            }));
        }
        for s in &self.straps {
            out.extend(pose(s.human).map(|pose| BodyPose {
                name: format!("human/{}", s.name),
                pose,
            }));
        }
        out.extend(self.ground_body.and_then(pose).map(|pose| BodyPose {
            name: "ground".into(),
            pose,
        }));
        out
    }

    fn body_shapes(&self) -> Vec<BodyShape> {
        self.shapes.clone()
    }
}

/// A rapier (f32) pose as an f64 isometry.
fn f64_pose(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::new_normalize(Quaternion::new(
            r.w as f64, r.x as f64, r.y as f64, r.z as f64,
        )),
    )
}
