//! Importers for other motion-capture systems: labelled-marker takes (Qualisys TSV, C3D) turned
//! into DTrack recordings (`.dtrack`) that fingertrack calibrates and tracks from.
//!
//! A take has a label per marker; DTrack's stream has a 6-DOF hand target and unlabelled
//! single markers. The conversion ([`Conversion`], [`Converter`]) builds the target from three
//! or more labelled markers on the back of the hand (a best-fit rigid transform per frame,
//! [`fingertrack_fit::fit_rigid`], from the target geometry estimated over the take,
//! [`TargetGeometry`]) and writes the finger markers as `3d` points in shuffled order with their
//! labels dropped. The labels are kept on the side ([`ConvertedFrame::finger_order`], the
//! labels file of [`import_file`]) so that marker identification can be tested against them.
//!
//! - Readers: [`QualisysTsv`] (streaming, one line at a time) and [`C3dReader`] (one frame at a
//!   time), both behind [`TakeReader`]. Malformed rows are errors naming line and column
//!   ([`RowError`]); readers can skip and count them instead.
//! - Units: mm and seconds as in the files; `f64` everywhere.
//! - Nothing panics on input.
//!
//! # Example
//!
//! ```
//! use fingertrack_import::*;
//! // Three target markers (a right triangle) moved by 10 mm along x, a finger marker seen in
//! // the second frame only.
//! let tsv = "MARKER_NAMES\ta\tb\tc\ttip\n\
//!            Frame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\tc X\tc Y\tc Z\ttip X\ttip Y\ttip Z\n\
//!            7\t0.5\t0\t0\t0\t30\t0\t0\t0\t40\t0\tnan\tnan\tnan\n\
//!            8\t0.6\t10\t0\t0\t40\t0\t0\t10\t40\t0\t5\t6\t7\n";
//! let conversion = Conversion {
//!     target_markers: vec!["a".into(), "b".into(), "c".into()],
//!     finger_markers: vec![("tip".into(), "index".into())],
//!     ..Conversion::default()
//! };
//! let mut take = QualisysTsv::new(tsv.as_bytes())?;
//! let geometry = estimate_target_geometry(&mut take, &conversion)?;
//! let mut take = QualisysTsv::new(tsv.as_bytes())?;
//! let mut converter = Converter::new(conversion.clone(), take.labels(), geometry)?;
//! let (mut frame, mut out) = (TakeFrame::default(), ConvertedFrame::default());
//! take.read_frame(&mut frame)?;
//! converter.convert(&frame, &mut out);
//! let first = out.frame.bodies[0];
//! take.read_frame(&mut frame)?;
//! converter.convert(&frame, &mut out);
//! let second = out.frame.bodies[0];
//! assert_eq!((out.frame.number, out.frame.ts), (8, Some(0.6)));
//! assert!((second.position[0] - first.position[0] - 10.0).abs() < 1e-9);
//! assert_eq!(out.frame.markers[0].position, [5.0, 6.0, 7.0]);
//! assert_eq!(out.label(&conversion, 0), Some("index"));
//! # Ok::<(), ImportError>(())
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod c3d;
pub mod c3d_write;
pub mod convert;
pub mod qualisys;
pub mod take;

pub use c3d::{C3dInfo, C3dParameter, C3dReader};
pub use c3d_write::{C3dLayout, C3dWriteError};
pub use convert::*;
pub use qualisys::{QualisysTsv, TsvHeader};
pub use take::*;

use std::fs::File;
use std::io::{self, BufReader, Write};
use std::path::Path;

/// The file formats read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TakeFormat {
    /// Qualisys Track Manager TSV export ([`QualisysTsv`]).
    QualisysTsv,
    /// C3D ([`C3dReader`]).
    C3d,
}

/// Opens a take file. With `skip_bad_rows`, malformed rows are skipped and counted
/// ([`TakeReader::rows_rejected`]) instead of returned as errors.
pub fn open_take(path: &Path, format: TakeFormat, skip_bad_rows: bool) -> Result<Box<dyn TakeReader>, ImportError> {
    let file = File::open(path).map_err(|e| io::Error::new(e.kind(), format!("cannot open {}: {e}", path.display())))?;
    let reader = BufReader::with_capacity(1 << 16, file);
    let context = |e: ImportError| match e {
        ImportError::Format(m) => ImportError::Format(format!("{}: {m}", path.display())),
        other => other,
    };
    Ok(match format {
        TakeFormat::QualisysTsv => {
            let mut r = QualisysTsv::new(reader).map_err(context)?;
            r.set_skip_bad_rows(skip_bad_rows);
            Box::new(r)
        }
        TakeFormat::C3d => {
            let mut r = C3dReader::new(reader).map_err(context)?;
            r.set_skip_bad_rows(skip_bad_rows);
            Box::new(r)
        }
    })
}

/// Appends one line of the labels file: the frame number, then the label of each `3d` point of
/// the frame in written order, tab separated (a frame without points has the number alone).
pub fn write_labels_line(out: &mut Vec<u8>, converted: &ConvertedFrame, conversion: &Conversion) {
    out.extend_from_slice(converted.frame.number.to_string().as_bytes());
    for i in 0..converted.finger_order.len() {
        out.push(b'\t');
        out.extend_from_slice(converted.label(conversion, i).unwrap_or("?").as_bytes());
    }
    out.push(b'\n');
}

/// First line of the labels file.
pub const LABELS_HEADER: &str = "# frame, then the label of each 3d point of that datagram in order\n";

/// What an import did.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportSummary {
    /// Counts of the conversion.
    pub counts: ConversionCounts,
    /// Malformed rows (TSV) or frames (C3D) skipped.
    pub rows_rejected: u64,
    /// The target geometry used.
    pub geometry: TargetGeometry,
    /// Frames the file declares, when it does.
    pub declared_frames: Option<u64>,
}

/// Converts a take file into a DTrack recording, streaming: a first pass estimates the target
/// geometry ([`estimate_target_geometry`]), a second converts each frame and writes its
/// datagram to `out` (and, when given, its line to `labels`, see [`write_labels_line`]).
///
/// Malformed rows are skipped, counted and handed to `on_bad_row` (in the second pass) when
/// `skip_bad_rows`; otherwise the first one ends the import with its error.
pub fn import_file(
    path: &Path,
    format: TakeFormat,
    conversion: &Conversion,
    skip_bad_rows: bool,
    out: &mut dyn Write,
    mut labels: Option<&mut dyn Write>,
    on_bad_row: &mut dyn FnMut(&RowError),
) -> Result<ImportSummary, ImportError> {
    let geometry = {
        let mut take = open_take(path, format, skip_bad_rows)?;
        estimate_target_geometry(take.as_mut(), conversion)?
    };
    let mut take = open_take(path, format, skip_bad_rows)?;
    let mut converter = Converter::new(conversion.clone(), take.labels(), geometry)?;
    if let Some(l) = labels.as_mut() {
        l.write_all(LABELS_HEADER.as_bytes())?;
    }
    let mut frame = TakeFrame::default();
    let mut converted = ConvertedFrame::default();
    let mut bytes = Vec::new();
    let mut label_bytes = Vec::new();
    loop {
        let more = take.read_frame(&mut frame)?;
        for e in take.drain_row_errors() {
            on_bad_row(&e);
        }
        if !more {
            break;
        }
        converter.convert(&frame, &mut converted);
        bytes.clear();
        fingertrack_dtrack::write_frame(&mut bytes, &converted.frame);
        out.write_all(&bytes)?;
        if let Some(l) = labels.as_mut() {
            label_bytes.clear();
            write_labels_line(&mut label_bytes, &converted, conversion);
            l.write_all(&label_bytes)?;
        }
    }
    out.flush()?;
    if let Some(l) = labels.as_mut() {
        l.flush()?;
    }
    Ok(ImportSummary {
        counts: converter.counts().clone(),
        rows_rejected: take.rows_rejected(),
        geometry: converter.geometry().clone(),
        declared_frames: take.declared_frames(),
    })
}

/// A whole converted take in memory (for tests and small takes: about 1 KB per frame).
#[derive(Clone, Debug)]
pub struct ImportedTake {
    /// Every converted frame, in file order: the DTrack frame, the labelled finger positions
    /// and the target pose.
    pub frames: Vec<ConvertedFrame>,
    /// What the import did.
    pub summary: ImportSummary,
}

/// Reads and converts a whole take into memory, skipping malformed rows (counted in the
/// summary). Gives the labelled finger positions and the target pose of every frame, e.g. to
/// build a hand profile from the labelled tips ([`TargetPose::to_target`]).
pub fn convert_file(path: &Path, format: TakeFormat, conversion: &Conversion) -> Result<ImportedTake, ImportError> {
    let geometry = {
        let mut take = open_take(path, format, true)?;
        estimate_target_geometry(take.as_mut(), conversion)?
    };
    let mut take = open_take(path, format, true)?;
    let mut converter = Converter::new(conversion.clone(), take.labels(), geometry)?;
    let mut frame = TakeFrame::default();
    let mut frames = Vec::new();
    while take.read_frame(&mut frame)? {
        let mut converted = ConvertedFrame::default();
        converter.convert(&frame, &mut converted);
        frames.push(converted);
    }
    Ok(ImportedTake {
        frames,
        summary: ImportSummary {
            counts: converter.counts().clone(),
            rows_rejected: take.rows_rejected(),
            geometry: converter.geometry().clone(),
            declared_frames: take.declared_frames(),
        },
    })
}
