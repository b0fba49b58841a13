//! What the study writes: the console table, the claims' lines, the CSV
//! and the assistance plot.

use super::grid::{Cell, Grid};
use super::summary::PatientStudy;
use crate::study::stats::PairedT;

/// The console table.
pub fn table(s: &PatientStudy) -> String {
    let mut out = format!(
        "{:<8} {:>6} {:<14} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
        "grade",
        "effort",
        "controller",
        "stops",
        "RMSE hip",
        "RMSE kn",
        "max|e| h",
        "max|e| k",
        "W robot",
        "W patient",
        "assist",
        "τHR hip",
        "τHR kn",
        "W→P",
        "W vol 1",
        "W vol N",
        "assist P"
    );
    out += &format!(
        "{:<8} {:>6} {:<14} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}\n",
        "", "", "", "", "rad", "rad", "rad", "rad", "J/cycle", "J/cycle", "", "N·m rms", "N·m rms",
        "J/cycle", "J", "J", ""
    );
    for r in &s.rows {
        out += &format!(
            "{:<8} {:>6.2} {:<14} {:>6} {:>9.5} {:>9.5} {:>9.4} {:>9.4} {:>9.2} {:>9.2} {:>7.3} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.2} {:>8.3}\n",
            r.grade,
            r.effort,
            r.controller,
            format!("{}/{}", r.stops, r.subjects),
            r.rmse[0].mean,
            r.rmse[1].mean,
            r.worst_max_abs_error[0],
            r.worst_max_abs_error[1],
            r.robot_work.mean,
            r.patient_work.mean,
            r.assistance.mean,
            r.rms_interaction[0].mean,
            r.rms_interaction[1].mean,
            r.strap_work.mean,
            r.voluntary_work[0].mean,
            r.voluntary_work[1].mean,
            r.person_assistance.mean,
        );
    }
    out
}

/// One line per grade of the person's claims ([`PersonClaim`](super::PersonClaim)).
pub fn person_lines(s: &PatientStudy) -> String {
    let p = |t: &Option<PairedT>| {
        t.map_or("no test".to_string(), |t| {
            format!(
                "{:+.2} J, {}",
                t.mean_difference,
                crate::words::p_phrase(t.p)
            )
        })
    };
    let mut out = String::new();
    for c in &s.person {
        let [lo, hi] = c.effort0_assistance;
        let effort0 = if lo.is_nan() {
            "no run at effort 0".to_string()
        } else {
            format!("at effort 0 the person's assistance is {lo:.3}-{hi:.3}")
        };
        out += &format!(
            "{}: {effort0}; voluntary work, second → second-to-last cycle: fixed {:.2} → {:.2} J ({}), adaptive {:.2} → {:.2} J ({}); adaptive − fixed at the second-to-last {}\n",
            c.grade,
            c.voluntary_work[0][0],
            c.voluntary_work[0][1],
            p(&c.slacking),
            c.voluntary_work[1][0],
            c.voluntary_work[1][1],
            p(&c.adaptive_slacking),
            p(&c.kept_up),
        );
    }
    out
}

/// One line per grade claim.
pub fn claim_lines(s: &PatientStudy) -> String {
    let mut out = String::new();
    for c in &s.claims {
        out += &format!(
            "{}: assistance {:.3} fixed → {:.3} adaptive ({}), adaptive worst max|e| {:.4} / {:.4} rad, {} stops: {}\n",
            c.grade,
            c.assistance[0],
            c.assistance[1],
            c.test.map_or("no test".to_string(), |t| crate::words::p_phrase(t.p)),
            c.worst_max_abs_error[0],
            c.worst_max_abs_error[1],
            c.stops,
            if c.holds { "holds" } else { "does not hold" }
        );
    }
    out
}

/// `patients.csv`: one row per subject, grade, effort and controller.
pub fn csv(grid: &Grid, cells: &[Cell]) -> String {
    let mut w = crate::table::Writer::new([
        "grade",
        "effort",
        "subject",
        "mass_kg",
        "height_m",
        "tone_scale",
        "controller",
        "complete",
        "rmse_hip",
        "rmse_knee",
        "max_abs_error_hip",
        "max_abs_error_knee",
        "robot_work_per_cycle",
        "patient_work_per_cycle",
        "assistance",
        "rms_interaction_hip",
        "rms_interaction_knee",
        "strap_work_per_cycle",
        "voluntary_work_per_cycle",
        "voluntary_work_first_cycle",
        "voluntary_work_last_cycle",
        "person_assistance",
        "effort_level_last_cycle",
        "stop",
    ]);
    for c in cells {
        for (name, o) in grid.controllers.iter().zip(&c.outcomes) {
            w.row([
                c.grade.clone(),
                format!("{}", c.effort),
                c.trial.subject.to_string(),
                format!("{:.3}", c.trial.mass_kg),
                format!("{:.4}", c.trial.height_m),
                format!("{:.4}", c.trial.tone_scale),
                name.to_string(),
                u8::from(o.complete).to_string(),
                format!("{:.6}", o.rmse[0]),
                format!("{:.6}", o.rmse[1]),
                format!("{:.6}", o.max_abs_error[0]),
                format!("{:.6}", o.max_abs_error[1]),
                format!("{:.4}", o.robot_work),
                format!("{:.4}", o.patient_work),
                format!("{:.4}", o.assistance),
                format!("{:.4}", o.rms_interaction[0]),
                format!("{:.4}", o.rms_interaction[1]),
                format!("{:.4}", o.strap_work),
                format!("{:.4}", o.voluntary_work),
                format!("{:.4}", o.voluntary_work_first),
                format!("{:.4}", o.voluntary_work_last),
                format!("{:.4}", o.person_assistance),
                format!("{:.4}", o.effort_level_last),
                o.stop.clone(),
            ]);
        }
    }
    w.finish()
}

/// `patients-assistance.png`: the assistance (robot / (robot + patient)
/// positive work) of each controller, mean ± SE over the subjects, one
/// panel per grade and effort: the figure of the study's claim.
pub fn assistance_png(path: &std::path::Path, study: &PatientStudy) -> Result<(), String> {
    use crate::plot::{bars_png, Bar, BarGroup};
    let mut groups: Vec<BarGroup> = Vec::new();
    for r in &study.rows {
        let title = format!("{}, effort {}", r.grade, r.effort);
        let bar = Bar {
            name: r.controller.clone(),
            mean: r.assistance.mean,
            se: r.assistance.se,
            n: r.assistance.n,
        };
        match groups.iter_mut().find(|g| g.title == title) {
            Some(g) => g.bars.push(bar),
            None => groups.push(BarGroup {
                title,
                bars: vec![bar],
            }),
        }
    }
    let stops: usize = study.rows.iter().map(|r| r.stops).sum();
    let note = if stops == 0 {
        String::new()
    } else {
        format!(
            "{} stopped: left out of the means",
            crate::words::count(stops, "run", "runs")
        )
    };
    bars_png(
        path,
        "Assistance: robot / (robot + patient) positive work",
        &note,
        &groups,
    )
}
