//! The checks of a parsed scenario that need nothing but the scenario:
//! signs, whole numbers and the plausible range of every number.

use super::{Scenario, ScenarioError, MAX_HOST_WATCHDOG, MAX_RETRIES, MAX_RIG_WATCHDOG};

impl Scenario {
    /// A finite number in [lo, hi], else an error naming the field, the
    /// range and its unit.
    fn within(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), ScenarioError> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(())
        } else {
            Err(self.field_err(
                field,
                format!("must be a finite number in [{lo}, {hi}] {unit}, got {v}"),
            ))
        }
    }

    /// The plausible ranges of numbers that parse and are finite but are
    /// absurd outside them (a 50 m person, 10⁸ retries per period); each
    /// also stands for the field's sign check in [`Scenario::validate`].
    fn check_plausible(&self) -> Result<(), ScenarioError> {
        let within =
            |f: &str, v: f64, lo: f64, hi: f64, unit: &str| self.within(f, v, lo, hi, unit);
        let pair_within = |f: &str, v: [f64; 2], lo: f64, hi: f64, unit: &str| {
            within(&format!("{f}[0]"), v[0], lo, hi, unit)?;
            within(&format!("{f}[1]"), v[1], lo, hi, unit)
        };
        let h = self.time.sample_time;
        within("time.sample_time", h, 1e-4, 0.1, "s")?;
        pair_within("plant.mass_scale", self.plant.mass_scale, 0.01, 10.0, "")?;
        pair_within(
            "plant.inertia_scale",
            self.plant.inertia_scale,
            0.01,
            10.0,
            "",
        )?;
        pair_within(
            "plant.friction.viscous",
            self.plant.friction.viscous,
            0.0,
            100.0,
            "N·m·s/rad",
        )?;
        pair_within(
            "plant.friction.coulomb",
            self.plant.friction.coulomb,
            0.0,
            60.0,
            "N·m",
        )?;
        pair_within("sensors.noise_std", self.sensors.noise_std, 0.0, 0.1, "rad")?;
        if self.sensors.counts_per_rev > 1 << 24 {
            return Err(self.field_err(
                "sensors.counts_per_rev",
                format!(
                    "must be 0 (continuous) or at most 2^24 counts, got {}",
                    self.sensors.counts_per_rev
                ),
            ));
        }
        within(
            "reference.time_scale",
            self.reference.time_scale,
            0.01,
            100.0,
            "",
        )?;
        within("reference.period", self.reference.period, 0.1, 600.0, "s")?;
        if self.reference.cycles > 1000 {
            return Err(self.field_err(
                "reference.cycles",
                format!("must be at most 1000, got {}", self.reference.cycles),
            ));
        }
        pair_within(
            "safety.rest",
            self.safety.rest,
            -std::f64::consts::PI,
            std::f64::consts::PI,
            "rad",
        )?;
        within(
            "safety.rest_tolerance",
            self.safety.rest_tolerance,
            1e-3,
            0.35,
            "rad",
        )?;
        within("safety.soft_start", self.safety.soft_start, 0.0, 60.0, "s")?;
        within("safety.soft_stop", self.safety.soft_stop, 0.0, 60.0, "s")?;
        within(
            "ankle.stiffness",
            self.ankle.stiffness,
            0.0,
            1000.0,
            "N·m/rad",
        )?;
        if let Some(hu) = &self.human {
            within("human.mass_kg", hu.mass_kg, 20.0, 200.0, "kg")?;
            within("human.height_m", hu.height_m, 1.0, 2.2, "m")?;
            within("human.strap_stiffness", hu.strap_stiffness, 1.0, 1e6, "N/m")?;
            within(
                "human.strap_rotational_stiffness",
                hu.strap_rotational_stiffness,
                0.01,
                1e4,
                "N·m/rad",
            )?;
            within("human.strap_damping", hu.strap_damping, 0.0, 1e4, "N·s/m")?;
            within(
                "human.strap_rotational_damping",
                hu.strap_rotational_damping,
                0.0,
                100.0,
                "N·m·s/rad",
            )?;
        }
        within("contact.friction", self.contact.friction, 0.0, 2.0, "")?;
        within(
            "contact.deck_stiffness",
            self.contact.deck_stiffness,
            0.0,
            1e7,
            "N/m",
        )?;
        within(
            "contact.deck_damping",
            self.contact.deck_damping,
            0.0,
            1e5,
            "N·s/m",
        )?;
        within(
            "contact.deck_mass",
            self.contact.deck_mass,
            0.01,
            1000.0,
            "kg",
        )?;
        let rig = &self.rig;
        if rig.retries > MAX_RETRIES {
            return Err(self.field_err(
                "rig.retries",
                format!(
                    "must be at most {MAX_RETRIES} re-sent polls per period, got {}",
                    rig.retries
                ),
            ));
        }
        for (field, n, max_s) in [
            (
                "rig.watchdog_periods",
                rig.watchdog_periods,
                MAX_HOST_WATCHDOG,
            ),
            (
                "rig.rig_watchdog_periods",
                rig.rig_watchdog_periods,
                MAX_RIG_WATCHDOG,
            ),
        ] {
            if n == 0 || n as f64 * h > max_s + 1e-12 {
                return Err(self.field_err(
                    field,
                    format!(
                        "must be at least 1 and at most {max_s} s of periods (at time.sample_time = {h} s: {}), got {n}",
                        (max_s / h + 1e-9).floor()
                    ),
                ));
            }
        }
        if let Some(c) = &rig.current {
            pair_within(
                "rig.current.torque_constant",
                c.torque_constant,
                1e-3,
                10.0,
                "N·m/A",
            )?;
            pair_within("rig.current.gear_ratio", c.gear_ratio, 0.1, 1000.0, "")?;
        }
        Ok(())
    }

    /// Checks values that parse but make no sense.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let positive = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(self.field_err(field, format!("must be a finite number > 0, got {v}")))
            }
        };
        let non_negative = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(self.field_err(field, format!("must be a finite number >= 0, got {v}")))
            }
        };
        let pair =
            |field: &str, v: [f64; 2], check: &dyn Fn(&str, f64) -> Result<(), ScenarioError>| {
                check(&format!("{field}[0]"), v[0])?;
                check(&format!("{field}[1]"), v[1])
            };
        // Fields with a plausible range are checked there, sign included.
        self.check_plausible()?;
        if self.controllers.is_empty() {
            return Err(self.field_err("controllers", "must name at least one controller".into()));
        }
        non_negative("time.settle_window", self.time.settle_window)?;
        if let Some(d) = self.time.duration {
            positive("time.duration", d)?;
        }
        positive("plant.physics_dt", self.plant.physics_dt)?;
        let ratio = self.time.sample_time / self.plant.physics_dt;
        if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-6 {
            return Err(self.field_err(
                "plant.physics_dt",
                format!(
                    "must divide time.sample_time ({}) a whole number of times",
                    self.time.sample_time
                ),
            ));
        }
        non_negative("reference.lead_in", self.reference.lead_in)?;
        non_negative("safety.angle_margin", self.safety.angle_margin)?;
        non_negative("safety.velocity_margin", self.safety.velocity_margin)?;
        if self.reference.cycles == 0 {
            return Err(self.field_err("reference.cycles", "must be at least 1".into()));
        }
        if self.reference.harmonics == 0 {
            return Err(self.field_err("reference.harmonics", "must be at least 1".into()));
        }
        for (f, s) in [
            ("reference.hip_sign", self.reference.hip_sign),
            ("reference.knee_sign", self.reference.knee_sign),
        ] {
            if s != 1.0 && s != -1.0 {
                return Err(self.field_err(f, format!("must be 1 or -1, got {s}")));
            }
        }
        pair(
            "disturbance.interaction.amplitude",
            self.disturbance.interaction.amplitude,
            &|f, v| {
                if v.is_finite() {
                    Ok(())
                } else {
                    Err(self.field_err(f, "must be finite".into()))
                }
            },
        )?;
        non_negative(
            "disturbance.interaction.frequency_hz",
            self.disturbance.interaction.frequency_hz,
        )?;
        if self.plant.solver_iterations == 0 {
            return Err(self.field_err("plant.solver_iterations", "must be at least 1".into()));
        }
        if !self.ankle.rest_angle.is_finite() {
            return Err(self.field_err("ankle.rest_angle", "must be finite".into()));
        }
        if !self.contact.ground_height.is_finite() {
            return Err(self.field_err("contact.ground_height", "must be finite".into()));
        }
        if let Some(st) = &self.initial_state {
            for (f, v) in [
                ("initial_state.theta", st.theta),
                ("initial_state.theta_dot", st.theta_dot),
            ] {
                if !v.iter().all(|x| x.is_finite()) {
                    return Err(self.field_err(f, "must be finite".into()));
                }
            }
        }
        if let Err((field, message)) = self.cohort.check() {
            return Err(self.field_err(&field, message));
        }
        let rig = &self.rig;
        if !(rig.reply_timeout > 0.0 && rig.reply_timeout <= 0.8) {
            return Err(self.field_err(
                "rig.reply_timeout",
                format!(
                    "must be a fraction of the period in (0, 0.8], got {}",
                    rig.reply_timeout
                ),
            ));
        }
        if !(0..=99).contains(&rig.priority) {
            return Err(self.field_err(
                "rig.priority",
                format!(
                    "must be 0 (do not ask) or a SCHED_FIFO priority 1-99, got {}",
                    rig.priority
                ),
            ));
        }
        let l = &self.tsc_ladrc;
        pair("tsc_ladrc.omega_o", l.omega_o, &positive)?;
        pair("tsc_ladrc.omega_c", l.omega_c, &positive)?;
        pair("tsc_ladrc.b", l.b, &positive)?;
        pair("tsc_ladrc.b0", l.b0, &positive)?;
        for (name, g) in [("tsc", self.tsc.pid()), ("pid", self.pid)] {
            pair(&format!("{name}.kp"), g.kp, &non_negative)?;
            pair(&format!("{name}.ki"), g.ki, &non_negative)?;
            pair(&format!("{name}.kd"), g.kd, &non_negative)?;
            pair(
                &format!("{name}.integral_limit"),
                g.integral_limit,
                &non_negative,
            )?;
        }
        Ok(())
    }
}
