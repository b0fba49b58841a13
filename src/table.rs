//! CSV in and out, through the `csv` crate: every reference, run log,
//! sweep, shard and study table the testbed reads or writes.
//!
//! Reading is forgiving in the ways spreadsheets and data tools differ: a
//! UTF-8 byte-order mark (Excel), quoted fields and headers (pandas,
//! `"time","hip_flexion_r"`), CRLF line ends, blank lines, `#` comment
//! lines and spaces around cells. It is strict in what it returns: every
//! row with its 1-based line in the file, for errors that name it.

use thiserror::Error;

/// A CSV text that cannot be read.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("{message}")]
pub struct TableError {
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

/// One data row: its cells and where it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Row {
    /// 1-based line of the file where the row starts.
    pub line: usize,
    /// The cells, trimmed, quotes removed.
    pub cells: Vec<String>,
}

/// A CSV text: its header row and its data rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Table {
    /// The column names, trimmed, quotes removed.
    pub header: Vec<String>,
    /// 1-based line of the header.
    pub header_line: usize,
    /// The data rows, in file order. Rows may differ in width from the
    /// header: the caller says what that means.
    pub rows: Vec<Row>,
}

impl Table {
    /// The position of the column named `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

/// Reads comma-separated `text` whose first row (after any blank and
/// comment lines) names the columns.
pub fn read(text: &str) -> Result<Table, TableError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let mut rows = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| TableError {
            line: e.position().map(|p| p.line() as usize),
            message: e.to_string(),
        })?;
        let cells: Vec<String> = record.iter().map(str::to_string).collect();
        // A line of spaces, or a comment after leading spaces.
        if cells.iter().all(String::is_empty) || cells[0].starts_with('#') {
            continue;
        }
        // tidy: zero is unreachable: a record read from text has a position.
        let line = record.position().map_or(0, |p| p.line() as usize);
        rows.push(Row { line, cells });
    }
    let mut rows = rows.into_iter();
    let head = rows.next().ok_or_else(|| TableError {
        line: None,
        message: "no column header row".into(),
    })?;
    Ok(Table {
        header: head.cells,
        header_line: head.line,
        rows: rows.collect(),
    })
}

/// Writes a CSV table to a string: a header, then rows, each cell quoted
/// only where it must be (a comma, a quote or a line break in it).
pub struct Writer {
    inner: csv::Writer<Vec<u8>>,
}

impl Writer {
    /// A table with the columns `header`.
    pub fn new<I, S>(header: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<str>,
    {
        let mut w = Self {
            inner: csv::WriterBuilder::new()
                .flexible(false)
                .from_writer(Vec::new()),
        };
        w.row(header);
        w
    }

    /// Appends one row (as wide as the header).
    pub fn row<I, S>(&mut self, cells: I)
    where
        I: IntoIterator<Item = S>,
        S: AsRef<str>,
    {
        self.inner
            .write_record(cells.into_iter().map(|c| c.as_ref().to_string()))
            .expect("a row as wide as the header, into memory");
    }

    /// The text.
    pub fn finish(self) -> String {
        let bytes = self
            .inner
            .into_inner()
            .expect("writing into memory cannot fail");
        String::from_utf8(bytes).expect("every cell written was a str")
    }
}
