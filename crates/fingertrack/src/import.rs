//! `fingertrack import qualisys|c3d FILE --target M1,M2,M3 --markers NAME=LABEL,… --out REC.dtrack`:
//! a labelled take of another mocap system as a DTrack recording (see `fingertrack_import`).

use crate::{CliError, Result, err};
use clap::{Args, Subcommand};
use fingertrack_core::MarkerSite;
use fingertrack_import::{Conversion, RowError, TakeFormat, import_file, open_take};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// How many messages of skipped rows are printed (all are counted).
const MAX_PRINTED_BAD_ROWS: u64 = 20;

#[derive(Args, Debug)]
pub struct ImportArgs {
    #[command(subcommand)]
    pub format: ImportFormat,
}

#[derive(Subcommand, Debug)]
pub enum ImportFormat {
    /// A Qualisys Track Manager TSV export of 3D data.
    Qualisys(ImportFileArgs),
    /// A C3D file (Intel byte order).
    C3d(ImportFileArgs),
}

#[derive(Args, Debug)]
pub struct ImportFileArgs {
    /// The take to import.
    pub file: PathBuf,
    /// The file's labels of the hand target's markers, three or more, comma separated. The
    /// target's axes: origin at their centroid, +x toward the first, +z normal to the first two.
    #[arg(long, value_delimiter = ',', required = true)]
    pub target: Vec<String>,
    /// Finger markers as NAME=LABEL, comma separated: NAME the fingertrack marker name
    /// (thumb_tip, thumb_nail, index, middle, ring, little; another name makes an extra point),
    /// LABEL the file's marker label. E.g. index=index_tip,thumb_tip=thumb_tip.
    #[arg(long, required = true)]
    pub markers: String,
    /// The DTrack recording to write (.dtrack). The device file for it is written beside it
    /// (REC.device.toml: the target, the fingers of the named markers, one slot with every
    /// marker), unless that file exists already.
    #[arg(long, value_name = "REC.dtrack")]
    pub out: PathBuf,
    /// Which hand the take shows, for the device file: "right" or "left".
    #[arg(long, default_value = "right", value_name = "right|left")]
    pub side: String,
    /// Id of the hand target in the 6d lines (the device file's `target`).
    #[arg(long, default_value_t = 0)]
    pub body_id: u32,
    /// Seed of the shuffle of the 3d points.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Also write the labels of each frame's 3d points, in order (tab separated, one line per
    /// frame: the frame number, then the NAMEs).
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// Seconds added to the file's time for the ts lines (ts wraps at midnight, 86400 s).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub ts_offset: f64,
    /// Drop the target from frames whose rigid fit RMS exceeds this many mm (mislabelled markers).
    #[arg(long)]
    pub max_target_rms: Option<f64>,
    /// Stop at the first malformed row instead of skipping and counting it.
    #[arg(long)]
    pub strict: bool,
}

/// Parses `NAME=LABEL,…` into (file label, name) pairs.
pub fn parse_markers(s: &str) -> Result<Vec<(String, String)>> {
    let mut out = Vec::new();
    for item in s.split(',').map(str::trim).filter(|i| !i.is_empty()) {
        let Some((name, label)) = item.split_once('=') else {
            return err(format!("--markers {item:?}: expected NAME=LABEL (fingertrack marker name = the file's label)"));
        };
        let (name, label) = (name.trim(), label.trim());
        if name.is_empty() || label.is_empty() {
            return err(format!("--markers {item:?}: NAME and LABEL must not be empty"));
        }
        out.push((label.to_string(), name.to_string()));
    }
    if out.is_empty() {
        return err("--markers: no NAME=LABEL given");
    }
    Ok(out)
}

pub fn run(a: &ImportArgs) -> Result<()> {
    let (format, args) = match &a.format {
        ImportFormat::Qualisys(args) => (TakeFormat::QualisysTsv, args),
        ImportFormat::C3d(args) => (TakeFormat::C3d, args),
    };
    import(format, args)
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    File::create(path).map(BufWriter::new).map_err(|e| CliError(format!("cannot write {}: {e}", path.display())))
}

/// Where `import` writes the device file for the recording `out`: `take.dtrack` → `take.device.toml`.
pub fn device_path(out: &Path) -> PathBuf {
    out.with_extension("device.toml")
}

/// The device file of an imported take: one hand on target `body_id`, the fingers whose markers
/// were named (`names`: the fingertrack marker names of `--markers`), every marker in one slot
/// (the other system saw them all in every frame). Checked by the device file's own parser;
/// `Err` says why no device file can describe these markers.
pub fn device_toml(names: &[&str], side: &str, body_id: u32, source: &str) -> Result<String> {
    let mut markers: Vec<MarkerSite> = names.iter().filter_map(|n| MarkerSite::from_name(n)).collect();
    markers.sort();
    markers.dedup();
    let mut fingers: Vec<fingertrack_core::Finger> = markers.iter().map(|m| m.finger()).collect();
    fingers.dedup();
    let quoted = |v: Vec<&str>| v.iter().map(|s| format!("{s:?}")).collect::<Vec<_>>().join(", ");
    let text = format!(
        "# Device file for {source}, written by fingertrack import (see docs/device.md).\n\
         # Check `side` and `tip_offset_mm` (how far each tip marker's centre lies beyond the finger end)\n\
         # against the hand that was recorded.\n\
         [[hand]]\n\
         name = {side:?}\n\
         side = {side:?}\n\
         target = {body_id}\n\
         fingers = [{}]\n\
         tip_offset_mm = 6.0\n\
         # Every marker is seen in every frame: one slot holds them all.\n\
         slots = [[{}]]\n",
        quoted(fingers.iter().map(|f| f.name()).collect()),
        quoted(markers.iter().map(|m| m.name()).collect()),
    );
    fingertrack_core::device::DeviceConfig::from_toml_str(&text).map_err(|e| CliError(e.to_string()))?;
    Ok(text)
}

fn import(format: TakeFormat, a: &ImportFileArgs) -> Result<()> {
    if a.side != "right" && a.side != "left" {
        return err(format!("--side {:?}: use \"right\" or \"left\"", a.side));
    }
    let finger_markers = parse_markers(&a.markers)?;
    if let Some(r) = a.max_target_rms
        && !(r.is_finite() && r > 0.0)
    {
        return err("--max-target-rms must be a positive number of mm");
    }
    if !a.ts_offset.is_finite() {
        return err("--ts-offset must be a number of seconds");
    }
    let conversion = Conversion {
        target_markers: a.target.iter().map(|s| s.trim().to_string()).collect(),
        finger_markers,
        body_id: a.body_id,
        seed: a.seed,
        ts_offset_s: a.ts_offset,
        max_target_rms_mm: a.max_target_rms.unwrap_or(f64::INFINITY),
    };
    let file = &a.file;
    // The labels first, for messages that help with NAME=LABEL the wrong way round.
    let labels = open_take(file, format, true).map_err(|e| CliError(e.to_string()))?.labels().to_vec();
    for (label, name) in &conversion.finger_markers {
        if !labels.contains(label) && labels.contains(name) {
            return err(format!(
                "--markers {name}={label}: {} has no marker {label:?} but has {name:?}; NAME=LABEL is the fingertrack name, then the file's label ({label}={name}?)",
                file.display()
            ));
        }
        if MarkerSite::from_name(name).is_none() {
            eprintln!(
                "note: {name:?} is not a fingertrack marker name (thumb_tip, thumb_nail, index, middle, ring, little): {label:?} becomes an extra 3d point, named {name:?} in the labels file"
            );
        }
    }
    let mut out = create(&a.out)?;
    let mut labels_out = a.labels.as_deref().map(create).transpose()?;
    let mut bad_rows = 0u64;
    let mut on_bad_row = |e: &RowError| {
        bad_rows += 1;
        if bad_rows <= MAX_PRINTED_BAD_ROWS {
            eprintln!("{}: skipped {e}", file.display());
        } else if bad_rows == MAX_PRINTED_BAD_ROWS + 1 {
            eprintln!("{}: more rows skipped; only the count follows", file.display());
        }
    };
    let summary = import_file(
        file,
        format,
        &conversion,
        !a.strict,
        &mut out,
        labels_out.as_mut().map(|w| w as &mut dyn Write),
        &mut on_bad_row,
    );
    let summary = match summary {
        Ok(s) => s,
        Err(e) => {
            // No half-written or empty recording is left behind for a take that was refused.
            drop(out);
            drop(labels_out);
            let _ = std::fs::remove_file(&a.out);
            if let Some(l) = &a.labels {
                let _ = std::fs::remove_file(l);
            }
            return Err(CliError(format!("{}: {e}", file.display())));
        }
    };
    let c = &summary.counts;
    eprint!("{}", c.summary(&conversion));
    eprintln!(
        "rows rejected: {}{}",
        summary.rows_rejected,
        summary.declared_frames.map(|n| format!(" (the file declares {n} frames)")).unwrap_or_default()
    );
    eprintln!(
        "target geometry from {} frames: {}",
        summary.geometry.frames_used,
        summary.geometry.local.iter().map(|p| format!("[{:.2} {:.2} {:.2}]", p.x, p.y, p.z)).collect::<Vec<_>>().join(" ")
    );
    println!(
        "imported {} frames from {} into {}{}",
        c.frames,
        file.display(),
        a.out.display(),
        a.labels.as_ref().map(|l| format!(" (labels in {})", l.display())).unwrap_or_default()
    );
    write_device(a, &conversion);
    Ok(())
}

/// Writes the device file beside `--out`, never over an existing file; says what it did.
fn write_device(a: &ImportFileArgs, conversion: &Conversion) {
    let path = device_path(&a.out);
    let names: Vec<&str> = conversion.finger_markers.iter().map(|(_, name)| name.as_str()).collect();
    let source = a.file.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let text = match device_toml(&names, &a.side, a.body_id, &source) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("no device file written: the named markers do not make one ({e})");
            return;
        }
    };
    if path.exists() {
        let same = std::fs::read_to_string(&path).is_ok_and(|old| old == text);
        if same {
            println!("device file {} is up to date", path.display());
        } else {
            eprintln!("warning: {} exists and differs from this take's device file: kept as it is (remove it to have it written)", path.display());
        }
        return;
    }
    match std::fs::write(&path, &text) {
        Ok(()) => println!(
            "device file written to {} (side {}, target {}); next: fingertrack calibrate --device {} --input {} --out profile.toml",
            path.display(),
            a.side,
            a.body_id,
            path.display(),
            a.out.display()
        ),
        Err(e) => eprintln!("warning: cannot write the device file {}: {e}", path.display()),
    }
}
