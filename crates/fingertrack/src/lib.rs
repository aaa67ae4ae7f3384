//! The `fingertrack` command: a thin layer over the library crates.
//!
//! - [`source`]: where DTrack frames come from (recordings), with counters of what was rejected.
//! - [`sink`]: where results go (JSON Lines, DTrack `gl` files), chosen by the form of `--output`.
//! - [`run`]: the subcommands `calibrate`, `track`, `simulate`, `demo`.
//! - [`settings`]: the tracker's command-line options.
//! - [`import`]: the subcommand `import` (Qualisys TSV, C3D → DTrack recording).
//! - [`accuracy`]: joint errors of a result against ground truth, for the demo and the tests.

pub mod accuracy;
pub mod import;
pub mod run;
pub mod settings;
pub mod sink;
pub mod source;

/// An error for the user: one line, no backtrace.
#[derive(Debug)]
pub struct CliError(pub String);

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CliError {}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError(e.to_string())
    }
}

pub type Result<T> = std::result::Result<T, CliError>;

/// Builds an error with context.
pub fn err<T>(msg: impl Into<String>) -> Result<T> {
    Err(CliError(msg.into()))
}
