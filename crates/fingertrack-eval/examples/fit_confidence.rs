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
    let w = fit_confidence(&samples);
    println!("{} reports; weights (terms of ConfidenceEvidence::terms):", samples.len());
    println!("[{}]", w.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", "));
    let mut bins = [Bin::default(); 10];
    for (e, within) in &samples {
        let z: f64 = e.terms().iter().zip(&w).map(|(t, w)| t * w).sum();
        let c = 1.0 / (1.0 + (-z).exp());
        bins[bin_of(c)].add(c, *within);
    }
    println!("{}", reliability_table(&bins));
}
