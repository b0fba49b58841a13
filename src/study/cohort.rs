//! `testbed study experiment`: the paper's human experiment (six subjects,
//! five trials each, TSC-LADRC against TSC with Table 1's gains) as a
//! virtual cohort on the rapier plant, with paired t-tests.

use crate::scenario::{CohortSpec, HumanSpec, PatientSpec};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::Serialize;

use super::pair::{PairSource, Registered};
use super::stats::{mean_se, paired_t, MeanSe, PairedT};
use crate::error::Error;
use crate::model::ExoModel;
use crate::scenario::ControllerName;
use crate::scenario::Scenario;
use crate::setup::{check_run, run_controller};

/// The experiment study's scenario, `scenarios/study-experiment.toml`,
/// embedded.
pub const EMBEDDED: &str = include_str!("../../scenarios/study-experiment.toml");

/// [`EMBEDDED`], parsed.
pub fn embedded_scenario() -> Result<Scenario, crate::scenario::ScenarioError> {
    Scenario::from_toml(
        EMBEDDED,
        "embedded:scenarios/study-experiment.toml",
        None,
        "study-experiment",
    )
}

/// One subject-trial: what was drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Trial {
    /// Subject, from 1.
    pub subject: usize,
    /// Trial of that subject, from 1.
    pub trial: usize,
    /// Body mass, kg.
    pub mass_kg: f64,
    /// Height, m.
    pub height_m: f64,
    /// Encoder noise σ, rad.
    pub noise_std: f64,
    /// Viscous friction, N·m·s/rad.
    pub viscous_friction: f64,
    /// Strap stiffness factor.
    pub strap_stiffness_scale: f64,
    /// The trial's sensor seed.
    pub seed: u64,
    /// The subject's factor on a `[patient]`'s tone.
    pub tone_scale: f64,
    /// The subject's shift of a muscle patient's reflex threshold, optimal
    /// lengths.
    pub threshold_shift: f64,
    /// The trial's standard normal draw for a `[patient]`'s effort: its
    /// level is `level + variability × effort_z`.
    pub effort_z: f64,
}

/// Draws `subjects` × `trials` from `spec` (seeded: the same spec gives the
/// same cohort).
pub fn draw(spec: &CohortSpec, subjects: usize, trials: usize) -> Vec<Trial> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let normal = |[m, s]: [f64; 2], rng: &mut ChaCha8Rng| {
        let x: f64 = Normal::new(m, s.max(0.0)).map_or(m, |n| n.sample(rng));
        x.clamp(m - 3.0 * s, m + 3.0 * s)
    };
    let uniform = |[a, b]: [f64; 2], rng: &mut ChaCha8Rng| {
        if b > a {
            rng.random_range(a..b)
        } else {
            a
        }
    };
    // The patient's draws from a stream of their own: the cohort's other
    // draws are those of a cohort without patients.
    let mut patient_rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x7a71_e475);
    // The muscles' threshold from one more, so the tone and effort draws
    // are those of a cohort before it.
    let mut threshold_rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x1a3b_da5e);
    let mut out = Vec::with_capacity(subjects * trials);
    for s in 1..=subjects {
        let mass_kg = normal(spec.mass_kg, &mut rng);
        let height_m = normal(spec.height_m, &mut rng);
        let tone_scale = uniform(spec.tone_scale, &mut patient_rng);
        let threshold_shift = uniform(spec.threshold_shift, &mut threshold_rng);
        for t in 1..=trials {
            let effort_z = normal([0.0, 1.0], &mut patient_rng);
            out.push(Trial {
                subject: s,
                trial: t,
                mass_kg,
                height_m,
                noise_std: uniform(spec.noise_std, &mut rng),
                viscous_friction: uniform(spec.viscous_friction, &mut rng),
                strap_stiffness_scale: uniform(spec.strap_stiffness_scale, &mut rng),
                // 63 bits, as a TOML integer holds.
                seed: rng.random::<u64>() >> 1,
                tone_scale,
                threshold_shift,
                effort_z,
            });
        }
    }
    out
}

/// The paper's pair: TSC-LADRC against TSC, the study's default.
pub const PAPER_PAIR: [ControllerName; 2] = [ControllerName::TSC_LADRC, ControllerName::TSC];

/// [`PAPER_PAIR`] as the registry builds it: the report's and the
/// sensitivity study's pair.
pub const PAPER_SOURCE: Registered = Registered(PAPER_PAIR);

/// One trial's outcome for both controllers of the pair.
#[derive(Debug, Clone, Serialize)]
pub struct TrialResult {
    /// What was drawn.
    pub trial: Trial,
    /// RMSE `[hip, knee]` and E for the pair's first controller (the one
    /// the claims are about: TSC-LADRC in the paper's pair).
    pub a: Outcome,
    /// The same for the second (the baseline: TSC in the paper's pair).
    pub b: Outcome,
}

/// RMSE and effort of one run.
#[derive(Debug, Clone, Serialize)]
pub struct Outcome {
    /// RMSE hip, rad (`None` when the run stopped).
    pub rmse_hip: Option<f64>,
    /// RMSE knee, rad (`None` when the run stopped).
    pub rmse_knee: Option<f64>,
    /// E, N·m·s (`None` when the run stopped).
    pub energy: Option<f64>,
    /// Whether the run went through without a stop.
    pub complete: bool,
    /// Why it stopped, one line, e.g. `safety stop at t = 4.990 s: knee
    /// speed …` (empty when complete).
    pub stop: String,
}

impl Outcome {
    /// The outcome of `run`.
    pub fn of(run: &crate::runtime::RunResult) -> Self {
        Self {
            rmse_hip: run.metrics.map(|m| m.joints[0].rmse),
            rmse_knee: run.metrics.map(|m| m.joints[1].rmse),
            energy: run.metrics.map(|m| m.energy),
            complete: run.stop.is_none(),
            stop: run.stop.as_ref().map_or(String::new(), |s| s.to_string()),
        }
    }
}

/// The scenario of one trial: the base with the subject, noise, friction
/// and straps drawn.
pub fn trial_scenario(base: &Scenario, t: &Trial) -> Scenario {
    let mut sc = base.clone();
    let mut human = sc.human.unwrap_or_default();
    human.mass_kg = t.mass_kg;
    human.height_m = t.height_m;
    human.strap_stiffness *= t.strap_stiffness_scale;
    human.strap_rotational_stiffness *= t.strap_stiffness_scale;
    sc.human = Some(human);
    sc.sensors.noise_std = [t.noise_std; 2];
    sc.sensors.seed = t.seed;
    sc.plant.friction.viscous = [t.viscous_friction; 2];
    if let Some(p) = sc.patient.take() {
        sc.patient = Some(trial_patient(&p, &human, t).0);
    }
    sc
}

/// `patient` and the body `human` as trial `t` has them: the subject's
/// mass and height, the tone scaled by its `tone_scale` (the muscles'
/// reflex gain too, and their threshold shifted), the effort level drawn
/// (but a level of 0, a person asked to stay passive, which stays 0).
pub fn trial_patient(
    patient: &PatientSpec,
    human: &HumanSpec,
    t: &Trial,
) -> (PatientSpec, HumanSpec) {
    let mut p = patient.clone();
    for tone in [&mut p.hip, &mut p.knee] {
        tone.stiffness *= t.tone_scale;
        tone.damping *= t.tone_scale;
        tone.flexor.gain *= t.tone_scale;
        tone.extensor.gain *= t.tone_scale;
    }
    p.muscles.reflex_gain *= t.tone_scale;
    p.muscles.threshold = (p.muscles.threshold + t.threshold_shift).clamp(0.2, 3.0);
    let e = &mut p.effort;
    if e.level != 0.0 {
        e.level = (e.level + e.variability * t.effort_z).clamp(-1.0, 1.0);
    }
    let mut h = *human;
    h.mass_kg = t.mass_kg;
    h.height_m = t.height_m;
    (p, h)
}

/// A cohort as drawn ([`draw`]): its size, which [`summarize`] counts
/// over, and its trials.
#[derive(Debug, Clone, Copy)]
pub struct DrawnCohort<'a> {
    /// The subjects drawn.
    pub subjects: usize,
    /// The trials of each subject.
    pub trials_per_subject: usize,
    /// Every trial, subject by subject.
    pub trials: &'a [Trial],
}

/// Runs every trial (both controllers of `pair`, identical plants) on
/// `jobs` threads.
pub fn run_trials(
    base: &Scenario,
    model: &ExoModel,
    trials: &[Trial],
    pair: &[ControllerName; 2],
    jobs: usize,
) -> Result<Vec<TrialResult>, Error> {
    let never = crate::runtime::OperatorStop::new();
    let pair = Registered(pair.clone());
    Ok(run_trials_until(base, model, trials, &pair, jobs, &never)?.0)
}

/// [`run_trials`] with the pair's controllers from `pair` (the registry's,
/// [`Registered`], or another source's), until the operator stops it: once
/// `operator` has a request no further trial begins (those running
/// finish). On `jobs` threads, one if the source's controllers cannot run
/// at once. The trials that finished, in
/// order, and those that never ran.
pub fn run_trials_until(
    base: &Scenario,
    model: &ExoModel,
    trials: &[Trial],
    pair: &dyn PairSource,
    jobs: usize,
    operator: &crate::runtime::OperatorStop,
) -> Result<(Vec<TrialResult>, Vec<Trial>), Error> {
    let pool = super::pool(if pair.parallel() { jobs } else { 1 })?;
    let (_, reference) = base.load_reference(None)?;
    let names = pair.names();
    let progress =
        super::progress::Progress::new("study", "subject-trials", trials.len(), names.len());
    let out: Vec<Result<Result<TrialResult, Trial>, Error>> = pool.install(|| {
        trials
            .par_iter()
            .map(|t| {
                if operator.request().is_some() {
                    return Ok(Err(*t));
                }
                let sc = trial_scenario(base, t);
                let plan = check_run(&sc, model, &reference)?;
                // The runs under way finish (the operator's stop keeps the
                // next trial from beginning, and is not theirs to obey).
                let never = crate::runtime::OperatorStop::new();
                let mut runs = Vec::with_capacity(2);
                for (side, name) in names.iter().enumerate() {
                    let mut ctrl = pair.build(side, &sc, model)?;
                    runs.push(run_controller(
                        &sc,
                        model,
                        &reference,
                        &plan,
                        (name.clone(), ctrl.as_mut()),
                        0,
                        &never,
                    )?);
                }
                progress.finished(|| format!("subject {}, trial {}", t.subject, t.trial));
                Ok(Ok(TrialResult {
                    trial: *t,
                    a: Outcome::of(&runs[0]),
                    b: Outcome::of(&runs[1]),
                }))
            })
            .collect()
    });
    super::finished_and_not_run(out)
}

/// One metric of the experiment: how it is read from a run, the paper's
/// figures (Figs. 6-7, mean ± SE) and its claim.
pub struct ExperimentMetric {
    /// As in the table and `experiment.json`.
    pub name: &'static str,
    /// Its value in one run (`None` for a run that stopped).
    pub of: fn(&Outcome) -> Option<f64>,
    /// The paper's TSC-LADRC mean ± SE (NaN: not given).
    pub paper_tsc_ladrc: [f64; 2],
    /// The paper's TSC mean ± SE.
    pub paper_tsc: [f64; 2],
    /// The paper's claim about it.
    pub claim: &'static str,
}

/// The experiment's metrics, in table order.
pub const METRICS: [ExperimentMetric; 3] = [
    ExperimentMetric {
        name: "RMSE hip (rad)",
        of: |o| o.rmse_hip,
        paper_tsc_ladrc: [0.0086, 0.0007],
        paper_tsc: [0.0173, 0.0017],
        claim: "TSC-LADRC lowers the hip RMSE (significant)",
    },
    ExperimentMetric {
        name: "RMSE knee (rad)",
        of: |o| o.rmse_knee,
        paper_tsc_ladrc: [0.0179, 0.0005],
        paper_tsc: [0.0286, 0.0035],
        claim: "TSC-LADRC lowers the knee RMSE (significant)",
    },
    ExperimentMetric {
        name: "E (N·m·s)",
        of: |o| o.energy,
        paper_tsc_ladrc: [1414.62, f64::NAN],
        paper_tsc: [2081.00, f64::NAN],
        claim: "TSC-LADRC uses less energy E (significant)",
    },
];

/// One metric of the study: both controllers of the pair (a, then b), the
/// reduction, the test, the paper, and whether its claim holds here.
#[derive(Debug, Clone, Serialize)]
pub struct MetricRow {
    /// `RMSE hip (rad)`, …
    pub metric: &'static str,
    /// The paper's claim about it ([`ExperimentMetric::claim`]).
    #[serde(skip)]
    pub claim: &'static str,
    /// The pair's first controller (TSC-LADRC in the paper's), mean ± SE
    /// over all subject-trials.
    pub a: MeanSe,
    /// The second (TSC in the paper's).
    pub b: MeanSe,
    /// (b − a) / b, %.
    pub reduction_percent: f64,
    /// The primary test: paired t-test a − b over the subjects'
    /// means (each subject's mean over its complete pairs; n = subjects
    /// with at least one): the trials of one subject are not independent.
    pub test: Option<PairedT>,
    /// Subjects with at least one complete pair (the primary test's n).
    pub subjects: usize,
    /// The trial-level paired t-test over the subject-trial pairs, kept
    /// for comparison only: it takes a subject's trials as independent,
    /// which they are not (df too large, p too small).
    pub trial_level_test: Option<PairedT>,
    /// The paper's TSC-LADRC mean (whatever the pair: the paper compared
    /// TSC-LADRC with TSC).
    pub paper_tsc_ladrc: f64,
    /// The paper's TSC mean.
    pub paper_tsc: f64,
    /// The paper's reduction, %.
    pub paper_reduction_percent: f64,
    /// Subject-trials in which both runs completed: the statistics cover
    /// these pairs only.
    pub pairs: usize,
    /// The claim (a lower than b, significantly: the paper's for its
    /// pair) holds here: at least half the pairs complete (and 2), a's
    /// mean lower and p < 0.05.
    pub holds: bool,
}

/// The study's summary, as `experiment.json`.
#[derive(Debug, Clone, Serialize)]
pub struct StudySummary {
    /// Subjects.
    pub subjects: usize,
    /// Trials per subject.
    pub trials: usize,
    /// The pair compared: a, then b.
    pub controllers: [ControllerName; 2],
    /// The cohort spec used.
    pub cohort: CohortSpec,
    /// Subject-trials with a run that stopped early (either controller).
    pub stopped_runs: usize,
    /// Of those, the stops of a and of b.
    pub stopped: [usize; 2],
    /// One row per metric.
    pub metrics: Vec<MetricRow>,
}

/// The statistics of `results`.
pub fn summarize(
    spec: &CohortSpec,
    subjects: usize,
    trials: usize,
    pair: &[ControllerName; 2],
    results: &[TrialResult],
) -> StudySummary {
    // Only pairs in which both runs went the whole way: a stopped run's
    // RMSE and E cover a shorter run and compare with nothing.
    let complete: Vec<&TrialResult> = results
        .iter()
        .filter(|r| r.a.complete && r.b.complete)
        .collect();
    let pairs = complete.len();
    let pick = |f: fn(&Outcome) -> Option<f64>, ladrc: bool| -> Vec<f64> {
        complete
            .iter()
            .filter_map(|r| f(if ladrc { &r.a } else { &r.b }))
            .collect()
    };
    let subject_means = |f: fn(&Outcome) -> Option<f64>| -> (Vec<f64>, Vec<f64>) {
        let mut ids: Vec<usize> = complete.iter().map(|r| r.trial.subject).collect();
        ids.sort_unstable();
        ids.dedup();
        ids.iter()
            .filter_map(|&s| {
                let pairs: Vec<(f64, f64)> = complete
                    .iter()
                    .filter(|r| r.trial.subject == s)
                    .filter_map(|r| Some((f(&r.a)?, f(&r.b)?)))
                    .collect();
                let n = pairs.len() as f64;
                (n > 0.0).then(|| {
                    (
                        pairs.iter().map(|p| p.0).sum::<f64>() / n,
                        pairs.iter().map(|p| p.1).sum::<f64>() / n,
                    )
                })
            })
            .unzip()
    };
    let metrics = METRICS
        .iter()
        .map(|m| {
            let (a, b) = (pick(m.of, true), pick(m.of, false));
            let (ma, mb) = (mean_se(&a), mean_se(&b));
            let (sa, sb) = subject_means(m.of);
            let test = paired_t(&sa, &sb);
            let trial_level_test = paired_t(&a, &b);
            let (pa, pb) = (m.paper_tsc_ladrc, m.paper_tsc);
            MetricRow {
                metric: m.name,
                claim: m.claim,
                a: ma,
                b: mb,
                reduction_percent: 100.0 * (mb.mean - ma.mean) / mb.mean,
                test,
                subjects: sa.len(),
                trial_level_test,
                paper_tsc_ladrc: pa[0],
                paper_tsc: pb[0],
                paper_reduction_percent: 100.0 * (pb[0] - pa[0]) / pb[0],
                pairs,
                holds: 2 * pairs >= results.len()
                    && pairs >= 2
                    && ma.mean < mb.mean
                    && test.is_some_and(|t| t.p < 0.05),
            }
        })
        .collect();
    StudySummary {
        subjects,
        trials,
        controllers: pair.clone(),
        cohort: *spec,
        stopped_runs: results
            .iter()
            .filter(|r| !(r.a.complete && r.b.complete))
            .count(),
        stopped: [
            results.iter().filter(|r| !r.a.complete).count(),
            results.iter().filter(|r| !r.b.complete).count(),
        ],
        metrics,
    }
}

/// The console table of a study.
pub fn table(s: &StudySummary) -> String {
    let [a, b] = &s.controllers;
    let mut out = format!(
        "{:<16} {:>26} {:>26} {:>15} {:>6} {:>9} {:>10} {:>12} {:>22} {:>6}\n",
        "metric",
        format!("{} mean ± SE", label(a)),
        format!("{} mean ± SE", label(b)),
        "change",
        "subj.",
        "t",
        "p",
        "p (trials)",
        "paper LADRC / TSC",
        "holds"
    );
    for m in &s.metrics {
        let (t, p) = m.test.map_or((f64::NAN, f64::NAN), |t| (t.t, t.p));
        let p_trials = m.trial_level_test.map_or(f64::NAN, |t| t.p);
        // A figure no complete pair gives is "-", not NaN.
        let or_dash = |x: f64, s: String| if x.is_finite() { s } else { "-".into() };
        out += &format!(
            "{:<16} {:>26} {:>26} {:>15} {:>6} {:>9} {:>10} {:>12} {:>22} {:>6}\n",
            m.metric,
            show(&m.a),
            show(&m.b),
            crate::words::lower_or_higher(m.reduction_percent),
            m.subjects,
            or_dash(t, format!("{t:.2}")),
            or_dash(p, format!("{p:.2e}")),
            or_dash(p_trials, format!("{p_trials:.2e}")),
            format!("{} / {}", m.paper_tsc_ladrc, m.paper_tsc),
            if m.holds { "yes" } else { "no" }
        );
    }
    out
}

/// A controller as the study's tables and bars name it: the shipped pair
/// as the paper writes them, any other by its name.
pub fn label(name: &ControllerName) -> String {
    match name.name() {
        "tsc-ladrc" => "TSC-LADRC".into(),
        "tsc" => "TSC".into(),
        "pid" => "PID".into(),
        other => other.to_string(),
    }
}

/// `mean ± SE`; with one sample the SE is undefined and said so, with none
/// there is no mean.
pub fn show(m: &MeanSe) -> String {
    match m.n {
        0 => "none".into(),
        1 => format!("{:.5} ± undefined (n 1)", m.mean),
        _ => format!("{:.5} ± {:.5}", m.mean, m.se),
    }
}

/// A CSV cell: the number, or empty for a run that stopped.
pub(crate) fn cell(x: Option<f64>) -> String {
    x.map_or(String::new(), |x| x.to_string())
}

/// `experiment.csv`: one row per subject-trial (a stopped run's figures
/// empty), each controller's columns prefixed with its name.
pub fn csv(pair: &[ControllerName; 2], results: &[TrialResult]) -> String {
    let mut head: Vec<String> = [
        "subject",
        "trial",
        "mass_kg",
        "height_m",
        "noise_std",
        "viscous_friction",
        "strap_stiffness_scale",
        "seed",
    ]
    .map(String::from)
    .into();
    for c in pair {
        for col in ["rmse_hip", "rmse_knee", "energy", "complete"] {
            head.push(format!("{c}_{col}"));
        }
    }
    head.extend(pair.iter().map(|c| format!("{c}_stop")));
    let mut w = crate::table::Writer::new(head);
    for r in results {
        let t = &r.trial;
        let (a, b) = (&r.a, &r.b);
        w.row([
            t.subject.to_string(),
            t.trial.to_string(),
            t.mass_kg.to_string(),
            t.height_m.to_string(),
            t.noise_std.to_string(),
            t.viscous_friction.to_string(),
            t.strap_stiffness_scale.to_string(),
            t.seed.to_string(),
            cell(a.rmse_hip),
            cell(a.rmse_knee),
            cell(a.energy),
            a.complete.to_string(),
            cell(b.rmse_hip),
            cell(b.rmse_knee),
            cell(b.energy),
            b.complete.to_string(),
            a.stop.clone(),
            b.stop.clone(),
        ]);
    }
    w.finish()
}
