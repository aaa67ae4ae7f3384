//! Qualisys Track Manager TSV export (3D data), read as a stream of rows.
//!
//! The file is tab-separated text (tabs shown as two spaces):
//!
//! ```text
//! NO_OF_FRAMES  6000
//! NO_OF_CAMERAS  7
//! NO_OF_MARKERS  21
//! FREQUENCY  100
//! ...  (more KEY value lines)
//! MARKER_NAMES  hand_top  hand_left  ...
//! Frame  Time  hand_top X  hand_top Y  hand_top Z  hand_left X  ...
//! 1  0.00000  110.406  135.075  460.584  62.382  ...
//! ```
//!
//! - Header lines are `KEY<TAB>value…` up to the column-header line (first field `Frame`) or,
//!   in exports without one, up to the first line whose first field is a number. `MARKER_NAMES`
//!   is required; `NO_OF_FRAMES`, `NO_OF_MARKERS` and `FREQUENCY` are read when present
//!   (`NO_OF_MARKERS` must then match the number of names). Other keys are kept as text.
//! - With a column header, the columns are found by name: `Frame`, `Time` and
//!   `<marker> X`, `<marker> Y`, `<marker> Z` for every marker of `MARKER_NAMES`; other columns
//!   are ignored. Without one, a row is either `Frame Time` then X Y Z per marker, or only the
//!   X Y Z triples (then the frame number counts rows from 1 and the time is
//!   `(frame − 1) / FREQUENCY`).
//! - A marker whose three coordinates are `nan` (any case) or empty was not seen in that row.
//!   A marker with some coordinates missing and others present is a malformed row.
//! - Lines end in LF or CR LF; one trailing tab is accepted. A row with the wrong number of
//!   fields, a field that is not a number, an infinite value, a line over 1 MiB or bytes that
//!   are not UTF-8 is a malformed row: [`ImportError::Row`] names the line and the column, and
//!   the next row is read on the next call (or, with [`QualisysTsv::set_skip_bad_rows`], the row
//!   is skipped and counted).
//! - Memory: one line at a time, whatever the file's length.

use crate::take::{ImportError, RejectedRows, RowError, TakeFrame, TakeReader};
use glam::DVec3;
use std::io::BufRead;

/// Longest line read, in bytes (a longer line is a malformed row).
pub const MAX_LINE_LEN: usize = 1 << 20;

/// Header lines read before giving up on finding the data.
const MAX_HEADER_LINES: u64 = 10_000;

/// The header of a Qualisys TSV file.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TsvHeader {
    /// `NO_OF_FRAMES`.
    pub frames: Option<u64>,
    /// `FREQUENCY` in Hz.
    pub frequency_hz: Option<f64>,
    /// `MARKER_NAMES`, in file order.
    pub marker_names: Vec<String>,
    /// Every `KEY value…` line as read (key, the rest of the line with tabs kept).
    pub fields: Vec<(String, String)>,
}

/// Where the values of a row are.
#[derive(Clone, Debug)]
struct Layout {
    /// Number of fields of a row.
    fields: usize,
    frame: Option<usize>,
    time: Option<usize>,
    /// Field index of X, Y, Z per marker.
    xyz: Vec<[usize; 3]>,
    /// Column names, for messages.
    names: Vec<String>,
}

/// Streaming reader of a Qualisys TSV export; see the [module docs](self) for the format.
///
/// ```
/// use fingertrack_import::{QualisysTsv, TakeFrame, TakeReader};
/// let file = "NO_OF_FRAMES\t2\nFREQUENCY\t100\nMARKER_NAMES\ta\tb\n\
///             Frame\tTime\ta X\ta Y\ta Z\tb X\tb Y\tb Z\n\
///             1\t0.000\t1\t2\t3\tnan\tnan\tnan\n\
///             2\t0.010\t1.5\t2\t3\t4\t5\t6\n";
/// let mut tsv = QualisysTsv::new(file.as_bytes()).unwrap();
/// assert_eq!(tsv.labels(), ["a", "b"]);
/// let mut frame = TakeFrame::default();
/// assert!(tsv.read_frame(&mut frame).unwrap());
/// assert_eq!((frame.number, frame.time), (1, 0.0));
/// assert_eq!(frame.positions[0].unwrap().to_array(), [1.0, 2.0, 3.0]);
/// assert_eq!(frame.positions[1], None);
/// assert!(tsv.read_frame(&mut frame).unwrap());
/// assert!(!tsv.read_frame(&mut frame).unwrap());
/// ```
pub struct QualisysTsv<R: BufRead> {
    inner: R,
    header: TsvHeader,
    layout: Option<Layout>,
    /// Line number of the last line read (1-based).
    line_no: u64,
    line: Vec<u8>,
    /// A data row read while looking for the end of the header.
    pending: Option<(u64, Vec<u8>)>,
    rows: u64,
    skip_bad_rows: bool,
    rejected: RejectedRows,
    done: bool,
}

impl<R: BufRead> QualisysTsv<R> {
    /// Reads the header. Errors: I/O, or [`ImportError::Format`] for a header that is unusable
    /// (no `MARKER_NAMES`, a column header missing a marker's X/Y/Z, counts that disagree).
    pub fn new(inner: R) -> Result<Self, ImportError> {
        let mut tsv = QualisysTsv {
            inner,
            header: TsvHeader::default(),
            layout: None,
            line_no: 0,
            line: Vec::new(),
            pending: None,
            rows: 0,
            skip_bad_rows: false,
            rejected: RejectedRows::default(),
            done: false,
        };
        tsv.read_header()?;
        Ok(tsv)
    }

    /// The parsed header.
    pub fn header(&self) -> &TsvHeader {
        &self.header
    }

    /// Skip malformed rows (counting them and keeping their messages) instead of returning
    /// them as errors.
    pub fn set_skip_bad_rows(&mut self, skip: bool) {
        self.skip_bad_rows = skip;
    }

    /// Reads one line into `self.line` (without the line break): `None` at the end, `Some(false)`
    /// for a line longer than [`MAX_LINE_LEN`] (consumed, not kept).
    fn next_line(&mut self) -> Result<Option<bool>, ImportError> {
        self.line.clear();
        let mut too_long = false;
        loop {
            let buf = match self.inner.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e.into()),
            };
            if buf.is_empty() {
                if self.line.is_empty() && !too_long {
                    return Ok(None);
                }
                break;
            }
            let (take, end) = match buf.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (buf.len(), false),
            };
            let room = MAX_LINE_LEN.saturating_sub(self.line.len());
            if take > room {
                too_long = true;
            } else {
                self.line.extend_from_slice(&buf[..take]);
            }
            self.inner.consume(take);
            if end {
                break;
            }
        }
        self.line_no += 1;
        while matches!(self.line.last(), Some(b'\n' | b'\r')) {
            self.line.pop();
        }
        Ok(Some(!too_long))
    }

    fn read_header(&mut self) -> Result<(), ImportError> {
        let mut names_line = None;
        let mut markers_declared: Option<u64> = None;
        loop {
            if self.line_no >= MAX_HEADER_LINES {
                return Err(ImportError::Format(format!(
                    "no data after {MAX_HEADER_LINES} header lines: not a Qualisys TSV export?"
                )));
            }
            let ok = match self.next_line()? {
                None => break,
                Some(ok) => ok,
            };
            let line_no = self.line_no;
            let text = match (ok, std::str::from_utf8(&self.line)) {
                (true, Ok(t)) => t,
                _ => {
                    return Err(ImportError::Format(format!(
                        "header line {line_no}: not UTF-8 text or longer than {MAX_LINE_LEN} bytes"
                    )));
                }
            };
            if text.trim().is_empty() {
                continue;
            }
            let mut fields = text.split('\t');
            let key = fields.next().unwrap_or("").trim();
            if key == "Frame" {
                let cols: Vec<String> = text.split('\t').map(|s| s.trim().to_string()).collect();
                self.layout = Some(self.named_layout(cols, line_no)?);
                break;
            }
            if key.parse::<f64>().is_ok() {
                // Data without a column-header line.
                self.pending = Some((line_no, self.line.clone()));
                let n = text.trim_end_matches('\t').split('\t').count();
                self.layout = Some(self.positional_layout(n, line_no)?);
                break;
            }
            let rest: Vec<&str> = fields.collect();
            let value = rest.first().map(|s| s.trim()).unwrap_or("");
            let bad = |what: &str| {
                ImportError::Format(format!("header line {line_no}: {key} {value:?} is not {what}"))
            };
            match key {
                "NO_OF_FRAMES" => {
                    self.header.frames = Some(value.parse().map_err(|_| bad("a frame count"))?)
                }
                "NO_OF_MARKERS" => {
                    markers_declared = Some(value.parse().map_err(|_| bad("a marker count"))?)
                }
                "FREQUENCY" => {
                    let f: f64 = value.parse().map_err(|_| bad("a frequency in Hz"))?;
                    if !(f.is_finite() && f > 0.0) {
                        return Err(bad("a positive frequency in Hz"));
                    }
                    self.header.frequency_hz = Some(f);
                }
                "MARKER_NAMES" => {
                    let mut names: Vec<String> = rest.iter().map(|s| s.trim().to_string()).collect();
                    while names.last().is_some_and(|s| s.is_empty()) {
                        names.pop();
                    }
                    if let Some(i) = names.iter().position(|s| s.is_empty()) {
                        return Err(ImportError::Format(format!(
                            "header line {line_no}: MARKER_NAMES has an empty name (field {})",
                            i + 2
                        )));
                    }
                    for (i, n) in names.iter().enumerate() {
                        if names[..i].contains(n) {
                            return Err(ImportError::Format(format!(
                                "header line {line_no}: MARKER_NAMES has {n:?} twice"
                            )));
                        }
                    }
                    self.header.marker_names = names;
                    names_line = Some(line_no);
                }
                _ => {}
            }
            self.header.fields.push((key.to_string(), rest.join("\t")));
        }
        if names_line.is_none() {
            return Err(ImportError::Format(
                "no MARKER_NAMES line in the header: not a Qualisys TSV export of 3D data?".into(),
            ));
        }
        if let Some(n) = markers_declared
            && n != self.header.marker_names.len() as u64
        {
            return Err(ImportError::Format(format!(
                "NO_OF_MARKERS is {n} but MARKER_NAMES lists {} names",
                self.header.marker_names.len()
            )));
        }
        if self.layout.is_none() {
            // Header only: a take without frames.
            self.done = true;
        }
        Ok(())
    }

    fn named_layout(&self, cols: Vec<String>, line_no: u64) -> Result<Layout, ImportError> {
        let find = |name: &str| cols.iter().position(|c| c == name);
        let mut xyz = Vec::with_capacity(self.header.marker_names.len());
        for m in &self.header.marker_names {
            let mut idx = [0; 3];
            for (k, axis) in ["X", "Y", "Z"].iter().enumerate() {
                idx[k] = find(&format!("{m} {axis}")).ok_or_else(|| {
                    ImportError::Format(format!(
                        "column header (line {line_no}) has no column \"{m} {axis}\" for marker {m:?} of MARKER_NAMES"
                    ))
                })?;
            }
            xyz.push(idx);
        }
        let mut fields = cols.len();
        if cols.last().is_some_and(|c| c.is_empty()) {
            fields -= 1;
        }
        Ok(Layout { fields, frame: find("Frame"), time: find("Time"), xyz, names: cols })
    }

    fn positional_layout(&self, n: usize, line_no: u64) -> Result<Layout, ImportError> {
        let m = self.header.marker_names.len();
        let offset = if n == 3 * m + 2 {
            2
        } else if n == 3 * m {
            0
        } else {
            return Err(ImportError::Format(format!(
                "line {line_no}: {n} fields; with {m} markers and no column header a row must have {} (Frame, Time, X Y Z per marker) or {} (X Y Z per marker)",
                3 * m + 2,
                3 * m
            )));
        };
        if offset == 0 && self.header.frequency_hz.is_none() {
            return Err(ImportError::Format(
                "rows have no Time column and the header has no FREQUENCY: cannot time the frames".into(),
            ));
        }
        let mut names = Vec::new();
        if offset == 2 {
            names.push("Frame".to_string());
            names.push("Time".to_string());
        }
        for name in &self.header.marker_names {
            for axis in ["X", "Y", "Z"] {
                names.push(format!("{name} {axis}"));
            }
        }
        Ok(Layout {
            fields: n,
            frame: (offset == 2).then_some(0),
            time: (offset == 2).then_some(1),
            xyz: (0..m).map(|i| [offset + 3 * i, offset + 3 * i + 1, offset + 3 * i + 2]).collect(),
            names,
        })
    }

    /// Parses the row in `bytes` (line `line_no`) into `frame`.
    fn parse_row(&self, line_no: u64, bytes: &[u8], frame: &mut TakeFrame, row_index: u64) -> Result<(), RowError> {
        let Some(layout) = &self.layout else {
            return Err(row_error(line_no, None, None, "no column layout".into()));
        };
        let col_name = |i: usize| layout.names.get(i).cloned();
        let text = std::str::from_utf8(bytes).map_err(|e| {
            row_error(line_no, None, None, format!("not UTF-8 text (byte {})", e.valid_up_to() + 1))
        })?;
        let mut fields: Vec<&str> = text.split('\t').collect();
        if fields.len() == layout.fields + 1 && fields.last().is_some_and(|f| f.trim().is_empty()) {
            fields.pop();
        }
        if fields.len() != layout.fields {
            return Err(row_error(
                line_no,
                None,
                None,
                format!("{} fields, expected {}", fields.len(), layout.fields),
            ));
        }
        let number = |i: usize| -> Result<Option<f64>, RowError> {
            let s = fields[i].trim();
            if s.is_empty() || s.eq_ignore_ascii_case("nan") || s.eq_ignore_ascii_case("-nan") {
                return Ok(None);
            }
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(row_error(line_no, Some(i + 1), col_name(i), format!("{s:?} is not a number"))),
            }
        };
        frame.number = match layout.frame {
            Some(i) => {
                let s = fields[i].trim();
                s.parse::<u64>().map_err(|_| {
                    row_error(line_no, Some(i + 1), col_name(i), format!("{s:?} is not a frame number"))
                })?
            }
            None => row_index + 1,
        };
        frame.time = match layout.time {
            Some(i) => number(i)?.ok_or_else(|| {
                row_error(line_no, Some(i + 1), col_name(i), "no time".into())
            })?,
            // positional_layout made sure FREQUENCY is there.
            None => (frame.number as f64 - 1.0) / self.header.frequency_hz.unwrap_or(1.0),
        };
        frame.positions.clear();
        for idx in &layout.xyz {
            let v = [number(idx[0])?, number(idx[1])?, number(idx[2])?];
            match v {
                [Some(x), Some(y), Some(z)] => frame.positions.push(Some(DVec3::new(x, y, z))),
                [None, None, None] => frame.positions.push(None),
                _ => {
                    let i = idx[v.iter().position(|c| c.is_none()).unwrap_or(0)];
                    return Err(row_error(
                        line_no,
                        Some(i + 1),
                        col_name(i),
                        "missing while the marker's other coordinates are present".into(),
                    ));
                }
            }
        }
        Ok(())
    }
}

fn row_error(line: u64, column: Option<usize>, column_name: Option<String>, message: String) -> RowError {
    RowError { line, column, column_name, message, is_frame: false }
}

impl<R: BufRead> TakeReader for QualisysTsv<R> {
    fn labels(&self) -> &[String] {
        &self.header.marker_names
    }

    fn rate_hz(&self) -> Option<f64> {
        self.header.frequency_hz
    }

    fn declared_frames(&self) -> Option<u64> {
        self.header.frames
    }

    fn read_frame(&mut self, frame: &mut TakeFrame) -> Result<bool, ImportError> {
        loop {
            if self.done {
                return Ok(false);
            }
            let result = if let Some((line_no, bytes)) = self.pending.take() {
                self.parse_row(line_no, &bytes, frame, self.rows)
            } else {
                match self.next_line()? {
                    None => {
                        self.done = true;
                        return Ok(false);
                    }
                    Some(false) => Err(row_error(self.line_no, None, None, format!("longer than {MAX_LINE_LEN} bytes"))),
                    Some(true) if self.line.iter().all(|b| b.is_ascii_whitespace()) => continue,
                    Some(true) => {
                        let line = std::mem::take(&mut self.line);
                        let r = self.parse_row(self.line_no, &line, frame, self.rows);
                        self.line = line;
                        r
                    }
                }
            };
            self.rows += 1;
            match result {
                Ok(()) => return Ok(true),
                Err(e) if self.skip_bad_rows => self.rejected.push(e),
                Err(e) => return Err(ImportError::Row(e)),
            }
        }
    }

    fn rows_rejected(&self) -> u64 {
        self.rejected.count
    }

    fn drain_row_errors(&mut self) -> Vec<RowError> {
        self.rejected.drain()
    }
}
