//! The report's last section, the paper's future work: virtual patients
//! under fixed and adaptive ωo (`study patients`).

use crate::error::Error;
use crate::model::ExoModel;
use crate::runtime::OperatorStop;
use crate::study::patients::{self, PatientStudy};

use super::claim::{Claim, Verdict};
use super::size::Size;

/// The patient study of `size` (`scenarios/study-patients.toml`); `None`
/// when the operator's stop cut it short.
pub(super) fn patient_study(
    model: &ExoModel,
    size: &Size,
    jobs: usize,
    operator: &OperatorStop,
) -> Result<Option<PatientStudy>, Error> {
    let mut sc = patients::embedded_scenario()?;
    crate::control::Registry::current().resolve(&mut sc)?;
    sc.time.duration = size.duration;
    let (grades, efforts, subjects) = size.patients;
    let grid = patients::Grid {
        grades: grades.iter().map(|g| g.to_string()).collect(),
        efforts: efforts.to_vec(),
        subjects,
        ..patients::Grid::full()
    };
    let (cells, not_run) = patients::run_until(&sc, model, &grid, jobs, operator)?;
    Ok((not_run == 0).then(|| patients::summarize(&grid, &cells)))
}

/// The claim of the paper's future work, per grade, as measured.
pub(super) fn patient_claims(study: &PatientStudy) -> Vec<Claim> {
    const CLAIM: &str = "an observer bandwidth that adapts to the patient lowers the robot's assistance while tracking stays within 0.02 / 0.04 rad";
    study
        .claims
        .iter()
        .map(|c| Claim {
            source: "Future work (Conclusion), per grade",
            claim: CLAIM,
            paper: "proposed, not measured".into(),
            testbed: format!(
                "{}: assistance {:.3} → {:.3}, max|e| {:.4} / {:.4} rad, {} stops",
                c.grade,
                c.assistance[0],
                c.assistance[1],
                c.worst_max_abs_error[0],
                c.worst_max_abs_error[1],
                c.stops
            ),
            verdict: Verdict::of(c.holds),
            why: format!(
                "tsc-ladrc-aan against ωo = 60 on the same {} subjects x {} effort levels (rapier, limb rigidly attached); holds: assistance lower by ≥ {:.2} with p < 0.05 (paired t: {}), the adaptive law's settled max |e| within the bounds, no stop",
                study.grid.subjects,
                study.grid.efforts.len(),
                patients::MIN_ASSISTANCE_DROP,
                c.test.map_or("-".into(), |t| format!("Δ {:.4}, {}", t.mean_difference, crate::words::p_phrase(t.p)))
            ),
        })
        .collect()
}

/// The patient study's table, for report.md.
pub(super) fn patient_section(study: &PatientStudy) -> String {
    format!(
        "\n## The paper's future work: virtual patients and an adaptive observer bandwidth\n\nThe fixed observer bandwidth (TSC-LADRC, ωo = 60), the adaptive law (`tsc-ladrc-aan`, docs/controllers.md) and TSC on virtual patients (`scenarios/study-patients.toml`, presets graded by the Modified Ashworth Scale, docs/patients.md), {} subjects per grade and effort level. W: positive work per gait cycle; assist: robot / (robot + patient).\n\n```\n{}```\n\n```\n{}```\n",
        study.grid.subjects,
        patients::table(study),
        patients::claim_lines(study)
    )
}
