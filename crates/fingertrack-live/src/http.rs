//! A small HTTP/1.1 request reader with hard limits, for the viewer's page and WebSocket upgrade.
//!
//! Only what the viewer needs: one request per connection (the answer always says
//! `Connection: close`), the request head read within size caps (the caller keeps a deadline),
//! no body ever read. [`parse_head`] is a pure function of the bytes received so far;
//! [`HeadReader`] feeds it from a non-blocking socket, one read at a time.
//!
//! Limits ([`Limits`]): the request line, the whole head and the number of header fields. A head
//! beyond them is answered 414 (request line) or 431 (header fields) and closed; a request with a
//! body (`Content-Length` above 0 or any `Transfer-Encoding`) is answered 413 without reading it;
//! a method other than GET and HEAD is 405; anything malformed is 400; a version other than
//! HTTP/1.0 or 1.1 is 505.

use std::io::{ErrorKind, Read};

/// Size limits of a request head.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Limits {
    /// Longest request line (method, target, version), without its line break.
    pub request_line: usize,
    /// Longest head: request line, header fields and the empty line ending them.
    pub head: usize,
    /// Most header fields.
    pub fields: usize,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits { request_line: 2048, head: 8192, fields: 32 }
    }
}

/// A request head.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Request {
    pub method: String,
    /// The request target as sent (path and query).
    pub target: String,
    /// Minor version: 0 for HTTP/1.0, 1 for HTTP/1.1.
    pub minor: u8,
    /// Header fields in order, names as sent, values trimmed.
    pub fields: Vec<(String, String)>,
}

impl Request {
    /// The first field named `name` (case-insensitive).
    pub fn field(&self, name: &str) -> Option<&str> {
        self.fields.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }

    /// Every field named `name`, joined by commas (a list-valued field may be sent several times).
    pub fn list(&self, name: &str) -> String {
        self.fields.iter().filter(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str()).collect::<Vec<_>>().join(",")
    }

    /// True when the comma-separated field `name` holds `token` (case-insensitive).
    pub fn has_token(&self, name: &str, token: &str) -> bool {
        self.list(name).split(',').any(|t| t.trim().eq_ignore_ascii_case(token))
    }

    /// The target's path, without the query.
    pub fn path(&self) -> &str {
        self.target.split(['?', '#']).next().unwrap_or("")
    }
}

/// Why a request is refused: the status code and a short reason sent as the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Refusal {
    pub status: u16,
    pub reason: &'static str,
}

const fn refuse(status: u16, reason: &'static str) -> Refusal {
    Refusal { status, reason }
}

/// The standard phrase of the status codes used here.
pub fn status_text(status: u16) -> &'static str {
    match status {
        101 => "Switching Protocols",
        200 => "OK",
        400 => "Bad Request",
        403 => "Forbidden",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        413 => "Content Too Large",
        414 => "URI Too Long",
        426 => "Upgrade Required",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        505 => "HTTP Version Not Supported",
        _ => "Error",
    }
}

fn is_token_char(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b"!#$%&'*+-.^_`|~".contains(&b)
}

fn find_line_end(bytes: &[u8]) -> Option<usize> {
    bytes.iter().position(|&b| b == b'\n')
}

/// Parses the head of a request from the bytes received so far.
///
/// `Ok(None)`: the head is not complete yet (and within the limits); `Ok(Some((request, n)))`:
/// the head is the first `n` bytes; `Err`: the request is refused (answer it and close). Lines end
/// in CR LF or a bare LF. The method and body rules are checked here too: the caller only routes.
pub fn parse_head(bytes: &[u8], limits: &Limits) -> Result<Option<(Request, usize)>, Refusal> {
    // The request line.
    let Some(line_end) = find_line_end(bytes) else {
        if bytes.len() > limits.request_line + 1 {
            return Err(refuse(414, "request line too long"));
        }
        return Ok(None);
    };
    let line = bytes[..line_end].strip_suffix(b"\r").unwrap_or(&bytes[..line_end]);
    if line.len() > limits.request_line {
        return Err(refuse(414, "request line too long"));
    }
    let line = std::str::from_utf8(line).map_err(|_| refuse(400, "request line is not text"))?;
    let mut parts = line.split(' ');
    let (Some(method), Some(target), Some(version), None) = (parts.next(), parts.next(), parts.next(), parts.next()) else {
        return Err(refuse(400, "malformed request line"));
    };
    if method.is_empty() || !method.bytes().all(is_token_char) {
        return Err(refuse(400, "malformed method"));
    }
    if !target.starts_with('/') || !target.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(refuse(400, "malformed request target"));
    }
    let minor = match version {
        "HTTP/1.1" => 1,
        "HTTP/1.0" => 0,
        v if v.starts_with("HTTP/") => return Err(refuse(505, "only HTTP/1.0 and HTTP/1.1")),
        _ => return Err(refuse(400, "malformed version")),
    };
    // Header fields, up to the empty line.
    let mut fields = Vec::new();
    let mut at = line_end + 1;
    loop {
        let rest = &bytes[at.min(bytes.len())..];
        let Some(end) = find_line_end(rest) else {
            if bytes.len() > limits.head {
                return Err(refuse(431, "request head too large"));
            }
            return Ok(None);
        };
        if at + end + 1 > limits.head {
            return Err(refuse(431, "request head too large"));
        }
        let field = rest[..end].strip_suffix(b"\r").unwrap_or(&rest[..end]);
        at += end + 1;
        if field.is_empty() {
            break;
        }
        if fields.len() >= limits.fields {
            return Err(refuse(431, "too many header fields"));
        }
        if field[0] == b' ' || field[0] == b'\t' {
            return Err(refuse(400, "folded header field"));
        }
        let field = std::str::from_utf8(field).map_err(|_| refuse(400, "header field is not text"))?;
        let Some((name, value)) = field.split_once(':') else {
            return Err(refuse(400, "header field without a colon"));
        };
        if name.is_empty() || !name.bytes().all(is_token_char) {
            return Err(refuse(400, "malformed header field name"));
        }
        if value.bytes().any(|b| b.is_ascii_control() && b != b'\t') {
            return Err(refuse(400, "control character in a header field"));
        }
        fields.push((name.to_string(), value.trim_matches([' ', '\t']).to_string()));
    }
    let request = Request { method: method.to_string(), target: target.to_string(), minor, fields };
    if request.method != "GET" && request.method != "HEAD" {
        return Err(refuse(405, "only GET and HEAD"));
    }
    if request.field("Transfer-Encoding").is_some() {
        return Err(refuse(413, "request bodies are refused"));
    }
    let lengths: Vec<&str> = request.fields.iter().filter(|(n, _)| n.eq_ignore_ascii_case("Content-Length")).map(|(_, v)| v.as_str()).collect();
    for l in &lengths {
        if l.is_empty() || !l.bytes().all(|b| b.is_ascii_digit()) {
            return Err(refuse(400, "malformed Content-Length"));
        }
        if l.bytes().any(|b| b != b'0') {
            return Err(refuse(413, "request bodies are refused"));
        }
    }
    if minor == 1 && request.fields.iter().filter(|(n, _)| n.eq_ignore_ascii_case("Host")).count() != 1 {
        return Err(refuse(400, "HTTP/1.1 needs exactly one Host field"));
    }
    Ok(Some((request, at)))
}

/// What one read of [`HeadReader::read_from`] gave.
#[derive(Debug)]
pub enum Progress {
    /// The head is not complete yet (nothing more to read now, or a partial head).
    More,
    /// The complete head (bytes after it, a pipelined request, are ignored).
    Done(Request),
    /// Refused by [`parse_head`] (answer it).
    Refused(Refusal),
    /// The client closed or the socket failed (nothing to answer).
    Gone,
}

/// The bytes of one request head received so far, from a non-blocking socket: never more than
/// the limits (plus what one read brings) and never a body. The caller keeps the deadline.
pub struct HeadReader {
    buf: Vec<u8>,
    len: usize,
}

impl HeadReader {
    /// An empty head with room for `limits.head` bytes and one more (to tell "too large").
    pub fn new(limits: &Limits) -> HeadReader {
        HeadReader { buf: vec![0u8; limits.head + 1], len: 0 }
    }

    /// Reads what `stream` has now (one read, which must not block) and parses the head so far.
    pub fn read_from(&mut self, stream: &mut impl Read, limits: &Limits) -> Progress {
        if self.len >= self.buf.len() {
            return Progress::Refused(refuse(431, "request head too large"));
        }
        match stream.read(&mut self.buf[self.len..]) {
            Ok(0) => Progress::Gone,
            Ok(n) => {
                self.len += n;
                match parse_head(&self.buf[..self.len], limits) {
                    Ok(Some((request, _))) => Progress::Done(request),
                    Ok(None) if self.len >= self.buf.len() => Progress::Refused(refuse(431, "request head too large")),
                    Ok(None) => Progress::More,
                    Err(r) => Progress::Refused(r),
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted) => Progress::More,
            Err(_) => Progress::Gone,
        }
    }
}

/// A complete answer: status line, the given fields, `Content-Length`, `Connection: close` and
/// the body (left out for HEAD, its length kept).
pub fn response(status: u16, fields: &[(&str, &str)], body: &[u8], head_only: bool) -> Vec<u8> {
    let mut out = format!("HTTP/1.1 {status} {}\r\n", status_text(status)).into_bytes();
    for (k, v) in fields {
        out.extend_from_slice(format!("{k}: {v}\r\n").as_bytes());
    }
    out.extend_from_slice(
        format!("Content-Length: {}\r\nConnection: close\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n\r\n", body.len()).as_bytes(),
    );
    if !head_only {
        out.extend_from_slice(body);
    }
    out
}

/// The answer to a refused request: its status, the reason as plain text (and `Allow` for 405).
pub fn refusal_response(r: Refusal) -> Vec<u8> {
    let body = format!("{}\n", r.reason);
    let allow: &[(&str, &str)] = match r.status {
        405 => &[("Allow", "GET, HEAD"), ("Content-Type", "text/plain; charset=utf-8")],
        426 => &[("Sec-WebSocket-Version", "13"), ("Content-Type", "text/plain; charset=utf-8")],
        _ => &[("Content-Type", "text/plain; charset=utf-8")],
    };
    response(r.status, allow, body.as_bytes(), false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Option<(Request, usize)>, Refusal> {
        parse_head(s.as_bytes(), &Limits::default())
    }

    #[test]
    fn a_get_parses_with_its_fields() {
        let text = "GET /ws?x=1 HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nUpgrade: websocket\r\nConnection: keep-alive, Upgrade\r\n\r\nGET / HTTP/1.1\r\n";
        let (r, n) = parse(text).unwrap().unwrap();
        assert_eq!(n, text.find("\r\n\r\n").unwrap() + 4);
        assert_eq!((r.method.as_str(), r.path(), r.minor), ("GET", "/ws", 1));
        assert_eq!(r.field("host"), Some("127.0.0.1:8080"));
        assert!(r.has_token("Connection", "upgrade"));
        assert!(!r.has_token("Connection", "close"));
    }

    /// A socket stand-in that gives its chunks one read at a time, then "would block".
    struct Chunks(Vec<&'static [u8]>);

    impl Read for Chunks {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.0.is_empty() {
                return Err(ErrorKind::WouldBlock.into());
            }
            let c = self.0.remove(0);
            let n = c.len().min(buf.len());
            buf[..n].copy_from_slice(&c[..n]);
            if n < c.len() {
                self.0.insert(0, &c[n..]);
            }
            Ok(n)
        }
    }

    #[test]
    fn a_head_arriving_in_pieces_is_read_once_complete() {
        let limits = Limits::default();
        let mut head = HeadReader::new(&limits);
        let mut s = Chunks(vec![b"GET /ws HT", b"TP/1.1\r\nHost: 127.0.0.1\r\n", b"\r\nGET / HTTP/1.1\r\n"]);
        assert!(matches!(head.read_from(&mut s, &limits), Progress::More));
        assert!(matches!(head.read_from(&mut s, &limits), Progress::More));
        match head.read_from(&mut s, &limits) {
            Progress::Done(r) => assert_eq!((r.path(), r.field("host")), ("/ws", Some("127.0.0.1"))),
            other => panic!("{other:?}"),
        }
        // Nothing to read is "more", a closed socket is gone.
        let mut head = HeadReader::new(&limits);
        assert!(matches!(head.read_from(&mut Chunks(vec![]), &limits), Progress::More));
        assert!(matches!(head.read_from(&mut Chunks(vec![b""]), &limits), Progress::Gone));
    }

    #[test]
    fn a_head_beyond_the_limit_is_refused_after_the_limit() {
        let limits = Limits { request_line: 64, head: 100, fields: 4 };
        let mut head = HeadReader::new(&limits);
        let big: &'static [u8] = Box::leak(format!("GET / HTTP/1.1\r\nX-A: {}", "a".repeat(10_000)).into_bytes().into_boxed_slice());
        let mut s = Chunks(vec![big]);
        let mut reads = 0;
        let refusal = loop {
            reads += 1;
            match head.read_from(&mut s, &limits) {
                Progress::More => {}
                Progress::Refused(r) => break r,
                other => panic!("{other:?}"),
            }
        };
        assert_eq!(refusal.status, 431);
        // The buffer holds the limit and one byte: at most that much was read.
        assert_eq!(reads, 1);
        assert!(s.0.concat().len() >= big.len() - limits.head - 1);
    }

    #[test]
    fn an_incomplete_head_waits_for_more() {
        assert_eq!(parse("GET / HTTP/1.1\r\nHost: x\r\n"), Ok(None));
        assert_eq!(parse("GET / HT"), Ok(None));
        assert_eq!(parse(""), Ok(None));
    }

    #[test]
    fn refusals_by_status() {
        let code = |s: &str| parse(s).unwrap_err().status;
        assert_eq!(code("POST /ws HTTP/1.1\r\nHost: x\r\n\r\n"), 405);
        assert_eq!(code("PUT / HTTP/1.1\r\nHost: x\r\n\r\n"), 405);
        assert_eq!(code("TRACE / HTTP/1.1\r\nHost: x\r\n\r\n"), 405);
        assert_eq!(code("GET / HTTP/1.1\r\nHost: x\r\nContent-Length: 100000000000\r\n\r\n"), 413);
        assert_eq!(code("GET / HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n"), 413);
        assert_eq!(code("GET / HTTP/1.1\r\nHost: x\r\nContent-Length: -1\r\n\r\n"), 400);
        assert_eq!(code("GET / HTTP/1.1\r\n\r\n"), 400);
        assert_eq!(code("GET / HTTP/2.0\r\nHost: x\r\n\r\n"), 505);
        assert_eq!(code("\x16\x03\x01 garbage\r\n\r\n"), 400);
        assert_eq!(code("GET http://x/ HTTP/1.1\r\nHost: x\r\n\r\n"), 400);
        assert_eq!(code("GET / HTTP/1.1\r\nHost: x\r\n folded\r\n\r\n"), 400);
        let long = format!("GET /{} HTTP/1.1\r\n", "a".repeat(3000));
        assert_eq!(code(&long), 414);
        assert_eq!(parse_head(&vec![b'a'; 5000], &Limits::default()).unwrap_err().status, 414);
        let many = format!("GET / HTTP/1.1\r\n{}\r\n", "X-A: 1\r\n".repeat(40));
        assert_eq!(code(&many), 431);
        let big = format!("GET / HTTP/1.1\r\nX-A: {}", "b".repeat(9000));
        assert_eq!(code(&big), 431);
        // Zero-length bodies and HTTP/1.0 without Host are fine.
        assert!(parse("GET / HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n").unwrap().is_some());
        assert!(parse("HEAD / HTTP/1.0\r\n\r\n").unwrap().is_some());
    }
}
