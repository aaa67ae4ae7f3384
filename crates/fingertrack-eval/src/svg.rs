//! Small SVG plots written by our own code: lines, points, histograms (as steps) and grouped
//! bars, with axes, ticks, labels and a legend. No fonts are embedded: the viewer renders the
//! `<text>` elements with its own sans-serif font. Nothing refers to anything outside the SVG.

use std::fmt::Write as _;

/// Colours by finger (thumb, index, middle, ring, little), then a few more.
pub const PALETTE: [&str; 8] = ["#d62728", "#1f77b4", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#17becf", "#7f7f7f"];

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Line,
    /// A dashed line.
    Dashed,
    Points,
}

/// One series of a plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    pub name: String,
    pub color: String,
    pub kind: Kind,
    pub points: Vec<(f64, f64)>,
}

impl Series {
    pub fn new(name: impl Into<String>, color: &str, kind: Kind, points: Vec<(f64, f64)>) -> Series {
        Series { name: name.into(), color: color.to_string(), kind, points }
    }
}

/// An x–y plot.
#[derive(Clone, Debug, PartialEq)]
pub struct Plot {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Fixed ranges (otherwise from the data, with a margin).
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Same scale on both axes (geometry views).
    pub equal_aspect: bool,
    /// Vertical marker lines with a label.
    pub vlines: Vec<(f64, String)>,
    /// Text at data coordinates.
    pub notes: Vec<(f64, f64, String)>,
    pub width: f64,
    pub height: f64,
}

impl Plot {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Plot {
        Plot {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            series: Vec::new(),
            x_range: None,
            y_range: None,
            equal_aspect: false,
            vlines: Vec::new(),
            notes: Vec::new(),
            width: 640.0,
            height: 400.0,
        }
    }

    pub fn with(mut self, s: Series) -> Plot {
        self.series.push(s);
        self
    }

    /// The SVG document.
    pub fn to_svg(&self) -> String {
        let (ml, mr, mt, mb) = (62.0, 170.0, 34.0, 46.0);
        let (pw, ph) = (self.width - ml - mr, self.height - mt - mb);
        let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
        let pts: Vec<(f64, f64)> = self.series.iter().flat_map(|s| s.points.iter().filter(finite).copied()).collect();
        let (mut x0, mut x1) = self.x_range.unwrap_or_else(|| padded(pts.iter().map(|p| p.0)));
        let (mut y0, mut y1) = self.y_range.unwrap_or_else(|| padded(pts.iter().map(|p| p.1)));
        if self.equal_aspect {
            // Widen the narrower range so that one mm is as long on both axes.
            let sx = (x1 - x0) / pw;
            let sy = (y1 - y0) / ph;
            if sx > sy {
                let c = 0.5 * (y0 + y1);
                y0 = c - 0.5 * sx * ph;
                y1 = c + 0.5 * sx * ph;
            } else {
                let c = 0.5 * (x0 + x1);
                x0 = c - 0.5 * sy * pw;
                x1 = c + 0.5 * sy * pw;
            }
        }
        let sx = |x: f64| ml + (x - x0) / (x1 - x0) * pw;
        let sy = |y: f64| mt + ph - (y - y0) / (y1 - y0) * ph;
        let mut o = String::new();
        let _ = write!(
            o,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#,
            w = self.width,
            h = self.height
        );
        let _ = write!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
        let _ = write!(o, r#"<text x="{}" y="20" font-size="14" text-anchor="middle">{}</text>"#, ml + pw / 2.0, esc(&self.title));
        // Grid and ticks.
        for x in ticks(x0, x1) {
            let px = sx(x);
            let _ = write!(o, r##"<line x1="{px:.1}" y1="{mt}" x2="{px:.1}" y2="{:.1}" stroke="#e4e4e4"/>"##, mt + ph);
            let _ = write!(o, r#"<text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"#, mt + ph + 16.0, fmt_tick(x));
        }
        for y in ticks(y0, y1) {
            let py = sy(y);
            let _ = write!(o, r##"<line x1="{ml}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#e4e4e4"/>"##, ml + pw);
            let _ = write!(o, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#, ml - 6.0, py + 4.0, fmt_tick(y));
        }
        let _ = write!(o, r#"<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#);
        let _ = write!(o, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#, ml + pw / 2.0, self.height - 8.0, esc(&self.x_label));
        let _ = write!(
            o,
            r#"<text x="14" y="{:.1}" text-anchor="middle" transform="rotate(-90 14 {:.1})">{}</text>"#,
            mt + ph / 2.0,
            mt + ph / 2.0,
            esc(&self.y_label)
        );
        // Clip the data to the plot area.
        let _ = write!(o, r#"<clipPath id="area"><rect x="{ml}" y="{mt}" width="{pw}" height="{ph}"/></clipPath><g clip-path="url(#area)">"#);
        for (x, label) in &self.vlines {
            let px = sx(*x);
            let _ = write!(o, r##"<line x1="{px:.1}" y1="{mt}" x2="{px:.1}" y2="{:.1}" stroke="#555" stroke-dasharray="4 3"/>"##, mt + ph);
            let _ = write!(o, r##"<text x="{:.1}" y="{:.1}" fill="#555">{}</text>"##, px + 3.0, mt + 14.0, esc(label));
        }
        for s in &self.series {
            match s.kind {
                Kind::Line | Kind::Dashed => {
                    // Break the line at non-finite points.
                    let mut d = String::new();
                    let mut pen_down = false;
                    for p in &s.points {
                        if !(p.0.is_finite() && p.1.is_finite()) {
                            pen_down = false;
                            continue;
                        }
                        let _ = write!(d, "{}{:.1},{:.1} ", if pen_down { "L" } else { "M" }, sx(p.0), sy(p.1));
                        pen_down = true;
                    }
                    let dash = if s.kind == Kind::Dashed { r#" stroke-dasharray="6 4""# } else { "" };
                    let _ = write!(o, r#"<path d="{d}" fill="none" stroke="{}" stroke-width="1.5"{dash}/>"#, s.color);
                }
                Kind::Points => {
                    let _ = write!(o, r#"<g fill="{}" fill-opacity="0.5">"#, s.color);
                    for p in s.points.iter().filter(finite) {
                        let _ = write!(o, r#"<circle cx="{:.1}" cy="{:.1}" r="1.6"/>"#, sx(p.0), sy(p.1));
                    }
                    o.push_str("</g>");
                }
            }
        }
        for (x, y, text) in &self.notes {
            let _ = write!(o, r#"<text x="{:.1}" y="{:.1}">{}</text>"#, sx(*x) + 4.0, sy(*y) - 4.0, esc(text));
        }
        o.push_str("</g>");
        // Legend.
        for (i, s) in self.series.iter().filter(|s| !s.name.is_empty()).enumerate() {
            let y = mt + 10.0 + 18.0 * i as f64;
            let x = ml + pw + 10.0;
            match s.kind {
                Kind::Points => {
                    let _ = write!(o, r#"<circle cx="{:.1}" cy="{y:.1}" r="3" fill="{}"/>"#, x + 9.0, s.color);
                }
                _ => {
                    let dash = if s.kind == Kind::Dashed { r#" stroke-dasharray="6 4""# } else { "" };
                    let _ = write!(o, r#"<line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="{}" stroke-width="2"{dash}/>"#, x + 18.0, s.color);
                }
            }
            let _ = write!(o, r#"<text x="{:.1}" y="{:.1}">{}</text>"#, x + 24.0, y + 4.0, esc(&s.name));
        }
        o.push_str("</svg>\n");
        o
    }
}

/// A grouped bar chart: one group of bars per category, one bar per named series.
pub fn bar_chart(title: &str, y_label: &str, categories: &[String], series: &[(String, String, Vec<Option<f64>>)]) -> String {
    let (w, h) = (640.0, 380.0);
    let (ml, mr, mt, mb) = (62.0, 150.0, 34.0, 46.0);
    let (pw, ph) = (w - ml - mr, h - mt - mb);
    let ymax = series.iter().flat_map(|s| s.2.iter().flatten().copied()).filter(|v| v.is_finite()).fold(0.0, f64::max);
    let (_, y1) = padded([0.0, ymax].into_iter());
    let y1 = if y1 > 0.0 { y1 } else { 1.0 };
    let sy = |y: f64| mt + ph - y / y1 * ph;
    let mut o = String::new();
    let _ = write!(o, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#);
    let _ = write!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = write!(o, r#"<text x="{}" y="20" font-size="14" text-anchor="middle">{}</text>"#, ml + pw / 2.0, esc(title));
    for y in ticks(0.0, y1) {
        let py = sy(y);
        let _ = write!(o, r##"<line x1="{ml}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#e4e4e4"/>"##, ml + pw);
        let _ = write!(o, r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#, ml - 6.0, py + 4.0, fmt_tick(y));
    }
    let _ = write!(o, r#"<rect x="{ml}" y="{mt}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#);
    let _ = write!(o, r#"<text x="14" y="{:.1}" text-anchor="middle" transform="rotate(-90 14 {:.1})">{}</text>"#, mt + ph / 2.0, mt + ph / 2.0, esc(y_label));
    let gw = pw / categories.len().max(1) as f64;
    let bw = gw * 0.8 / series.len().max(1) as f64;
    for (c, cat) in categories.iter().enumerate() {
        let gx = ml + gw * c as f64 + gw * 0.1;
        let _ = write!(o, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text>"#, ml + gw * (c as f64 + 0.5), mt + ph + 16.0, esc(cat));
        for (k, (_, color, values)) in series.iter().enumerate() {
            if let Some(v) = values.get(c).copied().flatten().filter(|v| v.is_finite()) {
                let x = gx + bw * k as f64;
                let _ = write!(o, r#"<rect x="{x:.1}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{color}"/>"#, sy(v), bw * 0.92, (mt + ph - sy(v)).max(0.0));
                let _ = write!(o, r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="10">{}</text>"#, x + bw * 0.46, sy(v) - 3.0, fmt_value(v));
            }
        }
    }
    for (i, (name, color, _)) in series.iter().enumerate() {
        let y = mt + 10.0 + 18.0 * i as f64;
        let x = ml + pw + 10.0;
        let _ = write!(o, r#"<rect x="{x:.1}" y="{:.1}" width="14" height="10" fill="{color}"/>"#, y - 5.0);
        let _ = write!(o, r#"<text x="{:.1}" y="{:.1}">{}</text>"#, x + 20.0, y + 4.0, esc(name));
    }
    o.push_str("</svg>\n");
    o
}

/// Histogram of values as a step outline: (bin left edge, count) pairs closed at the right edge.
pub fn histogram_steps(values: &[f64], lo: f64, hi: f64, bins: usize) -> Vec<(f64, f64)> {
    let bins = bins.max(1);
    let w = (hi - lo) / bins as f64;
    let mut counts = vec![0usize; bins];
    for v in values.iter().filter(|v| v.is_finite()) {
        let k = (((v - lo) / w).floor().max(0.0) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let total = values.len().max(1) as f64;
    let mut pts = vec![(lo, 0.0)];
    for (k, c) in counts.iter().enumerate() {
        let f = *c as f64 / total;
        pts.push((lo + w * k as f64, f));
        pts.push((lo + w * (k + 1) as f64, f));
    }
    pts.push((hi, 0.0));
    pts
}

/// Escapes text for XML.
pub fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn padded(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-9 {
        let d = if lo.abs() > 1e-9 { lo.abs() * 0.1 } else { 1.0 };
        return (lo - d, hi + d);
    }
    let m = 0.05 * (hi - lo);
    (lo - m, hi + m)
}

/// Round tick positions (steps of 1, 2 or 5 × 10ⁿ, about five of them) inside [lo, hi].
pub fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || !lo.is_finite() || !hi.is_finite() {
        return Vec::new();
    }
    let raw = (hi - lo) / 5.0;
    let e = raw.log10().floor();
    let mag = 10f64.powf(e);
    let mult = [1.0, 2.0, 5.0, 10.0].into_iter().find(|m| m * mag >= raw).unwrap_or(10.0);
    // Tick k is k·mult·10^e, computed as k·mult ÷ 10^−e for small steps so that 0.6 prints as 0.6.
    let at = |k: f64| if e < 0.0 { k * mult / 10f64.powf(-e) } else { k * mult * mag };
    let step = at(1.0);
    let mut k = (lo / step).ceil();
    let mut out = Vec::new();
    while at(k) <= hi + 1e-9 * step && out.len() < 50 {
        out.push(if k == 0.0 { 0.0 } else { at(k) });
        k += 1.0;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

fn fmt_value(v: f64) -> String {
    if v >= 100.0 { format!("{v:.0}") } else if v >= 10.0 { format!("{v:.1}") } else { format!("{v:.2}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_inside() {
        assert_eq!(ticks(0.0, 10.0), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        assert_eq!(ticks(-0.3, 0.7), vec![-0.2, 0.0, 0.2, 0.4, 0.6]);
        assert!(ticks(1.0, 1.0).is_empty());
    }

    #[test]
    fn histogram_fractions_sum_to_one() {
        let v: Vec<f64> = (0..100).map(|i| i as f64 / 10.0).collect();
        let h = histogram_steps(&v, 0.0, 10.0, 5);
        // Each of 5 bins holds 20 of the 100 values; steps come in pairs.
        let fractions: Vec<f64> = h[1..h.len() - 1].iter().step_by(2).map(|p| p.1).collect();
        assert_eq!(fractions, vec![0.2; 5]);
    }

    #[test]
    fn plot_is_one_svg_document_with_escaped_text() {
        let p = Plot::new("a < b", "x", "y").with(Series::new("s&t", PALETTE[0], Kind::Line, vec![(0.0, 0.0), (f64::NAN, 1.0), (1.0, 1.0)]));
        let s = p.to_svg();
        assert!(s.starts_with("<svg ") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains("a &lt; b") && s.contains("s&amp;t"));
        assert!(!s.contains("NaN"));
    }
}
