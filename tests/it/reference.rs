//! Gait reference reading and fitting.

use exo_testbed::reference::{GaitReference, Recording, EMBEDDED_MOT};
use exo_testbed::scenario::{ColumnMap, FitKind};

fn default_ref() -> GaitReference {
    let rec = Recording::parse_mot(EMBEDDED_MOT, "embedded", &ColumnMap::default()).unwrap();
    GaitReference::fit(&rec, FitKind::Auto, 10.0, 3, 8).unwrap()
}

#[test]
fn mot_is_read_in_radians_with_the_model_sign() {
    let rec = Recording::parse_mot(EMBEDDED_MOT, "embedded", &ColumnMap::default()).unwrap();
    assert_eq!(rec.time.len(), 51);
    assert!((rec.hip[0] - 24.61f64.to_radians()).abs() < 1e-12);
    // OpenSim knee flexion is negative, as the model's θ2.
    assert!((rec.knee[0] - (-3.94f64).to_radians()).abs() < 1e-12);
    assert!(rec.closes_cycle());
}

#[test]
fn fit_follows_the_data() {
    let r = default_ref();
    assert!(r.is_periodic());
    assert_eq!(r.duration(), 30.0);
    let rec = Recording::parse_mot(EMBEDDED_MOT, "embedded", &ColumnMap::default()).unwrap();
    for (k, t) in rec.time.iter().enumerate() {
        let s = r.sample(t * 10.0);
        assert!((s.theta[0] - rec.hip[k]).abs() < 0.01, "hip at {t}");
        assert!((s.theta[1] - rec.knee[k]).abs() < 0.01, "knee at {t}");
    }
    assert!(
        r.fit_rms()[0] < 2e-3 && r.fit_rms()[1] < 2e-3,
        "{:?}",
        r.fit_rms()
    );
}

#[test]
fn derivatives_match_finite_differences() {
    let r = default_ref();
    let h = 1e-4;
    for k in 0..300 {
        let t = 0.1 * k as f64 + 0.013;
        let (a, b, c) = (r.sample(t - h), r.sample(t), r.sample(t + h));
        let v = (c.theta - a.theta) / (2.0 * h);
        let acc = (c.theta_dot - a.theta_dot) / (2.0 * h);
        let acc2 = (c.theta - 2.0 * b.theta + a.theta) / (h * h);
        assert!((v - b.theta_dot).norm() < 1e-6, "θ̇r at {t}");
        assert!((acc - b.theta_ddot).norm() < 1e-5, "θ̈r at {t}");
        assert!((acc2 - b.theta_ddot).norm() < 1e-3, "θ̈r (2nd diff) at {t}");
    }
}

#[test]
fn periodic_fit_is_continuous_across_the_cycle_boundary() {
    let r = default_ref();
    for boundary in [10.0, 20.0] {
        let (a, b) = (r.sample(boundary - 1e-9), r.sample(boundary + 1e-9));
        assert!((a.theta - b.theta).norm() < 1e-8);
        assert!((a.theta_dot - b.theta_dot).norm() < 1e-7);
        assert!((a.theta_ddot - b.theta_ddot).norm() < 1e-6);
    }
}

#[test]
fn csv_and_non_periodic_span_fit() {
    // Half a cycle, degrees, knee flexion positive in the file.
    let mut csv = String::from("time,hip,knee_flex\n");
    for k in 0..=20 {
        let t = 0.1 * k as f64;
        csv += &format!("{t},{},{}\n", 20.0 * (t).sin(), 30.0 * (t / 2.0).sin());
    }
    let map = ColumnMap {
        hip: "hip".into(),
        knee: "knee_flex".into(),
        knee_sign: -1.0,
        units: exo_testbed::scenario::Units::Deg,
        ..ColumnMap::default()
    };
    let rec = Recording::parse_csv(&csv, "mem.csv", &map).unwrap();
    assert!(!rec.closes_cycle());
    let r = GaitReference::fit(&rec, FitKind::Auto, 10.0, 3, 8).unwrap();
    assert!(!r.is_periodic());
    assert!((r.duration() - 2.0).abs() < 1e-12);
    let s = r.sample(1.05);
    assert!((s.theta[0] - 20f64.to_radians() * 1.05f64.sin()).abs() < 1e-3);
    assert!((s.theta[1] + 30f64.to_radians() * (0.525f64).sin()).abs() < 1e-3);
    // C² within the span: derivatives match differences across a knot.
    let h = 1e-5;
    let (a, c) = (r.sample(1.0 - h), r.sample(1.0 + h));
    let b = r.sample(1.0);
    assert!(((c.theta - a.theta) / (2.0 * h) - b.theta_dot).norm() < 1e-6);
    assert!((a.theta_ddot - c.theta_ddot).norm() < 1e-3);
}

/// A gait CSV as spreadsheets and data tools save it: Excel's UTF-8
/// byte-order mark, pandas' quoted headers, Windows line ends, a trailing
/// empty line, a quoted text column with a comma in it. Each reads as the
/// plain file does, and a row that is short still names its line.
#[test]
fn csv_as_excel_and_pandas_save_it() {
    let map = ColumnMap {
        hip: "hip_flexion_r".into(),
        knee: "knee_angle_r".into(),
        units: exo_testbed::scenario::Units::Deg,
        ..ColumnMap::default()
    };
    let rows: Vec<[String; 4]> = (0..=10)
        .map(|k| {
            let t = 0.1 * k as f64;
            [
                format!("{t}"),
                format!("{}", 20.0 * t.sin()),
                format!("{}", -30.0 * t.sin()),
                format!("\"stance, {k}\""),
            ]
        })
        .collect();
    let text = |header: &str, eol: &str| {
        let mut s = header.to_string() + eol;
        for r in &rows {
            s += &(r.join(",") + eol);
        }
        s
    };
    let plain = text("time,hip_flexion_r,knee_angle_r,phase", "\n");
    let want = Recording::parse_csv(&plain, "plain.csv", &map).unwrap();
    assert_eq!(want.time.len(), 11);
    let quoted = "\"time\",\"hip_flexion_r\",\"knee_angle_r\",\"phase\"";
    for (what, csv) in [
        ("byte-order mark", format!("\u{feff}{plain}")),
        ("quoted headers", text(quoted, "\n")),
        (
            "CRLF line ends",
            text("time,hip_flexion_r,knee_angle_r,phase", "\r\n"),
        ),
        ("a trailing empty line", format!("{plain}\n")),
        (
            "all of them",
            format!("\u{feff}{}\r\n", text(quoted, "\r\n")),
        ),
    ] {
        let got =
            Recording::parse_csv(&csv, "saved.csv", &map).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(got.time, want.time, "{what}");
        assert_eq!(got.hip, want.hip, "{what}");
        assert_eq!(got.knee, want.knee, "{what}");
    }
    // A short row is still refused with its line (header line 1, rows 2..).
    let short = plain.replacen("0.30000000000000004,", "0.30000000000000004\n", 1);
    let e = Recording::parse_csv(&short, "short.csv", &map).unwrap_err();
    assert_eq!(e.line, Some(5), "{e}");
}
