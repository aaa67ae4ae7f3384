//! Reader of one DTrack ASCII datagram.
//!
//! Reader rules (see [`parse_datagram`]): only the bytes given are read, any run of CR/LF is one
//! line break, blocks are read within their line only, repeated spaces are accepted, and a line
//! that does not parse is rejected as a whole and reported, never read as zeros.

use std::fmt;

use crate::frame::{Body, Frame, Marker, Ts2};
use crate::number::{NumberError, parse_f64_checked, parse_u64};

/// Longest line accepted, in bytes (without its line break). Longer known lines are rejected
/// with [`Problem::TooLong`].
pub const MAX_LINE_LEN: usize = 65536;

/// The line types this crate knows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineType {
    /// `fr <uint>`: frame counter.
    Fr,
    /// `ts <seconds>`: timestamp.
    Ts,
    /// `ts2 <unix s> <µs> <latency µs>`: extended timestamp.
    Ts2,
    /// `6dcal <n>`: number of calibrated bodies.
    SixDCal,
    /// `6d <n> [id qu][x y z][b0 … b8] …`: standard bodies.
    SixD,
    /// `3d <n> [id qu][x y z] …`: single markers.
    ThreeD,
    /// `gl <n> …`: finger-tracking hands.
    Gl,
    /// `glcal <n>`: number of calibrated hands.
    GlCal,
}

impl LineType {
    /// The line's identifier as written on the wire (`"6dcal"`, `"3d"`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            LineType::Fr => "fr",
            LineType::Ts => "ts",
            LineType::Ts2 => "ts2",
            LineType::SixDCal => "6dcal",
            LineType::SixD => "6d",
            LineType::ThreeD => "3d",
            LineType::Gl => "gl",
            LineType::GlCal => "glcal",
        }
    }

    /// The line type of an identifier (the line's first token); `None` if unknown.
    pub fn from_identifier(ident: &[u8]) -> Option<LineType> {
        Some(match ident {
            b"fr" => LineType::Fr,
            b"ts" => LineType::Ts,
            b"ts2" => LineType::Ts2,
            b"6dcal" => LineType::SixDCal,
            b"6d" => LineType::SixD,
            b"3d" => LineType::ThreeD,
            b"gl" => LineType::Gl,
            b"glcal" => LineType::GlCal,
            _ => return None,
        })
    }
}

impl fmt::Display for LineType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Why a line was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Problem {
    /// A token is not a number of the kind needed there (e.g. `abc`, `1.5` for an id, `-1` for a
    /// count, a value out of range for its field).
    BadNumber,
    /// A number is `nan`, `inf`/`infinity` or overflows (`1e999`).
    NonFinite,
    /// A block `[...]` closes before all its numbers; for a line without blocks (`fr`, `ts`,
    /// `ts2`, `6dcal`, or the count of `6d`/`3d`/`gl`): a field is missing.
    ShortBlock,
    /// The number of items (bodies, markers, hands) differs from the announced count, either
    /// fewer or more.
    WrongCount,
    /// An item lacks one of its blocks (the line ends after `[id qu]` of a `6d` body, ...).
    MissingBlock,
    /// Malformed block structure: a block not closed within its line (e.g. continuing on the next
    /// line), a stray `[` or `]`, or junk where a block should start.
    BadBlock,
    /// Something other than spaces after the last field or block.
    TrailingJunk,
    /// The line holds a byte outside ASCII.
    NotAscii,
    /// The line is longer than [`MAX_LINE_LEN`] bytes.
    TooLong,
}

impl Problem {
    /// A short lower-case description, as used by `Display`.
    pub fn as_str(self) -> &'static str {
        match self {
            Problem::BadNumber => "bad number",
            Problem::NonFinite => "non-finite number",
            Problem::ShortBlock => "short block",
            Problem::WrongCount => "wrong count",
            Problem::MissingBlock => "missing block",
            Problem::BadBlock => "bad block",
            Problem::TrailingJunk => "trailing junk",
            Problem::NotAscii => "non-ASCII byte",
            Problem::TooLong => "line too long",
        }
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A rejected line of a datagram.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LineError {
    /// 1-based line number in the datagram (a run of CR/LF counts as one break).
    pub line: u32,
    /// The type of the line (always `Some` for lines rejected by this crate's readers: unknown
    /// lines are ignored, not rejected).
    pub line_type: Option<LineType>,
    /// What is wrong with it.
    pub problem: Problem,
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line_type {
            Some(t) => write!(f, "line {} ({}): {}", self.line, t, self.problem),
            None => write!(f, "line {}: {}", self.line, self.problem),
        }
    }
}

impl std::error::Error for LineError {}

/// A datagram that cannot be used at all.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DatagramError {
    /// The first non-empty line is not an `fr` line.
    MissingFrameLine,
    /// The first line is an `fr` line that does not parse (e.g. `fr -1`).
    BadFrameLine(Problem),
    /// No line at all (nothing but line breaks and spaces).
    Empty,
}

impl fmt::Display for DatagramError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DatagramError::MissingFrameLine => {
                f.write_str("datagram does not begin with an 'fr' line")
            }
            DatagramError::BadFrameLine(p) => write!(f, "bad 'fr' line: {p}"),
            DatagramError::Empty => f.write_str("empty datagram"),
        }
    }
}

impl std::error::Error for DatagramError {}

/// What happened to the lines of a datagram that was read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ParseReport {
    /// Known lines that did not parse and were skipped.
    pub lines_rejected: u32,
    /// The first of them.
    pub first_error: Option<LineError>,
    /// Lines of unknown type (ignored by the rules, not an error).
    pub lines_ignored: u32,
}

impl ParseReport {
    /// No line was rejected.
    pub fn is_clean(&self) -> bool {
        self.lines_rejected == 0
    }

    fn reject(&mut self, line: u32, line_type: LineType, problem: Problem) {
        self.lines_rejected = self.lines_rejected.saturating_add(1);
        if self.first_error.is_none() {
            self.first_error = Some(LineError {
                line,
                line_type: Some(line_type),
                problem,
            });
        }
    }
}

/// Parse one datagram (exactly these bytes) into `frame`, which is cleared first.
///
/// - The first non-empty line must be `fr <uint>`; otherwise the datagram is unusable and an
///   error is returned ([`DatagramError::MissingFrameLine`], [`DatagramError::BadFrameLine`],
///   [`DatagramError::Empty`]), with `frame` left cleared.
/// - Any run of CR/LF is one line break; lines holding only spaces are skipped (they still count
///   in the line numbers).
/// - Unknown line types (and `gl`/`glcal`, which have no place in a [`Frame`]) are ignored and
///   counted in [`ParseReport::lines_ignored`].
/// - A known line that does not parse (short block, wrong count, non-number, NaN/inf, a block
///   spanning lines, junk after the last block, a line over [`MAX_LINE_LEN`] bytes, non-ASCII
///   bytes) is rejected as a whole: none of its data stays in `frame` (a bad `3d` line leaves
///   `frame.markers` as it was before that line, i.e. empty unless an earlier `3d` line was
///   good). It is counted, the first one is kept in [`ParseReport::first_error`], and parsing
///   goes on with the next line.
/// - Extra numbers at the end of any block are accepted and ignored (DTrack2 writes Euler angles
///   after x y z in `6d`); they must still be finite numbers.
/// - Repeated spaces are accepted anywhere between tokens and blocks.
/// - A line type given twice: the later (good) one wins, and that is not an error. This holds for
///   a second `fr` line too.
/// - `6d` bodies with quality < 0 are kept (callers treat them as not tracked).
///
/// One forward pass over the bytes (each line's end is found, then the line is read; nothing is
/// copied or tokenised into buffers), no allocation once `frame`'s vectors have the capacity
/// needed. Never panics.
///
/// ```
/// use fingertrack_dtrack::{Frame, Problem, parse_datagram};
/// let mut frame = Frame::default();
/// let report = parse_datagram(b"fr 7\r\n3d 2 [1 1.0][1 2 3]\r\n6dcal x\r\n", &mut frame).unwrap();
/// assert_eq!(frame.number, 7);
/// assert_eq!(frame.markers.len(), 0); // "3d 2" announces two markers but has one: rejected
/// assert_eq!(report.lines_rejected, 2);
/// assert_eq!(report.first_error.unwrap().problem, Problem::WrongCount);
/// assert_eq!(report.first_error.unwrap().to_string(), "line 2 (3d): wrong count");
/// ```
pub fn parse_datagram(bytes: &[u8], frame: &mut Frame) -> Result<ParseReport, DatagramError> {
    frame.clear();
    let result = drive(
        bytes,
        |t| !matches!(t, LineType::Gl | LineType::GlCal),
        |t, cur| parse_frame_line(t, cur, frame),
    );
    if result.is_err() {
        frame.clear();
    }
    result
}

fn parse_frame_line(t: LineType, cur: &mut Cursor<'_>, frame: &mut Frame) -> Result<(), Problem> {
    match t {
        LineType::Fr => frame.number = cur.only_u64()?,
        LineType::Ts => frame.ts = Some(cur.only_f64()?),
        LineType::Ts2 => {
            let seconds = cur.plain_u64()?;
            let micros = cur.plain_u32()?;
            let latency_us = cur.plain_u64()?;
            cur.end()?;
            frame.ts2 = Some(Ts2 {
                seconds,
                micros,
                latency_us,
            });
        }
        LineType::SixDCal => frame.bodies_calibrated = Some(cur.only_u32()?),
        LineType::SixD => replace_items(&mut frame.bodies, cur, read_bodies)?,
        LineType::ThreeD => replace_items(&mut frame.markers, cur, read_markers)?,
        // Not passed in by `parse_datagram`; harmless if they were.
        LineType::Gl | LineType::GlCal => {}
    }
    Ok(())
}

/// Read a line's items behind the items already in `items`; on success they replace the old
/// ones (the later line wins), on failure they are dropped (the old ones stay). No allocation
/// beyond the vector's growth.
pub(crate) fn replace_items<T>(
    items: &mut Vec<T>,
    cur: &mut Cursor<'_>,
    read: impl FnOnce(&mut Cursor<'_>, &mut Vec<T>) -> Result<(), Problem>,
) -> Result<(), Problem> {
    let start = items.len();
    match read(cur, items) {
        Ok(()) => {
            items.drain(..start);
            Ok(())
        }
        Err(p) => {
            items.truncate(start);
            Err(p)
        }
    }
}

fn read_bodies(cur: &mut Cursor<'_>, out: &mut Vec<Body>) -> Result<(), Problem> {
    let n = cur.plain_u64()?;
    let mut i = 0u64;
    while i < n {
        cur.open_block(Problem::WrongCount)?;
        let id = cur.field_u32()?;
        let quality = cur.field_f64()?;
        cur.close_block()?;
        let position = cur.block_f64::<3>(Problem::MissingBlock)?;
        let rotation = cur.block_f64::<9>(Problem::MissingBlock)?;
        out.push(Body {
            id,
            quality,
            position,
            rotation,
        });
        i += 1;
    }
    cur.after_items()
}

fn read_markers(cur: &mut Cursor<'_>, out: &mut Vec<Marker>) -> Result<(), Problem> {
    let n = cur.plain_u64()?;
    let mut i = 0u64;
    while i < n {
        cur.open_block(Problem::WrongCount)?;
        let id = cur.field_u32()?;
        let quality = cur.field_f64()?;
        cur.close_block()?;
        let position = cur.block_f64::<3>(Problem::MissingBlock)?;
        out.push(Marker {
            id,
            quality,
            position,
        });
        i += 1;
    }
    cur.after_items()
}

/// Walk the lines of a datagram: enforce the `fr`-first rule, check length and ASCII of every
/// known line, hand the wanted known lines to `handle`, and count everything else.
pub(crate) fn drive(
    bytes: &[u8],
    wanted: impl Fn(LineType) -> bool,
    mut handle: impl FnMut(LineType, &mut Cursor<'_>) -> Result<(), Problem>,
) -> Result<ParseReport, DatagramError> {
    let mut report = ParseReport::default();
    let mut seen_first = false;
    for line in Lines::new(bytes) {
        let mut cur = Cursor::new(line.text);
        let ident = cur.identifier();
        if ident.is_empty() {
            continue; // only spaces
        }
        let line_type = LineType::from_identifier(ident);
        if !seen_first {
            seen_first = true;
            if line_type != Some(LineType::Fr) {
                return Err(DatagramError::MissingFrameLine);
            }
            line.check()
                .and_then(|()| handle(LineType::Fr, &mut cur))
                .map_err(DatagramError::BadFrameLine)?;
            continue;
        }
        match line_type {
            Some(t) if wanted(t) => {
                if let Err(p) = line.check().and_then(|()| handle(t, &mut cur)) {
                    report.reject(line.number, t, p);
                }
            }
            _ => report.lines_ignored = report.lines_ignored.saturating_add(1),
        }
    }
    if seen_first {
        Ok(report)
    } else {
        Err(DatagramError::Empty)
    }
}

/// One line of a datagram, without its line break.
pub(crate) struct Line<'a> {
    number: u32,
    text: &'a [u8],
    ascii: bool,
}

impl Line<'_> {
    fn check(&self) -> Result<(), Problem> {
        if self.text.len() > MAX_LINE_LEN {
            Err(Problem::TooLong)
        } else if !self.ascii {
            Err(Problem::NotAscii)
        } else {
            Ok(())
        }
    }
}

/// The lines of a datagram: any run of CR/LF is one break.
pub(crate) struct Lines<'a> {
    bytes: &'a [u8],
    pos: usize,
    number: u32,
}

impl<'a> Lines<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Lines {
            bytes,
            pos: 0,
            number: 0,
        }
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = Line<'a>;

    fn next(&mut self) -> Option<Line<'a>> {
        let bytes = self.bytes;
        let mut pos = self.pos;
        while let Some(&b) = bytes.get(pos) {
            if b != b'\r' && b != b'\n' {
                break;
            }
            pos += 1;
        }
        if pos >= bytes.len() {
            self.pos = pos;
            return None;
        }
        let start = pos;
        let mut high = 0u8;
        while let Some(&b) = bytes.get(pos) {
            if b == b'\r' || b == b'\n' {
                break;
            }
            high |= b;
            pos += 1;
        }
        self.pos = pos;
        self.number = self.number.saturating_add(1);
        Some(Line {
            number: self.number,
            text: &bytes[start..pos],
            ascii: high < 0x80,
        })
    }
}

/// A read position within one line (no CR/LF inside).
pub(crate) struct Cursor<'a> {
    s: &'a [u8],
    pos: usize,
}

fn number_problem(e: NumberError) -> Problem {
    match e {
        NumberError::Syntax => Problem::BadNumber,
        NumberError::NonFinite => Problem::NonFinite,
    }
}

impl<'a> Cursor<'a> {
    pub(crate) fn new(s: &'a [u8]) -> Self {
        Cursor { s, pos: 0 }
    }

    fn peek(&self) -> Option<u8> {
        self.s.get(self.pos).copied()
    }

    fn skip_spaces(&mut self) {
        while self.peek() == Some(b' ') {
            self.pos += 1;
        }
    }

    /// The line's first token (after leading spaces), up to the next space.
    pub(crate) fn identifier(&mut self) -> &'a [u8] {
        self.skip_spaces();
        let start = self.pos;
        while let Some(b) = self.peek() {
            if b == b' ' {
                break;
            }
            self.pos += 1;
        }
        &self.s[start..self.pos]
    }

    /// A number token: up to a space, a bracket or the end of the line.
    fn token(&mut self) -> &'a [u8] {
        let start = self.pos;
        while let Some(b) = self.peek() {
            if b == b' ' || b == b'[' || b == b']' {
                break;
            }
            self.pos += 1;
        }
        &self.s[start..self.pos]
    }

    /// Position on the next number token: `open_or_end` is the problem when a block opens or
    /// the line ends instead, `close` when a block closes.
    fn number_token(&mut self, open_or_end: Problem, close: Problem) -> Result<&'a [u8], Problem> {
        self.skip_spaces();
        match self.peek() {
            None | Some(b'[') => Err(open_or_end),
            Some(b']') => Err(close),
            Some(_) => Ok(self.token()),
        }
    }

    /// Position on the next token of a line without blocks.
    fn plain_token(&mut self) -> Result<&'a [u8], Problem> {
        self.number_token(Problem::ShortBlock, Problem::BadBlock)
    }

    pub(crate) fn plain_u64(&mut self) -> Result<u64, Problem> {
        parse_u64(self.plain_token()?).ok_or(Problem::BadNumber)
    }

    pub(crate) fn plain_u32(&mut self) -> Result<u32, Problem> {
        u32::try_from(self.plain_u64()?).map_err(|_| Problem::BadNumber)
    }

    pub(crate) fn plain_f64(&mut self) -> Result<f64, Problem> {
        parse_f64_checked(self.plain_token()?).map_err(number_problem)
    }

    /// A line holding one number after its identifier (`fr`, `ts`, `6dcal`, `glcal`).
    pub(crate) fn only_u64(&mut self) -> Result<u64, Problem> {
        let n = self.plain_u64()?;
        self.end()?;
        Ok(n)
    }

    /// [`Cursor::only_u64`] for a count that must fit 32 bits.
    pub(crate) fn only_u32(&mut self) -> Result<u32, Problem> {
        let n = self.plain_u32()?;
        self.end()?;
        Ok(n)
    }

    /// [`Cursor::only_u64`] for a decimal number.
    pub(crate) fn only_f64(&mut self) -> Result<f64, Problem> {
        let v = self.plain_f64()?;
        self.end()?;
        Ok(v)
    }

    /// Nothing but spaces up to the end of the line.
    pub(crate) fn end(&mut self) -> Result<(), Problem> {
        self.skip_spaces();
        match self.peek() {
            None => Ok(()),
            Some(_) => Err(Problem::TrailingJunk),
        }
    }

    /// After the announced number of items: the end of the line.
    pub(crate) fn after_items(&mut self) -> Result<(), Problem> {
        self.skip_spaces();
        match self.peek() {
            None => Ok(()),
            Some(b'[') => Err(Problem::WrongCount),
            Some(_) => Err(Problem::TrailingJunk),
        }
    }

    /// Open a block; `missing` is the problem if the line has ended instead.
    pub(crate) fn open_block(&mut self, missing: Problem) -> Result<(), Problem> {
        self.skip_spaces();
        match self.peek() {
            None => Err(missing),
            Some(b'[') => {
                self.pos += 1;
                Ok(())
            }
            Some(_) => Err(Problem::BadBlock),
        }
    }

    /// Position on the next number token inside a block.
    fn field_token(&mut self) -> Result<&'a [u8], Problem> {
        self.number_token(Problem::BadBlock, Problem::ShortBlock)
    }

    pub(crate) fn field_f64(&mut self) -> Result<f64, Problem> {
        parse_f64_checked(self.field_token()?).map_err(number_problem)
    }

    pub(crate) fn field_u64(&mut self) -> Result<u64, Problem> {
        parse_u64(self.field_token()?).ok_or(Problem::BadNumber)
    }

    pub(crate) fn field_u32(&mut self) -> Result<u32, Problem> {
        u32::try_from(self.field_u64()?).map_err(|_| Problem::BadNumber)
    }

    /// Skip extra numbers (still checked to be numbers) and close the block.
    pub(crate) fn close_block(&mut self) -> Result<(), Problem> {
        loop {
            self.skip_spaces();
            match self.peek() {
                None | Some(b'[') => return Err(Problem::BadBlock),
                Some(b']') => {
                    self.pos += 1;
                    return Ok(());
                }
                Some(_) => {
                    parse_f64_checked(self.token()).map_err(number_problem)?;
                }
            }
        }
    }

    /// A whole block of `N` (or more) floating-point numbers.
    pub(crate) fn block_f64<const N: usize>(
        &mut self,
        missing: Problem,
    ) -> Result<[f64; N], Problem> {
        self.open_block(missing)?;
        let mut v = [0.0; N];
        for x in &mut v {
            *x = self.field_f64()?;
        }
        self.close_block()?;
        Ok(v)
    }
}
