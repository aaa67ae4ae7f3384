//! Tests with independent expectations: synthetic geometry with known answers, Monte-Carlo
//! bias measurements, local-optimality checks and property tests on degenerate input.

#![allow(clippy::needless_range_loop)] // matrix checks read like the formulas

use std::f64::consts::{PI, TAU};

use glam::{DMat3, DQuat, DVec2, DVec3};
use proptest::prelude::*;

use crate::linalg::{hyper_fit, kasa_fit};
use crate::*;

// ---------------------------------------------------------------------------------------------
// Deterministic random numbers: splitmix64 + Box–Muller.

struct Rng(SplitMix64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(SplitMix64::new(seed))
    }
    fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }
    /// Uniform in [0, 1).
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal deviate.
    fn gauss(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
    fn gauss3(&mut self) -> DVec3 {
        DVec3::new(self.gauss(), self.gauss(), self.gauss())
    }
    fn unit3(&mut self) -> DVec3 {
        loop {
            let v = self.gauss3();
            if v.length() > 1e-3 {
                return v.normalize();
            }
        }
    }
    fn rotation(&mut self) -> DMat3 {
        let q =
            DQuat::from_xyzw(self.gauss(), self.gauss(), self.gauss(), self.gauss()).normalize();
        DMat3::from_quat(q)
    }
    /// Uniform in the ball of radius r.
    fn in_ball(&mut self, r: f64) -> DVec3 {
        self.unit3() * r * self.uniform().cbrt()
    }
}

// ---------------------------------------------------------------------------------------------
// Synthetic data.

/// A circle in space and points on an arc of it.
struct Arc {
    center: DVec3,
    normal: DVec3,
    radius: f64,
    u1: DVec3,
    u2: DVec3,
}

impl Arc {
    fn random(rng: &mut Rng, radius: f64) -> Arc {
        let normal = rng.unit3();
        let (u1, u2) = normal.any_orthonormal_pair();
        Arc {
            center: rng.in_ball(1000.0),
            normal,
            radius,
            u1,
            u2,
        }
    }
    fn at(&self, theta: f64) -> DVec3 {
        self.center + self.radius * (theta.cos() * self.u1 + theta.sin() * self.u2)
    }
    /// `n` evenly spaced points from `start` over `span` radians.
    fn even(&self, start: f64, span: f64, n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|i| self.at(start + span * i as f64 / (n - 1) as f64))
            .collect()
    }
    /// `n` uniformly random angles in `[start, start + span]`, with Gaussian noise `sigma` per
    /// axis.
    fn noisy(&self, rng: &mut Rng, start: f64, span: f64, n: usize, sigma: f64) -> Vec<DVec3> {
        (0..n)
            .map(|_| self.at(start + span * rng.uniform()) + sigma * rng.gauss3())
            .collect()
    }
}

/// `n` points on a spherical cap of half-angle `half` around `axis` (uniform in area), with noise.
fn cap_points(
    rng: &mut Rng,
    c: DVec3,
    r: f64,
    axis: DVec3,
    half: f64,
    n: usize,
    sigma: f64,
) -> Vec<DVec3> {
    let (u1, u2) = axis.any_orthonormal_pair();
    (0..n)
        .map(|_| {
            let cos_t = 1.0 - rng.uniform() * (1.0 - half.cos());
            let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
            let phi = rng.range(0.0, TAU);
            c + r * (cos_t * axis + sin_t * (phi.cos() * u1 + phi.sin() * u2))
                + sigma * rng.gauss3()
        })
        .collect()
}

/// 2-D points moved to their centroid `c` and scaled by their RMS spread `s` (as the fits
/// solve): `(c, s, points)`.
fn unit_spread(points: &[DVec2]) -> (DVec2, f64, Vec<[f64; 2]>) {
    let n = points.len() as f64;
    let c = points.iter().copied().sum::<DVec2>() / n;
    let s = (points.iter().map(|p| (*p - c).length_squared()).sum::<f64>() / n).sqrt();
    (c, s, points.iter().map(|p| ((*p - c) / s).to_array()).collect())
}

/// Kåsa circle fit on arbitrary 2-D points (centres and scales, then the private linear fit):
/// the biased comparison method.
fn kasa_circle(points: &[DVec2]) -> (DVec2, f64) {
    let (c, s, pts) = unit_spread(points);
    let (cc, r) = kasa_fit::<2>(&pts).unwrap();
    (c + s * DVec2::from_array(cc), s * r)
}

/// The hyper fit alone (no geometric refinement), for reporting.
fn hyper_circle(points: &[DVec2]) -> (DVec2, f64) {
    let (c, s, pts) = unit_spread(points);
    let (cc, r) = hyper_fit::<2, 4>(&pts).unwrap();
    (c + s * DVec2::from_array(cc), s * r)
}

/// 2-D arc points around `c` with noise.
fn arc2(
    rng: &mut Rng,
    c: DVec2,
    r: f64,
    start: f64,
    span: f64,
    n: usize,
    sigma: f64,
) -> Vec<DVec2> {
    (0..n)
        .map(|_| {
            let t = start + span * rng.uniform();
            c + r * DVec2::new(t.cos(), t.sin()) + sigma * DVec2::new(rng.gauss(), rng.gauss())
        })
        .collect()
}

fn circle3_cost(points: &[DVec3], c: DVec3, n: DVec3, r: f64) -> f64 {
    points
        .iter()
        .map(|p| {
            let w = *p - c;
            let h = w.dot(n);
            h * h + ((w - h * n).length() - r).powi(2)
        })
        .sum()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// The crate's median (upper middle) of a copy of `v`.
fn median(v: &[f64]) -> f64 {
    crate::median(&mut v.to_vec())
}

/// The refusals every point fit shares: `flat` (points on a line, or in a plane for a sphere)
/// and `alike` (one point repeated) are degenerate, the first `few` of `flat` are too few
/// (`needed` at least), and `flat` with a non-finite coordinate put in by `spoil` is refused as
/// non-finite.
fn assert_refusals<P: Clone, T: std::fmt::Debug + PartialEq>(
    fit: impl Fn(&[P]) -> Result<T, FitError>,
    flat: &[P],
    alike: &[P],
    (needed, few): (usize, usize),
    spoil: impl FnOnce(&mut Vec<P>),
) {
    assert!(matches!(fit(flat), Err(FitError::Degenerate(_))));
    assert!(matches!(fit(alike), Err(FitError::Degenerate(_))));
    assert_eq!(fit(&flat[..few]), Err(FitError::TooFewPoints { needed, got: few }));
    let mut bad = flat.to_vec();
    spoil(&mut bad);
    assert_eq!(fit(&bad), Err(FitError::NonFinite));
}

/// A fit of exact points: centre and radius within 1e-6 mm of the truth.
fn assert_exact(centre_error: f64, radius_error: f64) {
    assert!(centre_error < 1e-6, "centre error {centre_error}");
    assert!(radius_error.abs() < 1e-6, "radius error {radius_error}");
}

/// Noise-free fits recover their shape: `trials` cases drawn from `seed`, each by `case`, which
/// fits one and returns its (centre error, radius error, RMS), all below 1e-6 mm.
fn recovers_exactly(seed: u64, trials: usize, mut case: impl FnMut(&mut Rng) -> (f64, f64, f64)) {
    let mut rng = Rng::new(seed);
    for _ in 0..trials {
        let (centre_error, radius_error, rms) = case(&mut rng);
        assert_exact(centre_error, radius_error);
        assert!(rms < 1e-6, "rms {rms}");
    }
}

// ---------------------------------------------------------------------------------------------
// Eigen-decompositions.

fn check_eigen3(m: DMat3) {
    let (lam, v) = symmetric_eigen3(m);
    let scale = m
        .to_cols_array()
        .iter()
        .fold(0.0f64, |a, b| a.max(b.abs()))
        .max(1e-300);
    for k in 0..3 {
        let vk = v.col(k);
        assert!((vk.length() - 1.0).abs() < 1e-12);
        assert!(
            (m * vk - lam[k] * vk).length() < 1e-10 * scale,
            "A v != λ v for {m:?}"
        );
        for j in 0..k {
            assert!(vk.dot(v.col(j)).abs() < 1e-12);
        }
    }
    assert!(lam[0] <= lam[1] && lam[1] <= lam[2]);
    assert!((v.determinant() - 1.0).abs() < 1e-12, "not right-handed");
}

#[test]
fn eigen3_random_symmetric() {
    let mut rng = Rng::new(1);
    for _ in 0..2000 {
        let a = [
            rng.range(-10.0, 10.0),
            rng.range(-10.0, 10.0),
            rng.range(-10.0, 10.0),
        ];
        let b = [
            rng.range(-10.0, 10.0),
            rng.range(-10.0, 10.0),
            rng.range(-10.0, 10.0),
        ];
        let m = DMat3::from_cols_array(&[a[0], b[0], b[1], b[0], a[1], b[2], b[1], b[2], a[2]]);
        check_eigen3(m);
    }
}

#[test]
fn eigen3_known_and_repeated() {
    // Tridiagonal [2 −1 0; −1 2 −1; 0 −1 2]: eigenvalues 2 − √2, 2, 2 + √2.
    let m = DMat3::from_cols_array(&[2.0, -1.0, 0.0, -1.0, 2.0, -1.0, 0.0, -1.0, 2.0]);
    let (lam, v) = symmetric_eigen3(m);
    let s2 = 2f64.sqrt();
    assert!((lam[0] - (2.0 - s2)).abs() < 1e-14);
    assert!((lam[1] - 2.0).abs() < 1e-14);
    assert!((lam[2] - (2.0 + s2)).abs() < 1e-14);
    // Eigenvector of 2 is (1, 0, −1)/√2 up to sign.
    assert!((v.col(1).dot(DVec3::new(1.0, 0.0, -1.0) / s2).abs() - 1.0).abs() < 1e-14);
    check_eigen3(m);
    // Repeated and zero eigenvalues.
    check_eigen3(DMat3::IDENTITY);
    check_eigen3(DMat3::ZERO);
    check_eigen3(DMat3::from_diagonal(DVec3::new(3.0, 1.0, 3.0)));
    let r = Rng::new(5).rotation();
    check_eigen3(r * DMat3::from_diagonal(DVec3::new(2.0, 2.0, -7.0)) * r.transpose());
    // Wide dynamic range.
    check_eigen3(r * DMat3::from_diagonal(DVec3::new(1e8, 1.0, 1e-8)) * r.transpose());
    let (lam, _) =
        symmetric_eigen3(r * DMat3::from_diagonal(DVec3::new(1e8, 1.0, 1e-8)) * r.transpose());
    assert!((lam[1] - 1.0).abs() < 1e-6 && (lam[2] - 1e8).abs() < 1e-6);
}

fn check_eigen4(m: [[f64; 4]; 4]) {
    let (lam, v) = symmetric_eigen4(m);
    let scale = m
        .iter()
        .flatten()
        .fold(0.0f64, |a, b| a.max(b.abs()))
        .max(1e-300);
    for k in 0..4 {
        let norm: f64 = v[k].iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((norm - 1.0).abs() < 1e-12);
        for i in 0..4 {
            let av: f64 = (0..4).map(|j| m[i][j] * v[k][j]).sum();
            assert!((av - lam[k] * v[k][i]).abs() < 1e-10 * scale);
        }
        for j in 0..k {
            let d: f64 = (0..4).map(|i| v[k][i] * v[j][i]).sum();
            assert!(d.abs() < 1e-12);
        }
    }
    assert!(lam.windows(2).all(|w| w[0] <= w[1]));
    let trace: f64 = (0..4).map(|i| m[i][i]).sum();
    assert!((lam.iter().sum::<f64>() - trace).abs() < 1e-10 * scale);
}

#[test]
fn eigen4_random_symmetric() {
    let mut rng = Rng::new(2);
    for _ in 0..2000 {
        let mut m = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in i..4 {
                m[i][j] = rng.range(-10.0, 10.0);
                m[j][i] = m[i][j];
            }
        }
        check_eigen4(m);
    }
    check_eigen4([[0.0; 4]; 4]);
    let mut id = [[0.0; 4]; 4];
    (0..4).for_each(|i| id[i][i] = 1.0);
    check_eigen4(id);
    // Known spectrum: all-ones matrix has eigenvalues 0, 0, 0, 4.
    let (lam, v) = symmetric_eigen4([[1.0; 4]; 4]);
    assert!(lam[..3].iter().all(|l| l.abs() < 1e-14) && (lam[3] - 4.0).abs() < 1e-14);
    assert!(v[3].iter().all(|x| (x.abs() - 0.5).abs() < 1e-14));
}

#[test]
fn eigen_nan_input_terminates() {
    let (lam, _) = symmetric_eigen3(DMat3::from_diagonal(DVec3::new(f64::NAN, 1.0, 2.0)));
    assert!(lam.iter().any(|l| l.is_nan()));
    let mut m = [[1.0; 4]; 4];
    m[1][2] = f64::INFINITY;
    let _ = symmetric_eigen4(m);
}

// ---------------------------------------------------------------------------------------------
// Planes and the common perpendicular.

#[test]
fn plane_exact() {
    let mut rng = Rng::new(3);
    for _ in 0..200 {
        let n = rng.unit3();
        let (u1, u2) = n.any_orthonormal_pair();
        let c = rng.in_ball(1000.0);
        let pts: Vec<DVec3> = (0..(3 + (rng.next_u64() % 50) as usize))
            .map(|_| c + rng.range(-80.0, 80.0) * u1 + rng.range(-80.0, 80.0) * u2)
            .collect();
        let plane = fit_plane(&pts).unwrap();
        assert!((plane.normal.dot(n).abs() - 1.0).abs() < 1e-12);
        assert!((plane.normal.length() - 1.0).abs() < 1e-14);
        assert!((plane.point - c).dot(n).abs() < 1e-9);
        assert!(plane.rms < 1e-9);
        for p in &pts {
            assert!(plane.signed_distance(*p).abs() < 1e-9);
        }
    }
}

#[test]
fn plane_noise_rms() {
    let mut rng = Rng::new(4);
    let n = rng.unit3();
    let (u1, u2) = n.any_orthonormal_pair();
    let sigma = 0.25;
    let pts: Vec<DVec3> = (0..5000)
        .map(|_| {
            500.0 * DVec3::ONE
                + rng.range(-50.0, 50.0) * u1
                + rng.range(-50.0, 50.0) * u2
                + sigma * rng.gauss3()
        })
        .collect();
    let plane = fit_plane(&pts).unwrap();
    // Out-of-plane noise component has standard deviation σ.
    assert!((plane.rms / sigma - 1.0).abs() < 0.05, "rms {}", plane.rms);
    assert!(plane.normal.dot(n).abs() > (0.01f64).cos());
}

#[test]
fn plane_degenerate() {
    let d = DVec3::new(1.0, 2.0, 3.0).normalize();
    let line: Vec<DVec3> = (0..10)
        .map(|i| DVec3::splat(900.0) + d * i as f64 * 7.0)
        .collect();
    assert_refusals(fit_plane, &line, &[DVec3::splat(5.0); 6], (3, 2), |bad| bad.push(DVec3::new(0.0, f64::NAN, 0.0)));
    // Barely off the line, but by more than the threshold: a valid plane containing the line.
    let mut ok = line.clone();
    ok.push(DVec3::splat(900.0) + d.any_orthonormal_vector() * 0.01);
    let p = fit_plane(&ok).unwrap();
    assert!(p.normal.dot(d).abs() < 1e-6);
}

#[test]
fn common_perpendicular_recovers_shared_vector() {
    let mut rng = Rng::new(6);
    for _ in 0..100 {
        let v = rng.unit3();
        let normals: Vec<DVec3> = (0..5).map(|_| v.cross(rng.unit3()).normalize()).collect();
        let cp = common_perpendicular(&normals).unwrap();
        assert!((cp.direction.dot(v).abs() - 1.0).abs() < 1e-12);
        assert!(cp.residual < 1e-12);
        assert!(cp.conditioning > 1e-3, "{}", cp.conditioning);
    }
    // Two normals: the cross product.
    let cp = common_perpendicular(&[DVec3::X, DVec3::Y * 3.0]).unwrap();
    assert!((cp.direction.z.abs() - 1.0).abs() < 1e-15);
    assert!((cp.conditioning - 1.0).abs() < 1e-12);
}

#[test]
fn common_perpendicular_fingers_with_noise() {
    // Four spread fingers: flexion planes contain the up vector u and each finger's direction,
    // spread ±15° about x; normals measured with 0.5° error.
    let mut rng = Rng::new(7);
    let u = DVec3::new(0.1, -0.2, 1.0).normalize();
    let (mut errs, mut res2) = (Vec::new(), Vec::new());
    for _ in 0..100 {
        let normals: Vec<DVec3> = [-15.0f64, -5.0, 5.0, 15.0]
            .iter()
            .map(|deg| {
                let dir =
                    DQuat::from_axis_angle(u, deg.to_radians()) * u.cross(DVec3::Y).normalize();
                (u.cross(dir).normalize() + 0.5f64.to_radians() * rng.gauss3() / 3f64.sqrt())
                    .normalize()
            })
            .collect();
        let cp = common_perpendicular(&normals).unwrap();
        errs.push(cp.direction.dot(u).abs().min(1.0).acos().to_degrees());
        // Normals spread over 30° about u: λ₁/λ₂ ≈ sin²-like spread, small but clearly non-zero.
        assert!(
            cp.conditioning > 0.01 && cp.conditioning < 0.2,
            "{}",
            cp.conditioning
        );
        res2.push(cp.residual * cp.residual);
    }
    // Each normal's component along u is N(0, σ²) with σ = 0.5°/√3 (rad); two of the four
    // degrees of freedom are absorbed by the fitted direction: E[residual²] = σ² (4 − 2)/4.
    let sigma = 0.5f64.to_radians() / 3f64.sqrt();
    let expected = sigma * sigma * 0.5;
    println!(
        "perpendicular: mean residual² {:.3e} expected {expected:.3e}, median error {:.3}°",
        mean(&res2),
        median(&errs)
    );
    assert!((mean(&res2) / expected - 1.0).abs() < 0.3);
    // Measured: mean residual² 1.16e-5 (expected 1.27e-5), median direction error 0.56°.
    assert!(median(&errs) < 1.5, "median error {}°", median(&errs));
}

#[test]
fn common_perpendicular_parallel_normals() {
    let n = DVec3::new(0.3, 0.4, 0.5);
    let cp = common_perpendicular(&[n, n, -n, n * 2.0]).unwrap();
    assert!(cp.conditioning < 1e-12);
    assert!(cp.direction.dot(n.normalize()).abs() < 1e-12);
    assert!(cp.residual < 1e-12);
    assert_eq!(
        common_perpendicular(&[n]),
        Err(FitError::TooFewPoints { needed: 2, got: 1 })
    );
    assert!(matches!(
        common_perpendicular(&[n, DVec3::ZERO]),
        Err(FitError::Degenerate(_))
    ));
    assert_eq!(
        common_perpendicular(&[n, DVec3::new(f64::INFINITY, 0.0, 0.0)]),
        Err(FitError::NonFinite)
    );
}

// ---------------------------------------------------------------------------------------------
// Circles.

#[test]
fn circle2_exact_partial_arcs() {
    recovers_exactly(8, 300, |rng| {
        let c = DVec2::new(rng.range(-700.0, 700.0), rng.range(-700.0, 700.0));
        let r = rng.range(60.0, 110.0);
        let span = rng.range(30.0, 180.0).to_radians();
        let start = rng.range(0.0, TAU);
        let n = 3 + (rng.next_u64() % 100) as usize;
        let pts = arc2(rng, c, r, start, span, n, 0.0);
        let fit = fit_circle_2d(&pts).unwrap();
        ((fit.center - c).length(), fit.radius - r, fit.rms)
    });
}

#[test]
fn circle2_three_points_and_full_circle() {
    let fit = fit_circle_2d(&[
        DVec2::new(1.0, 0.0),
        DVec2::new(0.0, 1.0),
        DVec2::new(-1.0, 0.0),
    ])
    .unwrap();
    assert!(fit.center.length() < 1e-12 && (fit.radius - 1.0).abs() < 1e-12);
    let mut rng = Rng::new(9);
    let pts = arc2(&mut rng, DVec2::new(3.0, -4.0), 50.0, 0.0, TAU, 1000, 0.25);
    let fit = fit_circle_2d(&pts).unwrap();
    assert!((fit.center - DVec2::new(3.0, -4.0)).length() < 0.05);
    assert!((fit.radius - 50.0).abs() < 0.05);
    // Radial noise component is N(0, σ²).
    assert!((fit.rms / 0.25 - 1.0).abs() < 0.1);
}

/// Bias on a short arc: 40° of radius 85 mm, 400 points, σ = 0.25 mm per axis, 200 trials.
///
/// Measured (seed 10; `cargo test --release -- --nocapture unbiased`):
/// * this fit (hyper + geometric): mean radius error +0.033 mm (mean |error| 0.53 mm, so the
///   standard error of the mean is ≈ 0.04 mm), median centre error 0.45 mm;
/// * hyper fit alone (no refinement): mean radius error +0.032 mm;
/// * Kåsa: mean radius error −2.12 mm, median centre error 2.23 mm: it shrinks the circle
///   by ~4× the single-trial scatter of our estimate.
#[test]
fn circle2_unbiased_on_short_arc() {
    let mut rng = Rng::new(10);
    let (r_true, sigma, n, trials) = (85.0, 0.25, 400, 200);
    let (mut ours_r, mut ours_c, mut hyper_r, mut kasa_r, mut kasa_c) =
        (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..trials {
        let c = DVec2::new(rng.range(-1000.0, 1000.0), rng.range(-1000.0, 1000.0));
        let start = rng.range(0.0, TAU);
        let pts = arc2(&mut rng, c, r_true, start, 40f64.to_radians(), n, sigma);
        let fit = fit_circle_2d(&pts).unwrap();
        ours_r.push(fit.radius - r_true);
        ours_c.push((fit.center - c).length());
        hyper_r.push(hyper_circle(&pts).1 - r_true);
        let (kc, kr) = kasa_circle(&pts);
        kasa_r.push(kr - r_true);
        kasa_c.push((kc - c).length());
    }
    let abs_mean = |v: &[f64]| v.iter().map(|x| x.abs()).sum::<f64>() / v.len() as f64;
    println!(
        "2-D bias: ours mean dr {:.4} (mean |dr| {:.4}) median dc {:.4}; hyper mean dr {:.4}; Kasa mean dr {:.4} median dc {:.4}",
        mean(&ours_r),
        abs_mean(&ours_r),
        median(&ours_c),
        mean(&hyper_r),
        mean(&kasa_r),
        median(&kasa_c)
    );
    assert!(
        mean(&ours_r).abs() < 0.1,
        "mean radius error {}",
        mean(&ours_r)
    );
    assert!(median(&ours_c) < 1.0);
    // Kåsa shrinks the circle on short arcs: markedly larger (negative) mean radius error.
    assert!(
        mean(&kasa_r) < -1.0,
        "Kåsa mean radius error {}",
        mean(&kasa_r)
    );
    assert!(mean(&kasa_r).abs() > 10.0 * mean(&ours_r).abs().max(0.05));
    assert!(median(&kasa_c) > 2.0 * median(&ours_c));
}

#[test]
fn circle2_degenerate() {
    let line: Vec<DVec2> = (0..20)
        .map(|i| DVec2::new(1000.0 + i as f64, 500.0 - 2.0 * i as f64))
        .collect();
    assert_refusals(fit_circle_2d, &line, &[DVec2::splat(3.0); 5], (3, 2), |bad| bad[3].x = f64::NEG_INFINITY);
    // Two distinct points repeated: collinear.
    let two = [DVec2::ZERO, DVec2::X, DVec2::ZERO, DVec2::X];
    assert!(matches!(fit_circle_2d(&two), Err(FitError::Degenerate(_))));
}

#[test]
fn circle3_exact_partial_arcs() {
    recovers_exactly(11, 300, |rng| {
        let radius = rng.range(60.0, 110.0);
        let arc = Arc::random(rng, radius);
        let span = rng.range(30.0, 180.0).to_radians();
        let n = 3 + (rng.next_u64() % 100) as usize;
        let pts = arc.even(rng.range(0.0, TAU), span, n);
        let fit = fit_circle_3d(&pts).unwrap();
        assert!((fit.normal.dot(arc.normal).abs() - 1.0).abs() < 1e-12);
        assert!((fit.normal.length() - 1.0).abs() < 1e-14);
        assert!(fit.plane_rms < 1e-6);
        assert!(
            (fit.arc_deg - span.to_degrees()).abs() < 1e-6,
            "arc {} vs {}",
            fit.arc_deg,
            span.to_degrees()
        );
        ((fit.center - arc.center).length(), fit.radius - arc.radius, fit.rms)
    });
}

/// The same bias measurement as `circle2_unbiased_on_short_arc`, in space (the calibration
/// path: random plane orientation, centre up to 1000 mm from the origin).
///
/// Measured (seed 12): ours mean radius error −0.005 mm, median centre error 0.78 mm, median
/// normal error 0.34°, mean arc 39.96°; Kåsa on the plane-projected points −2.14 mm.
/// The centre error is larger than in 2-D because a short arc barely fixes the plane's tilt
/// about its chord (sagitta only ~5 mm): 0.34° of tilt moves a centre 85 mm away by ~0.5 mm.
/// Over 20 further seeds (100–119) the 200-trial mean radius error ranged −0.057…+0.116 mm
/// (grand mean +0.004 mm; the standard error of one 200-trial mean is ≈ 0.045 mm, so the
/// 0.1 mm bound is a ~2 SE check at this seed), the median centre error 0.75–0.92 mm, and
/// Kåsa's mean radius error −2.01…−2.17 mm.
#[test]
fn circle3_unbiased_on_short_arc() {
    let mut rng = Rng::new(12);
    let (sigma, n, trials) = (0.25, 400, 200);
    let (mut dr, mut dc, mut kasa_dr, mut normal_err, mut arcs) =
        (vec![], vec![], vec![], vec![], vec![]);
    for _ in 0..trials {
        let arc = Arc::random(&mut rng, 85.0);
        let start = rng.range(0.0, TAU);
        let pts = arc.noisy(&mut rng, start, 40f64.to_radians(), n, sigma);
        let fit = fit_circle_3d(&pts).unwrap();
        dr.push(fit.radius - arc.radius);
        dc.push((fit.center - arc.center).length());
        normal_err.push(
            fit.normal
                .dot(arc.normal)
                .abs()
                .min(1.0)
                .acos()
                .to_degrees(),
        );
        arcs.push(fit.arc_deg);
        assert!(
            (fit.plane_rms / sigma - 1.0).abs() < 0.15,
            "plane rms {}",
            fit.plane_rms
        );
        // 3-D distance: out-of-plane and radial components, ≈ σ√2.
        assert!(
            (fit.rms / (sigma * 2f64.sqrt()) - 1.0).abs() < 0.15,
            "rms {}",
            fit.rms
        );
        // Kåsa on the plane-projected points, for comparison.
        let plane = fit_plane(&pts).unwrap();
        let (t1, t2) = plane.normal.any_orthonormal_pair();
        let flat: Vec<DVec2> = pts
            .iter()
            .map(|p| DVec2::new((*p - plane.point).dot(t1), (*p - plane.point).dot(t2)))
            .collect();
        kasa_dr.push(kasa_circle(&flat).1 - arc.radius);
    }
    println!(
        "3-D bias: ours mean dr {:.4} median dc {:.4} median normal err {:.3} deg mean arc {:.2}; Kasa mean dr {:.4}",
        mean(&dr),
        median(&dc),
        median(&normal_err),
        mean(&arcs),
        mean(&kasa_dr)
    );
    assert!(mean(&dr).abs() < 0.1);
    assert!(median(&dc) < 1.0);
    assert!(mean(&kasa_dr) < -1.0);
    assert!(median(&normal_err) < 0.5);
    // Random angles over 40°: coverage slightly below 40°.
    assert!(mean(&arcs) > 39.0 && mean(&arcs) <= 40.0);
}

#[test]
fn circle3_is_a_local_minimum_and_beats_two_stage() {
    let mut rng = Rng::new(13);
    for _ in 0..20 {
        let arc = Arc::random(&mut rng, 90.0);
        // Anisotropic error: extra out-of-plane wobble so the plane and circle interact.
        let mut pts = arc.noisy(&mut rng, 0.3, 70f64.to_radians(), 300, 0.25);
        for (i, p) in pts.iter_mut().enumerate() {
            *p += arc.normal * 0.5 * (i as f64 * 0.1).sin();
        }
        let fit = fit_circle_3d(&pts).unwrap();
        let best = circle3_cost(&pts, fit.center, fit.normal, fit.radius);
        assert!(((best / pts.len() as f64).sqrt() - fit.rms).abs() < 1e-9);
        for _ in 0..50 {
            let c = fit.center + 0.01 * rng.gauss3();
            let n = (fit.normal + 1e-4 * rng.gauss3()).normalize();
            let r = fit.radius + 0.01 * rng.gauss();
            assert!(circle3_cost(&pts, c, n, r) >= best * (1.0 - 1e-12));
        }
        // The two-stage result (plane, then 2-D circle) has a larger 3-D cost.
        let plane = fit_plane(&pts).unwrap();
        let (t1, t2) = plane.normal.any_orthonormal_pair();
        let flat: Vec<DVec2> = pts
            .iter()
            .map(|p| DVec2::new((*p - plane.point).dot(t1), (*p - plane.point).dot(t2)))
            .collect();
        let c2 = fit_circle_2d(&flat).unwrap();
        let two_stage = circle3_cost(
            &pts,
            plane.point + c2.center.x * t1 + c2.center.y * t2,
            plane.normal,
            c2.radius,
        );
        assert!(two_stage >= best * (1.0 - 1e-12));
    }
}

#[test]
fn circle3_degenerate() {
    let d = DVec3::new(-2.0, 1.0, 0.5).normalize();
    let line: Vec<DVec3> = (0..30)
        .map(|i| DVec3::new(800.0, -600.0, 300.0) + d * i as f64)
        .collect();
    assert_refusals(fit_circle_3d, &line, &[DVec3::splat(-4.0); 3], (3, 1), |bad| bad[0].z = f64::NAN);
}

#[test]
fn arc_coverage() {
    let deg = |v: &[f64]| -> f64 {
        let mut r: Vec<f64> = v.iter().map(|d| d.to_radians()).collect();
        arc_coverage_deg(&mut r)
    };
    assert!((deg(&[10.0, 50.0, 30.0]) - 40.0).abs() < 1e-12);
    assert!((deg(&[350.0, 10.0]) - 20.0).abs() < 1e-12);
    assert!((deg(&[-10.0, 10.0, 370.0]) - 20.0).abs() < 1e-12);
    assert!((deg(&[0.0, 120.0, 240.0]) - 240.0).abs() < 1e-12);
    assert_eq!(deg(&[42.0]), 0.0);
    assert_eq!(deg(&[5.0, 5.0, 5.0]), 0.0);
    assert_eq!(deg(&[]), 0.0);
    let full: Vec<f64> = (0..36).map(|i| i as f64 * 10.0).collect();
    assert!((deg(&full) - 350.0).abs() < 1e-9);
    let mut with_nan = vec![0.1, f64::NAN, 0.3, f64::INFINITY];
    assert!((arc_coverage_deg(&mut with_nan) - 0.2f64.to_degrees()).abs() < 1e-9);
    let mut neg = vec![-PI, -PI / 2.0];
    assert!((arc_coverage_deg(&mut neg) - 90.0).abs() < 1e-12);
    assert!(neg.iter().all(|a| (0.0..TAU).contains(a)));
}

// ---------------------------------------------------------------------------------------------
// Spheres.

#[test]
fn sphere_exact_caps() {
    recovers_exactly(14, 200, |rng| {
        let c = rng.in_ball(1000.0);
        let r = rng.range(90.0, 130.0);
        let half = rng.range(15.0, 90.0).to_radians();
        let n = 4 + (rng.next_u64() % 100) as usize;
        let axis = rng.unit3();
        let pts = cap_points(rng, c, r, axis, half, n, 0.0);
        let fit = fit_sphere(&pts).unwrap();
        ((fit.center - c).length(), fit.radius - r, fit.rms)
    });
}

/// A 60° cap (points within 30° of its axis), radius 110 mm, 500 points, σ = 0.25 mm.
/// Measured (seed 15, 50 trials): median centre error 0.24 mm, max 0.84 mm, mean radius
/// error −0.06 mm.
#[test]
fn sphere_cap_60deg_noise() {
    let mut rng = Rng::new(15);
    let (mut dc, mut dr) = (vec![], vec![]);
    for _ in 0..50 {
        let c = rng.in_ball(1000.0);
        let axis = rng.unit3();
        let pts = cap_points(&mut rng, c, 110.0, axis, 30f64.to_radians(), 500, 0.25);
        let fit = fit_sphere(&pts).unwrap();
        dc.push((fit.center - c).length());
        dr.push(fit.radius - 110.0);
        assert!((fit.rms / 0.25 - 1.0).abs() < 0.15);
    }
    println!(
        "sphere 60° cap: median dc {:.4} max dc {:.4} mean dr {:.4}",
        median(&dc),
        dc.iter().fold(0.0f64, |a, b| a.max(*b)),
        mean(&dr)
    );
    assert!(median(&dc) < 1.0);
    assert!(mean(&dr).abs() < 0.2);
}

#[test]
fn sphere_local_minimum() {
    let mut rng = Rng::new(16);
    let c = DVec3::new(300.0, -200.0, 900.0);
    let pts = cap_points(&mut rng, c, 100.0, DVec3::Z, 0.6, 300, 0.3);
    let fit = fit_sphere(&pts).unwrap();
    let cost = |c: DVec3, r: f64| {
        pts.iter()
            .map(|p| ((*p - c).length() - r).powi(2))
            .sum::<f64>()
    };
    let best = cost(fit.center, fit.radius);
    assert!(((best / 300.0).sqrt() - fit.rms).abs() < 1e-9);
    for _ in 0..100 {
        assert!(
            cost(
                fit.center + 0.01 * rng.gauss3(),
                fit.radius + 0.01 * rng.gauss()
            ) >= best * (1.0 - 1e-12)
        );
    }
}

#[test]
fn sphere_degenerate() {
    // Points on a circle: coplanar.
    let arc = Arc::random(&mut Rng::new(17), 100.0);
    let circle = arc.even(0.0, 5.0, 40);
    assert_refusals(fit_sphere, &circle, &[DVec3::ONE; 10], (4, 3), |bad| bad.push(DVec3::new(f64::NAN, 1.0, 1.0)));
    // Exactly four non-coplanar points determine a sphere.
    let c = DVec3::new(10.0, 20.0, 30.0);
    let four = [
        c + 5.0 * DVec3::X,
        c + 5.0 * DVec3::Y,
        c - 5.0 * DVec3::X,
        c + 5.0 * DVec3::Z,
    ];
    let fit = fit_sphere(&four).unwrap();
    assert!((fit.center - c).length() < 1e-9 && (fit.radius - 5.0).abs() < 1e-9);
}

#[test]
fn concentric_spheres_exact_and_noisy() {
    let mut rng = Rng::new(18);
    for _ in 0..50 {
        let c = rng.in_ball(1000.0);
        let axis = rng.unit3();
        let tip = cap_points(&mut rng, c, 120.0, axis, 0.7, 200, 0.0);
        let axis2 = (axis + 0.1 * rng.unit3()).normalize();
        let nail = cap_points(&mut rng, c, 104.0, axis2, 0.6, 150, 0.0);
        let (centre, radii, rms) = fit_concentric_spheres(&[&tip, &nail]).unwrap();
        assert!((centre - c).length() < 1e-6);
        assert!((radii[0] - 120.0).abs() < 1e-6 && (radii[1] - 104.0).abs() < 1e-6);
        assert!(rms < 1e-6);
    }
    // Noisy thumb: a 60° cap each; joint fit should be at least as good as the tip alone.
    let (mut joint, mut single) = (vec![], vec![]);
    for _ in 0..30 {
        let c = rng.in_ball(1000.0);
        let axis = rng.unit3();
        let tip = cap_points(&mut rng, c, 120.0, axis, 30f64.to_radians(), 400, 0.25);
        let nail = cap_points(&mut rng, c, 104.0, axis, 30f64.to_radians(), 400, 0.25);
        let (centre, radii, rms) = fit_concentric_spheres(&[&tip, &nail]).unwrap();
        assert!((rms / 0.25 - 1.0).abs() < 0.15);
        assert!((radii[0] - 120.0).abs() < 1.5 && (radii[1] - 104.0).abs() < 1.5);
        joint.push((centre - c).length());
        single.push((fit_sphere(&tip).unwrap().center - c).length());
    }
    // Measured: median centre error 0.14 mm jointly, 0.19 mm from the tip set alone.
    println!(
        "concentric: median dc joint {:.4} tip only {:.4}",
        median(&joint),
        median(&single)
    );
    assert!(median(&joint) < 1.0);
    assert!(median(&joint) <= median(&single) * 1.1);
}

#[test]
fn concentric_spheres_degenerate() {
    assert_eq!(
        fit_concentric_spheres(&[]),
        Err(FitError::TooFewPoints { needed: 4, got: 0 })
    );
    let pts = cap_points(
        &mut Rng::new(19),
        DVec3::ZERO,
        100.0,
        DVec3::Z,
        0.5,
        20,
        0.0,
    );
    assert_eq!(
        fit_concentric_spheres(&[&pts, &[]]),
        Err(FitError::TooFewPoints { needed: 1, got: 0 })
    );
    assert_eq!(
        fit_concentric_spheres(&[&pts[..2], &pts[2..4]]),
        Err(FitError::TooFewPoints { needed: 6, got: 4 })
    );
    // Two coaxial circles: the centre can slide along the axis.
    let ring = |radius: f64, z: f64| -> Vec<DVec3> { (0..30).map(|i| DVec3::new(radius * (i as f64 * 0.2).cos(), radius * (i as f64 * 0.2).sin(), z)).collect() };
    let (c1, c2) = (ring(50.0, 80.0), ring(30.0, 95.0));
    assert!(matches!(
        fit_concentric_spheres(&[&c1, &c2]),
        Err(FitError::Degenerate(_))
    ));
    // Two circles in non-parallel planes on one sphere do determine it.
    let tilted: Vec<DVec3> = c2
        .iter()
        .map(|p| DQuat::from_rotation_x(0.7) * *p)
        .collect();
    let (centre, _, _) = fit_concentric_spheres(&[&c1, &tilted]).unwrap();
    assert!(centre.length() < 1e-6);
    let mut bad = pts.clone();
    bad[4] = DVec3::splat(f64::NAN);
    assert_eq!(fit_concentric_spheres(&[&bad]), Err(FitError::NonFinite));
}

// ---------------------------------------------------------------------------------------------
// Rigid transforms.

fn rot_err(a: DMat3, b: DMat3) -> f64 {
    (a - b)
        .to_cols_array()
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
}

#[test]
fn rigid_exact() {
    let mut rng = Rng::new(20);
    for i in 0..500 {
        let r = if i % 50 == 0 {
            // Half-turns (quaternion w = 0) are an edge case for quaternion extraction.
            DMat3::from_axis_angle(rng.unit3(), PI)
        } else {
            rng.rotation()
        };
        let t = rng.in_ball(1000.0);
        let n = 3 + (rng.next_u64() % 10) as usize;
        let from: Vec<DVec3> = (0..n)
            .map(|_| rng.in_ball(100.0) + DVec3::new(0.0, 0.0, 500.0))
            .collect();
        let to: Vec<DVec3> = from.iter().map(|p| r * *p + t).collect();
        let fit = fit_rigid(&from, &to).unwrap();
        assert!(
            rot_err(fit.rotation, r) < 1e-9,
            "rotation error {}",
            rot_err(fit.rotation, r)
        );
        assert!((fit.translation - t).length() < 1e-9);
        assert!(fit.rms < 1e-9);
        assert!((fit.rotation.determinant() - 1.0).abs() < 1e-12);
        assert!((fit.transform_point(from[0]) - to[0]).length() < 1e-9);
        assert!(rot_err(DMat3::from_quat(fit.rotation_quat()), r) < 1e-9);
    }
}

#[test]
fn rigid_noise_and_reflection() {
    let mut rng = Rng::new(21);
    let sigma = 0.2;
    let r = rng.rotation();
    let t = DVec3::new(100.0, -300.0, 1200.0);
    let from: Vec<DVec3> = (0..2000).map(|_| rng.in_ball(80.0)).collect();
    let to: Vec<DVec3> = from
        .iter()
        .map(|p| r * *p + t + sigma * rng.gauss3())
        .collect();
    let fit = fit_rigid(&from, &to).unwrap();
    // Residual ≈ noise: E|e|² = 3σ² (minus 6 fitted dof out of 3n).
    assert!(
        (fit.rms / (sigma * 3f64.sqrt()) - 1.0).abs() < 0.05,
        "rms {}",
        fit.rms
    );
    assert!(rot_err(fit.rotation, r) < 1e-3);
    assert!((fit.translation - t).length() < 0.05);

    // Mirror image: the best proper rotation, never a reflection.
    let mirrored: Vec<DVec3> = from
        .iter()
        .take(8)
        .map(|p| DVec3::new(-p.x, p.y, p.z))
        .collect();
    let fit = fit_rigid(&from[..8], &mirrored).unwrap();
    assert!((fit.rotation.determinant() - 1.0).abs() < 1e-12);
    assert!(rot_err(fit.rotation.transpose() * fit.rotation, DMat3::IDENTITY) < 1e-12);
    assert!(fit.rms > 1.0);
    // Noisy three-marker target.
    let tri = [
        DVec3::new(0.0, 0.0, 0.0),
        DVec3::new(40.0, 0.0, 0.0),
        DVec3::new(10.0, 30.0, 0.0),
    ];
    let moved: Vec<DVec3> = tri
        .iter()
        .map(|p| r * *p + t + 0.1 * rng.gauss3())
        .collect();
    let fit = fit_rigid(&tri, &moved).unwrap();
    assert!((fit.rotation.determinant() - 1.0).abs() < 1e-12);
    assert!(rot_err(fit.rotation, r) < 0.02);
}

#[test]
fn rigid_degenerate() {
    let line: Vec<DVec3> = (0..5)
        .map(|i| DVec3::new(i as f64, 2.0 * i as f64, 3.0))
        .collect();
    let r = DMat3::from_rotation_z(0.3);
    let moved: Vec<DVec3> = line.iter().map(|p| r * *p).collect();
    assert!(matches!(
        fit_rigid(&line, &moved),
        Err(FitError::Degenerate(_))
    ));
    let tri = [DVec3::ZERO, DVec3::X, DVec3::Y];
    assert!(matches!(
        fit_rigid(&tri, &tri[..2]),
        Err(FitError::Degenerate(_))
    ));
    assert_eq!(
        fit_rigid(&tri[..2], &tri[..2]),
        Err(FitError::TooFewPoints { needed: 3, got: 2 })
    );
    assert!(matches!(
        fit_rigid(&tri, &[DVec3::ONE; 3]),
        Err(FitError::Degenerate(_))
    ));
    assert_eq!(
        fit_rigid(&tri, &[DVec3::ONE, DVec3::NAN, DVec3::ZERO]),
        Err(FitError::NonFinite)
    );
}

#[test]
fn errors_display() {
    let all = [
        FitError::TooFewPoints { needed: 3, got: 1 },
        FitError::NonFinite,
        FitError::Degenerate("points are collinear"),
        FitError::NoConvergence,
    ];
    for e in all {
        let s = e.to_string();
        assert!(!s.is_empty());
        let _: &dyn std::error::Error = &e;
    }
    assert_eq!(
        FitError::TooFewPoints { needed: 3, got: 1 }.to_string(),
        "too few points: needed at least 3, got 1"
    );
    assert!(
        FitError::Degenerate("points are collinear")
            .to_string()
            .contains("collinear")
    );
}

// ---------------------------------------------------------------------------------------------
// Property tests: arbitrary small point sets (duplicates, NaN, infinities) never panic and
// never produce non-finite results.

/// Finite coordinates, with many exact duplicates (small integers) and a far-away cluster.
fn coord_clean() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => (-2i32..=2).prop_map(f64::from),
        3 => -1000.0f64..1000.0,
        1 => (-1.0f64..1.0).prop_map(|x| 1000.0 + 1e-3 * x),
    ]
}

/// Anything, including NaN, infinities, huge and subnormal values.
fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => coord_clean(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(1e-300), Just(5e-324)],
    ]
}

/// Mostly finite sets (so fits succeed often enough to check their output), some dirty ones.
fn points3(max: usize) -> impl Strategy<Value = Vec<DVec3>> {
    let clean =
        (coord_clean(), coord_clean(), coord_clean()).prop_map(|(x, y, z)| DVec3::new(x, y, z));
    let dirty = (coord(), coord(), coord()).prop_map(|(x, y, z)| DVec3::new(x, y, z));
    prop_oneof![3 => prop::collection::vec(clean, 0..max), 1 => prop::collection::vec(dirty, 0..max)]
}

fn points2(max: usize) -> impl Strategy<Value = Vec<DVec2>> {
    let clean = (coord_clean(), coord_clean()).prop_map(|(x, y)| DVec2::new(x, y));
    let dirty = (coord(), coord()).prop_map(|(x, y)| DVec2::new(x, y));
    prop_oneof![3 => prop::collection::vec(clean, 0..max), 1 => prop::collection::vec(dirty, 0..max)]
}

fn unit_ok(n: DVec3) -> bool {
    n.is_finite() && (n.length() - 1.0).abs() < 1e-9
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn prop_plane_never_nan(pts in points3(8)) {
        if let Ok(p) = fit_plane(&pts) {
            prop_assert!(p.point.is_finite() && unit_ok(p.normal) && p.rms.is_finite() && p.rms >= 0.0);
            // Total least squares: no plane through the centroid normal to an axis does better.
            let n = pts.len() as f64;
            for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
                let rms = (pts.iter().map(|q| (*q - p.point).dot(axis).powi(2)).sum::<f64>() / n).sqrt();
                prop_assert!(p.rms <= rms * (1.0 + 1e-9) + 1e-9);
            }
        }
    }

    #[test]
    fn prop_circle2_never_nan(pts in points2(8)) {
        if let Ok(c) = fit_circle_2d(&pts) {
            prop_assert!(c.center.is_finite() && c.radius.is_finite() && c.radius >= 0.0 && c.rms.is_finite());
        }
    }

    #[test]
    fn prop_circle3_never_nan(pts in points3(8)) {
        if let Ok(c) = fit_circle_3d(&pts) {
            prop_assert!(c.center.is_finite() && unit_ok(c.normal) && c.radius.is_finite());
            prop_assert!(c.rms.is_finite() && c.plane_rms.is_finite() && (0.0..=360.0).contains(&c.arc_deg));
        }
    }

    #[test]
    fn prop_sphere_never_nan(pts in points3(9)) {
        if let Ok(s) = fit_sphere(&pts) {
            prop_assert!(s.center.is_finite() && s.radius.is_finite() && s.rms.is_finite());
        }
    }

    #[test]
    fn prop_concentric_never_nan(a in points3(7), b in points3(7)) {
        if let Ok((c, radii, rms)) = fit_concentric_spheres(&[&a, &b]) {
            prop_assert!(c.is_finite() && rms.is_finite() && radii.len() == 2 && radii.iter().all(|r| r.is_finite()));
        }
    }

    #[test]
    fn prop_perpendicular_never_nan(normals in points3(6)) {
        if let Ok(cp) = common_perpendicular(&normals) {
            prop_assert!(unit_ok(cp.direction) && cp.residual.is_finite() && (0.0..=1.0).contains(&cp.conditioning));
        }
    }

    #[test]
    fn prop_rigid_never_nan(from in points3(6), to in points3(6)) {
        if let Ok(f) = fit_rigid(&from, &to) {
            prop_assert!(f.rotation.is_finite() && f.translation.is_finite() && f.rms.is_finite());
            prop_assert!((f.rotation.determinant() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn prop_arc_coverage_in_range(mut angles in prop::collection::vec(coord(), 0..10)) {
        let a = arc_coverage_deg(&mut angles);
        prop_assert!((0.0..=360.0).contains(&a));
    }

    /// Rigid motions of random point sets are recovered exactly.
    #[test]
    fn prop_rigid_recovers(seed in any::<u64>(), n in 3usize..12) {
        let mut rng = Rng::new(seed);
        let r = rng.rotation();
        let t = rng.in_ball(1000.0);
        let from: Vec<DVec3> = (0..n).map(|_| rng.in_ball(100.0)).collect();
        let to: Vec<DVec3> = from.iter().map(|p| r * *p + t).collect();
        let fit = fit_rigid(&from, &to).unwrap();
        prop_assert!(rot_err(fit.rotation, r) < 1e-9);
        prop_assert!((fit.translation - t).length() < 1e-9);
    }

    /// Jacobi on random symmetric matrices of widely varying scale.
    #[test]
    fn prop_eigen3(e in prop::array::uniform6(-1e3f64..1e3), scale in -6i32..6) {
        let k = 10f64.powi(scale);
        let m = DMat3::from_cols_array(&[e[0], e[3], e[4], e[3], e[1], e[5], e[4], e[5], e[2]]) * k;
        check_eigen3(m);
    }
}
