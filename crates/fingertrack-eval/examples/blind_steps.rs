//! The calibration steps on motions written blind (docs/calibration.md, "Measured on blind
//! motions"): every cell of the variability matrix recorded on realistic strapped hands,
//! calibrated with the required motion only and with every step, both profiles tracking the same
//! recording. Writes `blind-steps.md` and `blind-steps.json` into `--out`.
//!
//! ```text
//! cargo run --release -p fingertrack-eval --example blind_steps -- --out DIR
//!     [--seeds 201,202] [--full] [--cells as-written,rests] [--rate 60] [--tracking-s 10] [--keep-recordings]
//! ```
//! `--keep-recordings`: each case's device file, calibration recordings, tracking recording and
//! truth under `DIR/recordings/CASE/`, to repeat it with `fingertrack calibrate --verbose`.
//! `--full`: every seed with a right and a left hand, six slots and passive (4× the cases).

use fingertrack_eval::blind::{Options, case_id, cases, cells, json, markdown, run_case};
use std::path::PathBuf;

fn main() {
    if let Err(e) = run() {
        eprintln!("blind_steps: {e}");
        std::process::exit(2);
    }
}

fn run() -> Result<(), String> {
    let mut out: Option<PathBuf> = None;
    let mut seeds = vec![201u64, 202];
    let mut full = false;
    let mut only: Option<Vec<String>> = None;
    let mut o = Options::default();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().ok_or_else(|| format!("{name} needs a value"));
        match a.as_str() {
            "--out" => out = Some(PathBuf::from(value("--out")?)),
            "--seeds" => {
                seeds = value("--seeds")?.split(',').map(|x| x.trim().parse::<u64>().map_err(|e| format!("--seeds: {x:?}: {e}"))).collect::<Result<_, _>>()?;
                if seeds.is_empty() {
                    return Err("--seeds: no seed".into());
                }
            }
            "--full" => full = true,
            "--keep-recordings" => o.recordings = Some(PathBuf::new()),
            "--cells" => only = Some(value("--cells")?.split(',').map(|x| x.trim().to_string()).collect()),
            "--rate" => o.rate_hz = value("--rate")?.parse().map_err(|e| format!("--rate: {e}"))?,
            "--tracking-s" => o.tracking_s = value("--tracking-s")?.parse().map_err(|e| format!("--tracking-s: {e}"))?,
            "-h" | "--help" => {
                println!("usage: blind_steps --out DIR [--seeds 201,202] [--full] [--cells NAME,NAME] [--rate HZ] [--tracking-s S] [--keep-recordings]");
                println!("cells: {}", cells().iter().map(|c| c.name).collect::<Vec<_>>().join(", "));
                return Ok(());
            }
            other => return Err(format!("unknown argument {other:?} (see --help)")),
        }
    }
    let out = out.ok_or("--out DIR is required")?;
    if !(10.0..=1000.0).contains(&o.rate_hz) {
        return Err(format!("--rate {} is outside 10–1000 Hz", o.rate_hz));
    }
    if !o.tracking_s.is_finite() || o.tracking_s <= 0.0 {
        return Err("--tracking-s must be positive".into());
    }
    let mut all_cells = cells();
    if let Some(names) = &only {
        for n in names {
            if !all_cells.iter().any(|c| c.name == n) {
                return Err(format!("unknown cell {n:?}; cells: {}", all_cells.iter().map(|c| c.name).collect::<Vec<_>>().join(", ")));
            }
        }
        all_cells.retain(|c| names.iter().any(|n| n == c.name));
    }
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    if o.recordings.is_some() {
        o.recordings = Some(out.join("recordings"));
    }
    let list = cases(&all_cells, &seeds, full);
    let mut results = Vec::new();
    for (i, case) in list.iter().enumerate() {
        let cell = all_cells.iter().find(|c| c.name == case.cell).expect("cell of a case");
        eprintln!("[{}/{}] {}", i + 1, list.len(), case_id(case));
        results.push(run_case(case, &cell.manner, &o)?);
    }
    let command = std::iter::once("cargo run --release -p fingertrack-eval --example blind_steps --".to_string()).chain(std::env::args().skip(1)).collect::<Vec<_>>().join(" ");
    let md = markdown(&results, &command);
    print!("{md}");
    let mdp = out.join("blind-steps.md");
    let jp = out.join("blind-steps.json");
    std::fs::write(&mdp, &md).map_err(|e| format!("{}: {e}", mdp.display()))?;
    let text = serde_json::to_string_pretty(&json(&results, &command)).map_err(|e| e.to_string())?;
    std::fs::write(&jp, text + "\n").map_err(|e| format!("{}: {e}", jp.display()))?;
    eprintln!("wrote {} and {}", mdp.display(), jp.display());
    Ok(())
}
