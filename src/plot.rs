//! PNG plots (plotters, bitmap backend, no system fonts needed).

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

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

/// One panel of [`lines_png`]: named series of (x, y) points.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Caption.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// (name, points); a name of "" draws no legend entry.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
    /// Mark the points.
    pub markers: bool,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = 0.05 * (hi - lo).max(1e-9 + 1e-3 * hi.abs());
    (lo - pad, hi + pad)
}

/// Two signals per joint compared: a panel per joint (hip, knee) with
/// `labels[0]` and `labels[1]` over time, and a panel of their difference
/// (first − second) for both joints. `series` is (t in s, first
/// `[hip, knee]`, second); `panel_title` names a joint's panel; the PNG's
/// title is `title`.
pub fn compare_joints_png(
    path: &Path,
    title: &str,
    y_label: &str,
    labels: [&str; 2],
    panel_title: impl Fn(&str) -> String,
    series: &[(f64, [f64; 2], [f64; 2])],
) -> Result<(), String> {
    let joints = ["hip", "knee"];
    let panel = |title: String, lines: Vec<(String, Vec<(f64, f64)>)>| Panel {
        title,
        x_label: "t [s]".into(),
        y_label: y_label.into(),
        series: lines,
        markers: false,
    };
    let mut panels: Vec<Panel> = joints
        .iter()
        .enumerate()
        .map(|(j, name)| {
            panel(
                panel_title(name),
                vec![
                    (
                        labels[0].into(),
                        series.iter().map(|(t, a, _)| (*t, a[j])).collect(),
                    ),
                    (
                        labels[1].into(),
                        series.iter().map(|(t, _, b)| (*t, b[j])).collect(),
                    ),
                ],
            )
        })
        .collect();
    panels.push(panel(
        format!("{} − {}", labels[0], labels[1]),
        joints
            .iter()
            .enumerate()
            .map(|(j, name)| {
                (
                    name.to_string(),
                    series.iter().map(|(t, a, b)| (*t, a[j] - b[j])).collect(),
                )
            })
            .collect(),
    ));
    lines_png(path, title, &panels, 1)
}

/// The last component of `path` (the whole of it if it has none), for a
/// title.
pub fn file_name(path: &str) -> String {
    Path::new(path)
        .file_name()
        .map_or(path.to_string(), |f| f.to_string_lossy().into_owned())
}

/// Writes panels of line plots in a grid of `cols` columns.
pub fn lines_png(path: &Path, title: &str, panels: &[Panel], cols: usize) -> Result<(), String> {
    register_font();
    let rows = panels.len().div_ceil(cols.max(1));
    let root =
        BitMapBackend::new(path, (560 * cols as u32, 380 * rows as u32 + 40)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| e.to_string())?;
    let areas = root.split_evenly((rows, cols.max(1)));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        let xs = range(panel.series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0)));
        let ys = range(panel.series.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)));
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(70)
            .caption(&panel.title, ("sans-serif", 17))
            .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label.as_str())
            .y_desc(panel.y_label.as_str())
            .draw()
            .map_err(|e| e.to_string())?;
        let mut legend = false;
        for (i, (name, pts)) in panel.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let s = chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
                .map_err(|e| e.to_string())?;
            if !name.is_empty() {
                legend = true;
                s.label(name.as_str()).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
            if panel.markers {
                chart
                    .draw_series(pts.iter().map(|p| Circle::new(*p, 3, color.filled())))
                    .map_err(|e| e.to_string())?;
            }
        }
        if legend {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
}

/// One bar of a [`BarGroup`]: a mean with its standard error over `n`.
#[derive(Debug, Clone)]
pub struct Bar {
    /// What the bar is (a controller), written under it and in the legend.
    pub name: String,
    /// Height (NaN: nothing to show, written as such).
    pub mean: f64,
    /// ± error bar (NaN or 0: none drawn; "SE undefined" for n = 1).
    pub se: f64,
    /// The samples the mean rests on, written above the bar.
    pub n: usize,
}

/// One group of [`bars_png`]: a caption and its bars.
#[derive(Debug, Clone)]
pub struct BarGroup {
    /// Caption (the metric).
    pub title: String,
    /// The bars, in the palette's order.
    pub bars: Vec<Bar>,
}

/// Bar charts with error bars, one panel per group, side by side; each
/// bar named under it, its mean ± SE and n above it; `note` (what was
/// left out) under the title.
pub fn bars_png(path: &Path, title: &str, note: &str, groups: &[BarGroup]) -> Result<(), String> {
    register_font();
    // 380 px a panel, wider where its bars' labels need it (three bars).
    let most = groups.iter().map(|g| g.bars.len()).max().unwrap_or(0) as u32;
    let panel = (380).max(170 * most);
    let root =
        BitMapBackend::new(path, (panel * groups.len().max(1) as u32, 460)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(title, ("sans-serif", 20))
        .map_err(|e| e.to_string())?;
    let (head, body) = root.split_vertically(26);
    head.draw(&Text::new(
        note.to_string(),
        (12, 4),
        ("sans-serif", 15).into_font().color(&RED.mix(0.9)),
    ))
    .map_err(|e| e.to_string())?;
    let areas = body.split_evenly((1, groups.len().max(1)));
    for (g, area) in groups.iter().zip(areas.iter()) {
        let top = g
            .bars
            .iter()
            .map(|b| b.mean.max(0.0) + if b.se.is_finite() { b.se } else { 0.0 })
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
            * 1.3;
        let top = if top > 0.0 { top } else { 1.0 };
        let n = g.bars.len();
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(34)
            .y_label_area_size(70)
            .caption(&g.title, ("sans-serif", 16))
            .build_cartesian_2d((0..n.max(1) - 1).into_segmented(), 0.0..top)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(n.max(1))
            .x_label_style(("sans-serif", 15))
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => {
                    g.bars.get(*i).map_or(String::new(), |b| b.name.clone())
                }
                _ => String::new(),
            })
            .y_labels(6)
            .y_label_formatter(&|y| {
                if top >= 10.0 {
                    format!("{y:.0}")
                } else {
                    format!("{y:.3}")
                }
            })
            .draw()
            .map_err(|e| e.to_string())?;
        for (i, b) in g.bars.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            let num = |v: f64| {
                if v.abs() >= 10.0 {
                    format!("{v:.1}")
                } else {
                    format!("{v:.4}")
                }
            };
            let label = if !b.mean.is_finite() {
                "no data (n = 0)".to_string()
            } else if b.n < 2 {
                format!("{} (n = {}, no SE)", num(b.mean), b.n)
            } else {
                format!("{} ± {} (n = {})", num(b.mean), num(b.se), b.n)
            };
            let h = if b.mean.is_finite() {
                b.mean.max(0.0)
            } else {
                0.0
            };
            let e = if b.se.is_finite() { b.se } else { 0.0 };
            if b.mean.is_finite() {
                chart
                    .draw_series(std::iter::once(
                        {
                            let mut r = Rectangle::new(
                                [
                                    (SegmentValue::Exact(i), 0.0),
                                    (SegmentValue::Exact(i + 1), h),
                                ],
                                color.mix(0.8).filled(),
                            );
                            r.set_margin(0, 0, 18, 18);
                            r
                        }
                        .into_dyn(),
                    ))
                    .map_err(|e| e.to_string())?;
            }
            if e > 0.0 {
                let c = SegmentValue::CenterOf(i);
                chart
                    .draw_series(std::iter::once(PathElement::new(
                        vec![(c.clone(), h - e), (c, h + e)],
                        BLACK.stroke_width(2),
                    )))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (SegmentValue::Exact(i), h + e + 0.07 * top),
                    ("sans-serif", 12).into_font().color(&BLACK),
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    root.present().map_err(|e| e.to_string())
}
