//! Reading gait recordings: OpenSim `.mot` and plain CSV.

use crate::scenario::{ColumnMap, Units};
use crate::table::{Row, Table};

use super::ReferenceError;

/// A gait recording in the model's convention: time in s, angles in rad.
#[derive(Debug, Clone)]
pub struct Recording {
    /// File path or `embedded:...`.
    pub source_name: String,
    /// Strictly increasing sample times, s.
    pub time: Vec<f64>,
    /// Hip angle θ1, rad.
    pub hip: Vec<f64>,
    /// Knee angle θ2, rad.
    pub knee: Vec<f64>,
}

impl Recording {
    /// Reads a file: `.csv` as CSV, anything else as OpenSim `.mot`.
    pub fn from_file(path: &std::path::Path, map: &ColumnMap) -> Result<Self, ReferenceError> {
        let source_name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ReferenceError {
            source_name: source_name.clone(),
            line: None,
            message: format!("cannot read: {e}"),
        })?;
        let is_csv = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
        if is_csv {
            Self::parse_csv(&text, &source_name, map)
        } else {
            Self::parse_mot(&text, &source_name, map)
        }
    }

    /// Parses OpenSim storage text: header lines up to `endheader`
    /// (`inDegrees=yes|no` read), then a row of column names, then
    /// tab- or space-separated numbers.
    pub fn parse_mot(
        text: &str,
        source_name: &str,
        map: &ColumnMap,
    ) -> Result<Self, ReferenceError> {
        let err = |line: Option<usize>, message: String| ReferenceError {
            source_name: source_name.to_string(),
            line,
            message,
        };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
        let mut in_degrees = None;
        let mut ended = false;
        for (_, l) in lines.by_ref() {
            let l = l.trim();
            if l.eq_ignore_ascii_case("endheader") {
                ended = true;
                break;
            }
            if let Some((k, v)) = l.split_once('=') {
                if k.trim().eq_ignore_ascii_case("inDegrees") {
                    in_degrees = Some(v.trim().eq_ignore_ascii_case("yes"));
                }
            }
        }
        if !ended {
            return Err(err(
                None,
                "no `endheader` line: not an OpenSim .mot file".into(),
            ));
        }
        let degrees = match map.units {
            Units::Deg => true,
            Units::Rad => false,
            Units::Auto => in_degrees.ok_or_else(|| {
                err(
                    None,
                    "header has no `inDegrees=yes|no`; set [reference] units".into(),
                )
            })?,
        };
        let mut rows = lines
            .filter(|(_, l)| !l.trim().is_empty())
            .map(|(i, l)| Row {
                line: i,
                cells: l.split_whitespace().map(str::to_string).collect(),
            });
        let head = rows
            .next()
            .ok_or_else(|| err(None, "no column header row".into()))?;
        let table = Table {
            header: head.cells,
            header_line: head.line,
            rows: rows.collect(),
        };
        Self::parse_table(&table, source_name, map, degrees)
    }

    /// Parses comma-separated text with a header row of column names
    /// ([`crate::table::read`]: a byte-order mark, quoted cells, CRLF line
    /// ends, blank and `#` comment lines are all read).
    pub fn parse_csv(
        text: &str,
        source_name: &str,
        map: &ColumnMap,
    ) -> Result<Self, ReferenceError> {
        let table = crate::table::read(text).map_err(|e| ReferenceError {
            source_name: source_name.to_string(),
            line: e.line,
            message: e.message,
        })?;
        Self::parse_table(&table, source_name, map, map.units == Units::Deg)
    }

    fn parse_table(
        table: &Table,
        source_name: &str,
        map: &ColumnMap,
        degrees: bool,
    ) -> Result<Self, ReferenceError> {
        let err = |line: Option<usize>, message: String| ReferenceError {
            source_name: source_name.to_string(),
            line,
            message,
        };
        let (hline, names) = (table.header_line, &table.header);
        let find = |want: &str| table.column(want);
        let t_col = names
            .iter()
            .position(|n| n.eq_ignore_ascii_case("time") || n.eq_ignore_ascii_case("t"))
            .ok_or_else(|| err(Some(hline), "no `time` column".into()))?;
        let missing = |joint: &str, want: &str| {
            err(
                Some(hline),
                format!(
                    "no column named `{want}` ({joint}); the file's columns are {}: name the angles with [reference] hip_column and knee_column",
                    names
                        .iter()
                        .map(|n| format!("`{n}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            )
        };
        let hip_col = find(&map.hip).ok_or_else(|| missing("hip", &map.hip))?;
        let knee_col = find(&map.knee).ok_or_else(|| missing("knee", &map.knee))?;
        let scale = if degrees {
            std::f64::consts::PI / 180.0
        } else {
            1.0
        };
        let mut rec = Recording {
            source_name: source_name.to_string(),
            time: vec![],
            hip: vec![],
            knee: vec![],
        };
        for Row { line, cells } in &table.rows {
            let line = *line;
            if cells.len() != names.len() {
                return Err(err(
                    Some(line),
                    format!(
                        "{} cells, but the header names {} columns",
                        cells.len(),
                        names.len()
                    ),
                ));
            }
            let num = |c: usize| -> Result<f64, ReferenceError> {
                cells[c]
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        err(
                            Some(line),
                            format!(
                                "column `{}`: `{}` is not a finite number",
                                names[c], cells[c]
                            ),
                        )
                    })
            };
            let t = num(t_col)?;
            if let Some(&prev) = rec.time.last() {
                if t <= prev {
                    return Err(err(
                        Some(line),
                        format!("time {t} does not increase (previous {prev})"),
                    ));
                }
            }
            rec.time.push(t);
            rec.hip.push(map.hip_sign * scale * num(hip_col)?);
            rec.knee.push(map.knee_sign * scale * num(knee_col)?);
        }
        if rec.time.is_empty() {
            return Err(err(None, "no data rows".into()));
        }
        Ok(rec)
    }

    /// True if the last row closes the cycle: each joint within 5 % of its
    /// range of the first row.
    pub fn closes_cycle(&self) -> bool {
        [&self.hip, &self.knee].iter().all(|x| {
            let (lo, hi) = x
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(*v), b.max(*v))
                });
            (x[x.len() - 1] - x[0]).abs() <= 0.05 * (hi - lo).max(1e-12)
        })
    }
}
