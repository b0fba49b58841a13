//! The time series of one run, as the control loop records it; what the
//! metrics, reports and recordings read.

use nalgebra::Vector2;

use crate::model::BodyPose;
use crate::plant::{Command, Measurement};
use crate::reference::RefSample;

/// Time series of one run at the control sample rate.
#[derive(Debug, Clone, Default)]
pub struct Trace {
    /// Sample time h, s.
    pub sample_time: f64,
    /// Sample times on the loop's clock, s: h × (samples run + ticks the
    /// clock dropped before them) + how late the sample's tick woke, from
    /// 0 at the first sample (k·h on a simulated clock).
    pub t: Vec<f64>,
    /// The backend's own timestamp of each sample ([`Measurement::t`]), s:
    /// for logs only (a rig's clock starts when it likes).
    pub t_backend: Vec<f64>,
    /// Reference angles θr `[hip, knee]`, rad.
    pub theta_r: Vec<[f64; 2]>,
    /// Measured angles θ, rad.
    pub theta: Vec<[f64; 2]>,
    /// Errors e = θr − θ, rad.
    pub e: Vec<[f64; 2]>,
    /// Commanded (saturated) torques τ, N·m, held until the next sample.
    pub tau: Vec<[f64; 2]>,
    /// LESO disturbance estimates z3, rad/s² (None for controllers without).
    pub dhat: Vec<Option<[f64; 2]>>,
    /// Measured interaction torque τHR (injected + straps), N·m.
    pub tau_hr: Vec<[f64; 2]>,
    /// Normal force of the ground on the foot, N.
    pub foot_force: Vec<f64>,
    /// Every `pose_every`-th sample's body poses ([`crate::plant::Simulation::body_poses`]),
    /// from sample 0: `poses[j]` is at `t[j * pose_every]`. Empty unless
    /// asked for (`pose_every` of [`crate::runtime::run_loop`]).
    pub poses: Vec<Vec<BodyPose>>,
    /// The decimation of `poses` (0: none taken).
    pub pose_every: usize,
    /// Whether each sample's measurement was new ([`Measurement::fresh`]):
    /// false where a rig's reply was lost and the last one repeated.
    pub fresh: Vec<bool>,
    /// The torque envelope at each sample, 0..1 (soft start and stop).
    pub torque_scale: Vec<f64>,
    /// How late each tick after a sample began, s, past its place on the
    /// clock's grid (under a period: whole periods are dropped ticks; 0 on
    /// a simulated clock); for a sample moved to its read's time
    /// ([`crate::runtime::Clock::before_read`]), how late the read was,
    /// past the tick it moved to.
    pub lateness: Vec<f64>,
    /// Samples whose command the safety monitor's torque-rate limit
    /// clamped (`[safety] torque_rate`).
    pub rate_limited: u64,
    /// The samples of the trajectory itself (not the soft start or stop),
    /// over which the metrics are taken; cut short if the run stopped.
    pub window: std::ops::Range<usize>,
    /// The length of the trajectory window the plan had, samples (what
    /// `window` is when the run completes).
    pub planned_window: usize,
    /// The drive train's electrical energy over the trajectory window,
    /// ∫ V i dt per joint, J; `None` without a drive train (or for a run
    /// that stopped).
    pub electrical_energy: Option<[f64; 2]>,
    /// Measured joint velocities, rad/s (NaN where the backend has none).
    pub theta_dot: Vec<[f64; 2]>,
    /// The patient's torque over the step before each sample, N·m, joint
    /// coordinates (`[patient]`; NaN without one).
    pub tau_patient: Vec<[f64; 2]>,
    /// Its voluntary part over the same step, N·m, joint coordinates
    /// (NaN without a patient).
    pub tau_voluntary: Vec<[f64; 2]>,
    /// The patient's effort level over the same step (the fraction of a
    /// healthy person's torque: `[patient.effort] level`, as slacking has
    /// moved it; NaN without a patient).
    pub effort_level: Vec<f64>,
    /// The controller's observer bandwidth ωo, rad/s, where it adapts
    /// ([`crate::control::Controller::bandwidth`]; NaN otherwise).
    pub omega_o: Vec<[f64; 2]>,
    /// With a patient of muscles: each muscle's activation and force at
    /// each sample; `None` otherwise.
    pub muscles: Option<MuscleTrace>,
    /// The reference's gait cycle, s ([`crate::reference::GaitReference::cycle`]);
    /// `None` for a reference without one.
    pub cycle: Option<f64>,
}

/// The muscles' time series of a run (`muscles-<controller>.csv`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MuscleTrace {
    /// The muscles' names, in the set's order.
    pub names: Vec<String>,
    /// Activation at each sample, [0, 1]: row k is
    /// `activation[k * names.len()..][..names.len()]`.
    pub activation: Vec<f32>,
    /// Tension along the tendon at each sample, N, laid out as
    /// `activation`.
    pub force: Vec<f32>,
}

impl Trace {
    /// An empty trace with room for `n` samples at period `h`, body poses
    /// every `pose_every`-th sample, metrics over `window`.
    pub fn with_capacity(
        h: f64,
        n: usize,
        pose_every: usize,
        window: std::ops::Range<usize>,
    ) -> Self {
        Self {
            sample_time: h,
            t: Vec::with_capacity(n),
            t_backend: Vec::with_capacity(n),
            theta_r: Vec::with_capacity(n),
            theta: Vec::with_capacity(n),
            e: Vec::with_capacity(n),
            tau: Vec::with_capacity(n),
            dhat: Vec::with_capacity(n),
            tau_hr: Vec::with_capacity(n),
            foot_force: Vec::with_capacity(n),
            poses: Vec::new(),
            pose_every,
            fresh: Vec::with_capacity(n),
            torque_scale: Vec::with_capacity(n),
            lateness: Vec::with_capacity(n),
            planned_window: window.len(),
            rate_limited: 0,
            window,
            electrical_energy: None,
            theta_dot: Vec::with_capacity(n),
            tau_patient: Vec::with_capacity(n),
            tau_voluntary: Vec::with_capacity(n),
            effort_level: Vec::with_capacity(n),
            omega_o: Vec::with_capacity(n),
            muscles: None,
            cycle: None,
        }
    }

    /// The gait cycle in samples ([`Trace::cycle`] over the sample time);
    /// `None` without a cycle.
    pub fn cycle_samples(&self) -> Option<usize> {
        self.cycle
            .map(|c| (c / self.sample_time).round() as usize)
            .filter(|n| *n > 0)
    }

    /// Records the newest sample's muscles (after [`Trace::push`]), named
    /// by `names`; the first call sizes the series for the trace's
    /// capacity.
    pub fn push_muscles(&mut self, names: &[String], readings: &[crate::plant::MuscleReading]) {
        let room = self.t.capacity() * names.len();
        let m = self.muscles.get_or_insert_with(|| MuscleTrace {
            names: names.to_vec(),
            activation: Vec::with_capacity(room),
            force: Vec::with_capacity(room),
        });
        for r in readings {
            m.activation.push(r.activation as f32);
            m.force.push(r.force as f32);
        }
    }

    /// Records one sample at loop time `t`: the reference, the
    /// measurement, the command written, the disturbance estimate and the
    /// torque envelope.
    pub fn push(
        &mut self,
        t: f64,
        r: &RefSample,
        m: &Measurement,
        command: &Command,
        dhat: Option<Vector2<f64>>,
        envelope: f64,
    ) {
        self.t.push(t);
        self.t_backend.push(m.t);
        self.theta_r.push(r.theta.into());
        self.theta.push(m.theta.into());
        self.e.push((r.theta - m.theta).into());
        self.tau.push(command.applied().into());
        self.dhat.push(dhat.map(Into::into));
        self.tau_hr.push(m.tau_hr.into());
        self.foot_force.push(m.foot_normal_force);
        self.fresh.push(m.fresh);
        self.torque_scale.push(envelope);
        self.theta_dot
            .push(m.theta_dot.map_or([f64::NAN; 2], Into::into));
    }

    /// Records the newest sample's patient torques (their total, the
    /// voluntary part and the effort level) and observer bandwidth (after
    /// [`Trace::push`]; NaN where there is none).
    pub fn push_extra(
        &mut self,
        patient: Option<crate::plant::PatientTorque>,
        omega_o: Option<Vector2<f64>>,
    ) {
        self.tau_patient
            .push(patient.map_or([f64::NAN; 2], |p| p.total().into()));
        self.tau_voluntary
            .push(patient.map_or([f64::NAN; 2], |p| p.voluntary.into()));
        self.effort_level
            .push(patient.map_or(f64::NAN, |p| p.effort_level));
        self.omega_o.push(omega_o.map_or([f64::NAN; 2], Into::into));
    }
}

/// The columns of a run's CSV (`run-<controller>.csv`).
pub const RUN_COLUMNS: [&str; 22] = [
    "t",
    "theta_r_hip",
    "theta_r_knee",
    "theta_hip",
    "theta_knee",
    "e_hip",
    "e_knee",
    "tau_hip",
    "tau_knee",
    "dhat_hip",
    "dhat_knee",
    "tau_hr_hip",
    "tau_hr_knee",
    "foot_fz",
    "torque_scale",
    "t_backend",
    "tau_patient_hip",
    "tau_patient_knee",
    "omega_o_hip",
    "omega_o_knee",
    "fresh",
    "stop",
];

/// One row of a run's CSV, copied out of its trace ([`RUN_COLUMNS`]): what
/// the deploy log streams to its writer thread (plain numbers, no
/// allocation) and what `summary::csv` writes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CsvRow {
    /// t, θr, θ, e, τ, d̂, τHR (hip, knee where two), Fz, the torque
    /// envelope, t_backend, τ_patient and ωo, in [`RUN_COLUMNS`] order.
    pub values: [f64; 20],
    /// A fresh sample.
    pub fresh: bool,
    /// The sample the run stopped at.
    pub stopped: bool,
}

impl CsvRow {
    /// Sample `k` of `tr`; `stopped` when the run stopped there.
    pub fn of(tr: &Trace, k: usize, stopped: bool) -> Self {
        let d = tr.dhat[k].unwrap_or([f64::NAN, f64::NAN]);
        Self {
            values: [
                tr.t[k],
                tr.theta_r[k][0],
                tr.theta_r[k][1],
                tr.theta[k][0],
                tr.theta[k][1],
                tr.e[k][0],
                tr.e[k][1],
                tr.tau[k][0],
                tr.tau[k][1],
                d[0],
                d[1],
                tr.tau_hr[k][0],
                tr.tau_hr[k][1],
                tr.foot_force[k],
                tr.torque_scale[k],
                tr.t_backend.get(k).copied().unwrap_or(f64::NAN),
                pair(&tr.tau_patient, k)[0],
                pair(&tr.tau_patient, k)[1],
                pair(&tr.omega_o, k)[0],
                pair(&tr.omega_o, k)[1],
            ],
            fresh: tr.fresh.get(k).copied().unwrap_or(true),
            stopped,
        }
    }

    /// Its cells as the CSV has them.
    pub fn cells(&self) -> [String; 22] {
        let v = &self.values;
        [
            format!("{:.4}", v[0]),
            format!("{:.8}", v[1]),
            format!("{:.8}", v[2]),
            format!("{:.8}", v[3]),
            format!("{:.8}", v[4]),
            format!("{:.8e}", v[5]),
            format!("{:.8e}", v[6]),
            format!("{:.6}", v[7]),
            format!("{:.6}", v[8]),
            format!("{:.6}", v[9]),
            format!("{:.6}", v[10]),
            format!("{:.6}", v[11]),
            format!("{:.6}", v[12]),
            format!("{:.4}", v[13]),
            format!("{:.4}", v[14]),
            format!("{:.6}", v[15]),
            format!("{:.6}", v[16]),
            format!("{:.6}", v[17]),
            format!("{:.4}", v[18]),
            format!("{:.4}", v[19]),
            u8::from(self.fresh).to_string(),
            u8::from(self.stopped).to_string(),
        ]
    }
}

/// Sample `k` of a pair series, NaN where it has none.
fn pair(series: &[[f64; 2]], k: usize) -> [f64; 2] {
    series.get(k).copied().unwrap_or([f64::NAN; 2])
}
