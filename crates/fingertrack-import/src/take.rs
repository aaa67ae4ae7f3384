//! What every importer produces: a take of labelled markers, one frame at a time.

use glam::DVec3;
use std::fmt;
use std::io;

/// One frame of a take: the file's frame number, its time and the position of every labelled
/// marker (`None` when the marker was not seen in this frame). Room coordinates, mm.
///
/// Reuse one `TakeFrame` for every frame: readers clear and refill it, keeping its capacity.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TakeFrame {
    /// Frame number as the file counts it.
    pub number: u64,
    /// Time in seconds since the start of the capture, as the file gives it.
    pub time: f64,
    /// One entry per marker label of the reader ([`TakeReader::labels`]), in that order.
    pub positions: Vec<Option<DVec3>>,
}

/// A reader of labelled-marker takes (Qualisys TSV, C3D), streaming one frame at a time.
pub trait TakeReader {
    /// The marker labels, in the order of [`TakeFrame::positions`].
    fn labels(&self) -> &[String];

    /// Frame rate in Hz, when the file states it.
    fn rate_hz(&self) -> Option<f64>;

    /// Number of frames the file declares, when it does.
    fn declared_frames(&self) -> Option<u64>;

    /// Reads the next frame into `frame`; `Ok(false)` at the end of the take.
    ///
    /// A malformed row or frame is returned as [`ImportError::Row`] and the reader stays
    /// usable: the next call reads on after it (unless the reader was told to skip bad rows,
    /// then it skips and counts them in [`TakeReader::rows_rejected`] instead). Other errors end
    /// the take.
    fn read_frame(&mut self, frame: &mut TakeFrame) -> Result<bool, ImportError>;

    /// Rows (TSV) or frames (C3D) skipped as malformed so far (only when skipping bad rows).
    fn rows_rejected(&self) -> u64;

    /// Messages of the rows skipped since the last call (at most [`MAX_KEPT_ROW_ERRORS`] are
    /// kept between calls; [`TakeReader::rows_rejected`] counts them all).
    fn drain_row_errors(&mut self) -> Vec<RowError>;
}

/// How many skipped-row messages a reader keeps until they are drained.
pub const MAX_KEPT_ROW_ERRORS: usize = 100;

/// A malformed row (TSV) or frame (C3D): where it is and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct RowError {
    /// 1-based line of the TSV file, or for C3D the 1-based index of the frame in the file.
    pub line: u64,
    /// 1-based column (TSV field) that is wrong, when one is.
    pub column: Option<usize>,
    /// Name of that column (e.g. `hand_top Y`), when known.
    pub column_name: Option<String>,
    /// What is wrong.
    pub message: String,
    /// `true` for C3D (then `line` counts frames).
    pub is_frame: bool,
}

impl fmt::Display for RowError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_frame {
            write!(f, "frame {}", self.line)?;
        } else {
            write!(f, "line {}", self.line)?;
        }
        if let Some(c) = self.column {
            write!(f, ", column {c}")?;
            if let Some(name) = &self.column_name {
                write!(f, " ({name})")?;
            }
        }
        write!(f, ": {}", self.message)
    }
}

/// Why an import stopped, or why one row was rejected.
#[derive(Debug)]
pub enum ImportError {
    /// Reading or writing failed.
    Io(io::Error),
    /// The file's header or parameters are unusable; the take cannot be read.
    Format(String),
    /// One row or frame is malformed; the reader can go on after it.
    Row(RowError),
    /// The conversion options do not fit the file (unknown label, too few target markers, ...).
    Options(String),
}

impl fmt::Display for ImportError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ImportError::Io(e) => write!(f, "{e}"),
            ImportError::Format(m) | ImportError::Options(m) => f.write_str(m),
            ImportError::Row(r) => write!(f, "{r}"),
        }
    }
}

impl std::error::Error for ImportError {}

impl From<io::Error> for ImportError {
    fn from(e: io::Error) -> Self {
        ImportError::Io(e)
    }
}

/// Keeps the messages of skipped rows, bounded, with the count of all of them.
#[derive(Debug, Default)]
pub(crate) struct RejectedRows {
    pub(crate) count: u64,
    pub(crate) kept: Vec<RowError>,
}

impl RejectedRows {
    pub(crate) fn push(&mut self, e: RowError) {
        self.count += 1;
        if self.kept.len() < MAX_KEPT_ROW_ERRORS {
            self.kept.push(e);
        }
    }

    pub(crate) fn drain(&mut self) -> Vec<RowError> {
        std::mem::take(&mut self.kept)
    }
}
