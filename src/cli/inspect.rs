//! `testbed inspect`: a recording read back with rerun's decoder.

use std::path::PathBuf;

use crate::Error;

#[derive(clap::Args)]
pub struct InspectArgs {
    /// The recording.
    #[arg(value_name = "FILE.rrd")]
    pub file: PathBuf,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `testbed inspect`.
pub fn inspect(args: InspectArgs) -> Result<(), Error> {
    let report = crate::record::inspect(&args.file)?;
    if args.json {
        outln!("{}", super::pretty_json(&report));
    } else {
        out!("{}", report.table());
    }
    Ok(())
}
