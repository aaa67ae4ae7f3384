//! Fits the tracker's confidence model (`fingertrack_core::tracker::CONFIDENCE_WEIGHTS`) on our
//! simulator's realistic sessions ([`fingertrack_eval::real_motion::training_samples`]) and prints
//! the weights and the training sessions' reliability under them. The recorded takes are never
//! used here.
//!
//! `cargo run --release -p fingertrack-eval --example fit_confidence`

use fingertrack_eval::real_motion::{Bin, bin_of, fit_confidence, reliability_table, training_samples};

fn main() {
    let mut n = 0;
    let samples = training_samples(&mut || {
        n += 1;
        eprint!("\rtraining sessions: {n} of 72");
    })
    .unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    eprintln!();
    if let Some(path) = std::env::args().nth(1) {
        // Every sample's evidence as CSV, for study outside (the fit below does not need it).
        write_csv(&path, &samples);
    }
    if let Some(path) = std::env::args().nth(2) {
        // The evaluation's simulations (seed 1, fists and flicks at speed 2, every dropout), for
        // checking a model outside; never fitted on.
        let eval = fingertrack_eval::real_motion::samples_of(&[1], &fingertrack_eval::real_motion::SIM_ROUTINES, &[2.0], &[0.0, 20.0, 40.0, 80.0], &mut || {}).unwrap_or_default();
        write_csv(&path, &eval);
    }
    let w = fit_confidence(&samples);
    println!("{} reports; weights (terms of ConfidenceEvidence::terms):", samples.len());
    println!("[{}]", w.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", "));
    let mut bins = [Bin::default(); 10];
    for (e, error_mm) in &samples {
        let within = *error_mm <= fingertrack_eval::real_motion::RELIABLE_MM;
        let c = e.confidence_with(&w);
        bins[bin_of(c)].add(c, within);
    }
    println!("{}", reliability_table(&bins));
}

fn write_csv(path: &str, samples: &[fingertrack_eval::real_motion::Sample]) {
    let mut text = String::from("measured,expected_error_mm,age_s,extrapolation_mm,missed_near,ambiguous,at_limit,one_thumb_marker,beyond_tight_gate,error_mm\n");
    for (e, error_mm) in samples {
        let b = |x: bool| u8::from(x);
        text += &format!(
            "{},{},{},{},{},{},{},{},{},{}\n",
            b(e.measured),
            e.expected_error_mm,
            e.age_s,
            e.extrapolation_mm,
            b(e.missed_near),
            b(e.ambiguous),
            b(e.at_limit),
            b(e.one_thumb_marker),
            b(e.beyond_tight_gate),
            error_mm
        );
    }
    std::fs::write(path, text).unwrap_or_else(|e| eprintln!("cannot write {path}: {e}"));
}
