//! The deploy's run log, streamed to disk while the run goes on: the loop
//! pushes each recorded sample into a lock-free single-producer ring
//! (`rtrb`: no allocation, no lock, no system call, never blocking: a full
//! ring counts the row as dropped), and a writer thread off the control
//! thread, polling it every [`POLL_EVERY`] s, appends it to the CSV and
//! flushes at least every [`FLUSH_EVERY`] s. A `kill -9` or a power cut then loses at most that
//! much of the log; after the run the complete CSV (with its stop column)
//! replaces the streamed one.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::error::Error;
use crate::runtime::SampleSink;
use crate::trace::{CsvRow, Trace, RUN_COLUMNS};

/// The longest the streamed log goes unflushed while samples come, s.
pub const FLUSH_EVERY: f64 = 0.25;

/// How often the writer looks into an empty ring, s.
pub const POLL_EVERY: f64 = 0.005;

/// A run CSV being written by its own thread.
pub struct LogStream {
    path: PathBuf,
    tx: Option<rtrb::Producer<CsvRow>>,
    writer: Option<JoinHandle<Result<u64, String>>>,
    dropped: u64,
}

fn output_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Output {
        path: path.display().to_string(),
        error: std::io::Error::other(e.to_string()),
    }
}

impl LogStream {
    /// Creates `path` with the CSV's header (an error names the file) and
    /// starts its writer, with room for `capacity` rows in flight.
    pub fn create(path: &Path, capacity: usize) -> Result<Self, Error> {
        let file = std::fs::File::create(path).map_err(|e| output_error(path, e))?;
        // Whole rows only reach the file: each is one buffered write, and
        // the buffer goes out at row boundaries (a row is far smaller than
        // it), so a killed process leaves complete rows behind.
        let mut w = std::io::BufWriter::with_capacity(1 << 16, file);
        let header = RUN_COLUMNS.join(",") + "\n";
        w.write_all(header.as_bytes())
            .and_then(|()| w.flush())
            .map_err(|e| output_error(path, e))?;
        let (tx, mut rx) = rtrb::RingBuffer::<CsvRow>::new(capacity.max(1));
        let writer = std::thread::Builder::new()
            .name("deploy-log".into())
            .spawn(move || {
                let every = Duration::from_secs_f64(FLUSH_EVERY);
                let mut flushed = Instant::now();
                let mut rows = 0u64;
                loop {
                    // The producer gone: what it pushed is still here.
                    let abandoned = rx.is_abandoned();
                    let mut took = false;
                    while let Ok(row) = rx.pop() {
                        // Numbers only: no cell needs quoting.
                        let line = row.cells().join(",") + "\n";
                        w.write_all(line.as_bytes()).map_err(|e| e.to_string())?;
                        rows += 1;
                        took = true;
                    }
                    if flushed.elapsed() >= every {
                        w.flush().map_err(|e| e.to_string())?;
                        flushed = Instant::now();
                    }
                    if abandoned {
                        break;
                    }
                    if !took {
                        std::thread::sleep(Duration::from_secs_f64(POLL_EVERY));
                    }
                }
                w.flush().map_err(|e| e.to_string())?;
                Ok(rows)
            })
            .map_err(|e| output_error(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            tx: Some(tx),
            writer: Some(writer),
            dropped: 0,
        })
    }

    /// Ends the stream: the rows written, or why the file could not take
    /// them (rows dropped on a full ring count as a failure too).
    pub fn finish(mut self) -> Result<u64, Error> {
        self.tx = None;
        let rows = match self.writer.take().map(JoinHandle::join) {
            Some(Ok(Ok(rows))) => rows,
            Some(Ok(Err(e))) => return Err(output_error(&self.path, e)),
            _ => return Err(output_error(&self.path, "the log's writer thread failed")),
        };
        if self.dropped > 0 {
            return Err(output_error(
                &self.path,
                format!(
                    "{} rows did not fit the stream (the disk too slow?)",
                    self.dropped
                ),
            ));
        }
        Ok(rows)
    }
}

impl SampleSink for LogStream {
    /// Hands the trace's newest sample to the writer, never waiting.
    fn recorded(&mut self, trace: &Trace) {
        let Some(k) = trace.t.len().checked_sub(1) else {
            return;
        };
        if let Some(tx) = &mut self.tx {
            if tx.push(CsvRow::of(trace, k, false)).is_err() {
                self.dropped += 1;
            }
        }
    }
}

impl Drop for LogStream {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(w) = self.writer.take() {
            let _ = w.join();
        }
    }
}
