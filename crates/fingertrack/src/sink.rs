//! Result sinks, chosen by the form of `--output` (interfaces.md §7):
//! a path ending in `.jsonl` (JSON Lines, §5) or `.dtrack` (DTrack `gl` datagrams, §6).

use crate::{CliError, Result, err};
use fingertrack_core::gl::gl_hand;
use fingertrack_core::output::{FrameResult, write_jsonl};
use fingertrack_dtrack::{GlHand, write_gl_datagram};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// What an `--output` argument names.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SinkSpec {
    Jsonl(PathBuf),
    GlFile(PathBuf),
}

impl SinkSpec {
    pub fn parse(s: &str) -> Result<SinkSpec> {
        if s.starts_with("udp:") || s.starts_with("ws:") {
            return err(format!("output {s:?}: live outputs (udp:, ws:) are not in this version yet; write a .jsonl or .dtrack file"));
        }
        if s.ends_with(".openxr.jsonl") {
            return err(format!("output {s:?}: OpenXR joint output is not in this version yet; use a .jsonl or .dtrack file"));
        }
        if s.ends_with(".jsonl") {
            return Ok(SinkSpec::Jsonl(PathBuf::from(s)));
        }
        if s.ends_with(".dtrack") {
            return Ok(SinkSpec::GlFile(PathBuf::from(s)));
        }
        err(format!("output {s:?}: unknown kind; expected a path ending in .jsonl or .dtrack"))
    }
}

enum Sink {
    Jsonl(BufWriter<File>, PathBuf),
    Gl(BufWriter<File>, PathBuf),
}

/// All outputs of a run. Results are formatted into one reused buffer per frame.
pub struct Sinks {
    sinks: Vec<Sink>,
    buf: Vec<u8>,
    gl_hands: Vec<GlHand>,
    calibrated_hands: u32,
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| CliError(format!("cannot create {}: {e}", dir.display())))?;
    }
    let f = File::create(path).map_err(|e| CliError(format!("cannot create {}: {e}", path.display())))?;
    Ok(BufWriter::with_capacity(1 << 16, f))
}

impl Sinks {
    pub fn open(specs: &[SinkSpec], calibrated_hands: u32) -> Result<Sinks> {
        let mut sinks = Vec::new();
        for s in specs {
            sinks.push(match s {
                SinkSpec::Jsonl(p) => Sink::Jsonl(create(p)?, p.clone()),
                SinkSpec::GlFile(p) => Sink::Gl(create(p)?, p.clone()),
            });
        }
        Ok(Sinks { sinks, buf: Vec::with_capacity(4096), gl_hands: Vec::new(), calibrated_hands })
    }

    pub fn write(&mut self, result: &FrameResult) -> Result<()> {
        for s in &mut self.sinks {
            self.buf.clear();
            let (w, path) = match s {
                Sink::Jsonl(w, p) => {
                    write_jsonl(&mut self.buf, result);
                    (w, p)
                }
                Sink::Gl(w, p) => {
                    self.gl_hands.clear();
                    self.gl_hands.extend(result.hands.iter().filter(|h| h.tracked).map(gl_hand));
                    write_gl_datagram(&mut self.buf, result.frame, result.ts, self.calibrated_hands, &self.gl_hands);
                    (w, p)
                }
            };
            w.write_all(&self.buf).map_err(|e| CliError(format!("writing {}: {e}", path.display())))?;
        }
        Ok(())
    }

    pub fn finish(&mut self) -> Result<()> {
        for s in &mut self.sinks {
            let (Sink::Jsonl(w, p) | Sink::Gl(w, p)) = s;
            w.flush().map_err(|e| CliError(format!("writing {}: {e}", p.display())))?;
        }
        Ok(())
    }
}
