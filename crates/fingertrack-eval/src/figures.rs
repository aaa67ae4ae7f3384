//! The paper's figures, drawn from fingertrack's own code: Figure 3 (the DIP/PIP coupling),
//! Figure 5 (marker distance against bending for three marker placements) and Figure 6 (a
//! calibration: arcs, fitted circles, the hand frame).
//!
//! Figures 3 and 5 use a model index finger: L = 78 mm (the adult mean of fingertrack-sim), split by
//! Littler's ratio, tip offset 6 mm, the paper's coupling, the bend swept by the DIP angle α with
//! the PIP β = q(d)·α solved as the fixed point of the coupling (`coupled_pip`), MCP flexion 0.

use crate::pipeline::{HandSource, calibrate_sim, device_of, simulate_with};
use crate::report::{Figure, Section};
use crate::svg::{Kind, PALETTE, Plot, Series};
use fingertrack_core::coupling::{Coupling, CouplingLaw};
use fingertrack_core::long_finger::{LongFingerAngles, LongFingerGeometry, coupled_pip, fibonacci_lengths, forward};
use fingertrack_core::{Finger, RigidTransform};
use fingertrack_sim::{CalibrationPhase, PointLabel, Scenario};
use glam::DVec3;
use std::fmt::Write as _;

/// The model index finger of Figures 3 and 5.
pub fn model_index_finger() -> LongFingerGeometry {
    LongFingerGeometry::new(DVec3::ZERO, DVec3::Z, DVec3::X, 1.0, fibonacci_lengths(78.0), 6.0)
}

/// One coupled pose of the sweep.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoupledPose {
    /// DIP α and PIP β (degrees).
    pub dip_deg: f64,
    pub pip_deg: f64,
    /// d = MCP-to-marker distance / straight distance.
    pub d: f64,
    /// Marker distance from the MCP (mm) for placements (a) on the nail, (b) in front of the tip, (c) under the tip.
    pub distance_mm: [f64; 3],
}

/// Marker placements of Figure 5 (mm): (a) on the nail, `NAIL_ALONG` from the DIP along the outer
/// phalanx and `MARKER_HEIGHT` above its axis; (b) `tip_offset` ahead of the finger tip on the
/// axis (fingertrack's); (c) under the tip, at the pad, `MARKER_HEIGHT` below the axis.
pub const NAIL_ALONG_MM: f64 = 9.0;
pub const MARKER_HEIGHT_MM: f64 = 7.0;

/// Sweeps the coupled finger from straight until PIP + DIP reaches `max_bend_deg`.
pub fn coupled_sweep(geom: &LongFingerGeometry, coupling: &Coupling, max_bend_deg: f64) -> Vec<CoupledPose> {
    let r = geom.straight_distance();
    let mut out = Vec::new();
    for i in 0..=400 {
        let dip = (i as f64 * 0.25).to_radians();
        let pip = coupled_pip(geom, coupling, dip);
        if (dip + pip).to_degrees() > max_bend_deg {
            break;
        }
        let p = forward(geom, &LongFingerAngles { mcp_flexion: 0.0, mcp_abduction: 0.0, pip, dip });
        let nail = p.dip + p.outer_direction * NAIL_ALONG_MM - p.outer_palmar * MARKER_HEIGHT_MM;
        let under = p.dip + p.outer_direction * NAIL_ALONG_MM + p.outer_palmar * MARKER_HEIGHT_MM;
        let dist = |m: DVec3| (m - geom.mcp).length();
        out.push(CoupledPose {
            dip_deg: dip.to_degrees(),
            pip_deg: pip.to_degrees(),
            d: dist(p.marker) / r,
            distance_mm: [dist(nail), dist(p.marker), dist(under)],
        });
    }
    out
}

/// Where a distance curve cannot be inverted: the bend (PIP + DIP, degrees) of its maximum and
/// the bend at which it comes back down to its straight value (every distance between the two
/// belongs to two bends). `None` when the curve falls from the start (invertible everywhere).
pub fn ambiguous_range(sweep: &[CoupledPose], placement: usize) -> Option<(f64, f64)> {
    let d0 = sweep.first()?.distance_mm[placement];
    let (imax, _) = sweep.iter().enumerate().max_by(|a, b| a.1.distance_mm[placement].total_cmp(&b.1.distance_mm[placement]))?;
    if imax == 0 {
        return None;
    }
    let bend = |p: &CoupledPose| p.dip_deg + p.pip_deg;
    let back = sweep[imax..].iter().find(|p| p.distance_mm[placement] <= d0).map(bend).unwrap_or(f64::INFINITY);
    Some((bend(&sweep[imax]), back))
}

/// Bends (PIP + DIP, degrees) where a distance curve turns (its slope changes sign): around
/// each, two bends share one distance.
pub fn turning_points(sweep: &[CoupledPose], placement: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for w in sweep.windows(3) {
        let (a, b, c) = (w[0].distance_mm[placement], w[1].distance_mm[placement], w[2].distance_mm[placement]);
        if (b - a) * (c - b) < 0.0 {
            out.push(w[1].dip_deg + w[1].pip_deg);
        }
    }
    out
}

/// Figure 3: q(d), and the DIP and PIP angles the coupling implies against d.
pub fn figure3() -> Vec<Figure> {
    let paper = Coupling::Paper;
    let q: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64 / 100.0, paper.pip_per_dip(i as f64 / 100.0))).collect();
    let classic: Vec<(f64, f64)> = vec![(0.0, 1.5), (1.0, 1.5)];
    let qplot = Plot::new("Figure 3a: the coupling q(d) = 0.23 + 1.73 d + 1.5 d²", "d = marker distance / straight distance", "q = PIP / DIP")
        .with(Series::new("paper's q(d)", PALETTE[1], Kind::Line, q))
        .with(Series::new("DIP = ⅔ PIP (q = 1.5)", PALETTE[7], Kind::Dashed, classic));
    let sweep = coupled_sweep(&model_index_finger(), &paper, 250.0);
    let mut aplot = Plot::new("Figure 3b: DIP and PIP angles the coupling implies", "d = marker distance / straight distance", "angle (degrees)")
        .with(Series::new("DIP α", PALETTE[2], Kind::Line, sweep.iter().map(|p| (p.d, p.dip_deg)).collect()))
        .with(Series::new("PIP β = q·α", PALETTE[3], Kind::Line, sweep.iter().map(|p| (p.d, p.pip_deg)).collect()));
    aplot.x_range = Some((sweep.iter().map(|p| p.d).fold(1.0, f64::min) - 0.02, 1.02));
    vec![
        Figure { file: "fig3_coupling.svg".into(), svg: qplot.to_svg(), caption: "The paper's coupling law; the classic animation rule for comparison.".into() },
        Figure {
            file: "fig3_angles.svg".into(),
            svg: aplot.to_svg(),
            caption: "A model index finger (78 mm, Littler's ratio, marker 6 mm ahead of the tip) bent along the coupling: its DIP and PIP angles against the relative marker distance d.".into(),
        },
    ]
}

/// Figure 5: marker distance from the MCP against the bend, for the three placements, with the
/// bends where placement (a) cannot be inverted.
pub fn figure5() -> (Vec<Figure>, String) {
    let sweep = coupled_sweep(&model_index_finger(), &Coupling::Paper, 200.0);
    let bend = |p: &CoupledPose| p.dip_deg + p.pip_deg;
    let names = ["(a) on the nail", "(b) in front of the tip", "(c) under the tip"];
    let mut plot = Plot::new("Figure 5: marker distance against finger bending", "bend: PIP + DIP (degrees), MCP straight", "marker distance from the MCP (mm)");
    for (k, n) in names.iter().enumerate() {
        plot.series.push(Series::new(*n, PALETTE[k + 1], Kind::Line, sweep.iter().map(|p| (bend(p), p.distance_mm[k])).collect()));
    }
    let mut text = String::new();
    for (k, n) in names.iter().enumerate() {
        let turns = turning_points(&sweep, k);
        if !turns.is_empty() {
            let list: Vec<String> = turns.iter().map(|t| format!("{t:.1}°")).collect();
            let _ = write!(text, "<li>{n}: the distance turns at a bend of {}.</li>", list.join(", "));
        }
        match ambiguous_range(&sweep, k) {
            Some((peak, back)) => {
                plot.vlines.push((back, format!("{} ambiguous below {back:.0}°", &n[..3])));
                let _ = write!(
                    text,
                    "<li>{n}: the distance first grows (largest at a bend of {peak:.1}°) and is back at its straight value at {back:.1}°: every bend below {back:.1}° shares its distance with another one, so the placement cannot be inverted there.</li>"
                );
            }
            None => match turns.first() {
                None => {
                    let _ = write!(text, "<li>{n}: the distance falls from the straight finger on; invertible over the whole range.</li>");
                }
                Some(t) => {
                    let _ = write!(text, "<li>{n}: the distance falls from the straight finger on; invertible up to a bend of {t:.1}°.</li>");
                }
            },
        }
    }
    let html = format!(
        "<p>Marker placements: (a) {NAIL_ALONG_MM} mm from the DIP along the outer phalanx and {MARKER_HEIGHT_MM} mm above its axis; (b) 6 mm ahead of the tip on the axis (fingertrack's, the paper's choice); (c) as (a) but {MARKER_HEIGHT_MM} mm below the axis. The paper says placement (a) is not invertible below about 25°.</p><ul>{text}</ul>"
    );
    (vec![Figure { file: "fig5_placements.svg".into(), svg: plot.to_svg(), caption: "Model index finger bent along the paper's coupling.".into() }], html)
}

/// Figure 6: a simulated calibration (the scenario's hand) seen in the calibrated hand frame:
/// the tip markers' arcs during the sprawl, the fitted circles (centre MCP, radius R, in the
/// plane of the neutral direction and the up vector), the thumb tip marker's samples on its
/// sphere around the CMC, and the hand frame's axes. Side view (x–z) and top view (x–y).
pub fn figure6(s: &Scenario, hand: &HandSource) -> Result<(Vec<Figure>, String), String> {
    let sim = simulate_with(s, hand);
    let device = device_of(&sim)?;
    let (profile, reports) = calibrate_sim(&sim, &device)?;
    let hp = &profile.hands[0];
    let target_id = device.hands[0].target;
    // Samples in calibrated hand coordinates, per marker.
    let mut samples: [Vec<DVec3>; 6] = Default::default();
    for ((frame, labels), phase) in sim.calibration.iter().zip(&sim.calibration_labels).zip(&sim.calibration_phases) {
        let Some(body) = frame.body(target_id) else { continue };
        let hand_pose = RigidTransform::from_dtrack(body.position, body.rotation).compose(&hp.hand_in_target);
        for (m, label) in frame.markers.iter().zip(labels) {
            if let PointLabel::Marker { name, .. } = label {
                let use_it = match phase {
                    CalibrationPhase::Sprawl => name.finger() != Finger::Thumb,
                    CalibrationPhase::ThumbCircle => name.finger() == Finger::Thumb,
                    CalibrationPhase::ThumbBend | CalibrationPhase::DipHold | CalibrationPhase::Curl | CalibrationPhase::Contact => false,
                };
                if use_it {
                    samples[name.index()].push(hand_pose.inverse_transform_point(DVec3::from_array(m.position)));
                }
            }
        }
    }
    type View = (&'static str, &'static str, fn(DVec3) -> (f64, f64), &'static str);
    let views: [View; 2] = [
        ("side", "z (dorsal, mm)", |p| (p.x, p.z), "Figure 6a: calibration seen from the side (hand frame x–z)"),
        ("top", "y (mm)", |p| (p.x, p.y), "Figure 6b: calibration seen from above (hand frame x–y)"),
    ];
    let mut figs = Vec::new();
    for (tag, ylabel, proj, title) in views {
        let mut plot = Plot::new(title, "x (distal, mm)", ylabel);
        plot.equal_aspect = true;
        plot.width = 720.0;
        plot.height = 520.0;
        for lf in &hp.long_fingers {
            let f = lf.finger;
            let color = PALETTE[f.index()];
            let pts: Vec<(f64, f64)> = samples[f.tip_marker().index()].iter().step_by(2).map(|p| proj(*p)).collect();
            plot.series.push(Series::new(format!("{} marker", f.name()), color, Kind::Points, pts));
            let g = &lf.geometry;
            let r = g.straight_distance();
            let circle: Vec<(f64, f64)> =
                (-60..=120).map(|i| -(i as f64).to_radians()).map(|t| proj(g.mcp + (g.neutral * t.cos() + g.up * t.sin()) * r)).collect();
            plot.series.push(Series::new("", color, Kind::Dashed, circle));
            plot.series.push(Series::new("", "black", Kind::Points, vec![proj(g.mcp)]));
        }
        if let Some(t) = &hp.thumb {
            let color = PALETTE[0];
            let pts: Vec<(f64, f64)> = samples[0].iter().step_by(2).map(|p| proj(*p)).collect();
            plot.series.push(Series::new("thumb tip marker", color, Kind::Points, pts));
            plot.series.push(Series::new("", "black", Kind::Points, vec![proj(t.geometry.cmc)]));
            plot.notes.push((proj(t.geometry.cmc).0, proj(t.geometry.cmc).1, "CMC".into()));
        }
        // The hand frame at the index MCP.
        let axis = |v: DVec3| vec![proj(DVec3::ZERO), proj(v * 30.0)];
        plot.series.push(Series::new("hand x", "black", Kind::Line, axis(DVec3::X)));
        plot.series.push(Series::new(if tag == "side" { "hand z (up)" } else { "hand y" }, "#555", Kind::Dashed, axis(if tag == "side" { DVec3::Z } else { DVec3::Y })));
        figs.push(Figure {
            file: format!("fig6_{tag}.svg"),
            svg: plot.to_svg(),
            caption: "Tip-marker samples of a simulated calibration in the calibrated hand frame (sprawl: long fingers; thumb circle: thumb tip), the fitted circles (dashed, drawn from 60° above to 120° below the straight finger; centre = MCP, radius = straight marker distance R) and the hand frame's axes at the index MCP (30 mm).".into(),
        });
    }
    let mut html = String::from("<table><tr><th>finger</th><th>samples</th><th>arc °</th><th>fit RMS mm</th><th>radius mm</th><th>length mm</th></tr>");
    for f in &reports[0].fingers {
        let _ = write!(
            html,
            "<tr><td>{}</td><td>{}</td><td>{:.1}</td><td>{:.3}</td><td>{:.2}</td><td>{:.2}</td></tr>",
            f.finger.name(),
            f.quality.samples,
            f.quality.arc_deg,
            f.quality.rms_mm,
            f.radius_mm,
            f.length_mm
        );
    }
    let _ = write!(html, "</table><p>Up-vector conditioning {:.3} (1 = well determined).</p>", reports[0].up_conditioning);
    Ok((figs, html))
}

/// The three figures as one report section.
pub fn figures_section(s: &Scenario, hand: &HandSource) -> Result<Section, String> {
    let mut figures = figure3();
    let (f5, html5) = figure5();
    figures.extend(f5);
    let (f6, html6) = figure6(s, hand)?;
    figures.extend(f6);
    Ok(Section {
        title: "The paper's figures, from fingertrack's code".into(),
        html: format!(
            "<p>Figure 3: the coupling. Figure 5: the marker placements.</p>{html5}<p>Figure 6: a simulated calibration (seed {}), calibrated by fingertrack:</p>{html6}",
            s.seed
        ),
        figures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_sweep_follows_the_coupling_and_placement_b_is_monotonic() {
        let g = model_index_finger();
        let sweep = coupled_sweep(&g, &Coupling::Paper, 200.0);
        let first = sweep[0];
        // Straight: d = 1, the marker at R = 78 + 6 mm.
        assert!((first.d - 1.0).abs() < 1e-12 && (first.distance_mm[1] - 84.0).abs() < 1e-9);
        for p in &sweep[1..] {
            // β = q(d)·α with the d of the pose itself (the fixed point).
            let q = Coupling::Paper.pip_per_dip(p.d);
            assert!((p.pip_deg - q * p.dip_deg).abs() < 1e-6 * p.pip_deg.max(1.0), "{p:?}");
        }
        // (b) falls from the straight finger on: invertible.
        assert!(sweep.windows(2).all(|w| w[1].distance_mm[1] < w[0].distance_mm[1]));
        assert!(ambiguous_range(&sweep, 1).is_none());
        // (a) grows first: the marker above the nail swings away from the MCP as the finger curls.
        let (peak, back) = ambiguous_range(&sweep, 0).expect("the nail placement is not invertible near straight");
        assert!(peak > 0.0 && back > peak, "{peak} {back}");
    }
}
