//! PNG plots (plotters, bitmap backend, no system fonts needed).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use crate::validate::Trajectory;

/// DejaVu Sans (free licence, `assets/fonts/DejaVuSans-LICENSE.txt`),
/// embedded so that plots need no system fonts.
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // A bundled, known-good font: registration cannot fail at run time.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Writes a two-panel plot (hip over knee) of both plants' angles.
pub fn trajectory_png(path: &Path, title: &str, tr: &Trajectory) -> Result<(), String> {
    register_font();
    let root = BitMapBackend::new(path, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let panels = root.split_evenly((2, 1));
    let t_end = tr.t.last().copied().unwrap_or(1.0);
    for (j, area) in panels.iter().enumerate() {
        let values = tr.analytic.iter().chain(&tr.rapier).map(|v| v[j]);
        let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let pad = 0.05 * (hi - lo).max(1e-3);
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .caption(["hip θ1", "knee θ2"][j], ("sans-serif", 18))
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("angle [rad]")
            .draw()
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(LineSeries::new(
                tr.t.iter().zip(&tr.analytic).map(|(t, v)| (*t, v[j])),
                BLUE.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label("analytic (eq. 3-5)")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                tr.t.iter().zip(&tr.rapier).map(|(t, v)| (*t, v[j])),
                RED.stroke_width(1),
            ))
            .map_err(|e| e.to_string())?
            .label("rapier")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RED.stroke_width(1)));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}
