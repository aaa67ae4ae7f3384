//! Motion models of one marker in hand coordinates: the prediction between updates (a small
//! Kalman filter) and the optional output smoothing (One Euro filter).
//!
//! **Prediction.** Each marker has a position/velocity Kalman filter, the same 2 × 2 covariance
//! for all three axes (they share the time step and the noise). The velocity relaxes toward zero
//! with time constant τ (an Ornstein–Uhlenbeck velocity; τ → ∞ is constant velocity), so a marker
//! unseen for a long time stops rather than flying away:
//!
//! ```text
//! e = exp(−Δt/τ)      x' = x + τ(1 − e)·v      v' = e·v
//! P' = F P Fᵀ + q·[[Δt³/3, Δt²/2], [Δt²/2, Δt]]
//! ```
//!
//! with q the spectral density of the random acceleration (mm²/s³) and a measurement noise σ_z
//! per axis. The time step comes from the stream's timestamps, so lost datagrams (frame counter
//! gaps) and time slots are handled alike.
//!
//! **Smoothing.** [`OneEuro`] is Casiez et al.'s speed-adaptive low-pass filter (CHI 2012): the
//! cut-off frequency is `min_cutoff + beta·|speed|`, so a still finger is smoothed hard and a fast
//! one passes with little lag. Its lag at rest is about 1/(2π·min_cutoff) (160 ms at 1 Hz).

use glam::DVec3;

/// Parameters of the marker motion model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionSettings {
    /// Spectral density of the random acceleration (mm²/s³).
    pub acceleration_density: f64,
    /// Measurement noise per axis (mm): the tracker's marker noise plus what the model misses.
    pub measurement_noise_mm: f64,
    /// Velocity relaxation time τ (s).
    pub velocity_time_constant_s: f64,
    /// Speed assumed unknown at a marker's first sighting (mm/s, 1 σ).
    pub initial_speed_mm_s: f64,
}

impl Default for MotionSettings {
    fn default() -> Self {
        MotionSettings { acceleration_density: 1.0e4, measurement_noise_mm: 0.4, velocity_time_constant_s: 0.3, initial_speed_mm_s: 300.0 }
    }
}

/// A marker's motion state (hand coordinates).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MarkerTrack {
    pub position: DVec3,
    pub velocity: DVec3,
    /// Covariance per axis: [var(x), cov(x, v), var(v)].
    pub covariance: [f64; 3],
    /// Time of the state (s).
    pub time: f64,
    /// False until the first measurement (and after the track is dropped).
    pub active: bool,
}

impl MarkerTrack {
    /// Starts a track at a first measurement.
    pub fn start(z: DVec3, time: f64, s: &MotionSettings) -> MarkerTrack {
        let r = s.measurement_noise_mm * s.measurement_noise_mm;
        MarkerTrack {
            position: z,
            velocity: DVec3::ZERO,
            covariance: [r, 0.0, s.initial_speed_mm_s * s.initial_speed_mm_s],
            time,
            active: true,
        }
    }

    /// The predicted state at `time` (not stored): position and its per-axis variance.
    pub fn predict(&self, time: f64, s: &MotionSettings) -> (DVec3, f64) {
        let (x, _, p) = self.propagate(time, s);
        (x, p[0])
    }

    /// The prediction of a marker that swings about a `pivot` (the thumb's markers about its base)
    /// and cannot get farther from it than `reach` (mm): the Cartesian prediction's direction from
    /// the pivot, at the distance extrapolated along the radius alone. A straight-line
    /// extrapolation of a swinging marker runs off its arc along the tangent (by r(1 − cos φ) for
    /// a swing φ); this keeps the radius to what the radial velocity says. An outward radial
    /// extrapolation approaches `reach` exponentially (r₀ + (reach − r₀)(1 − e^(−Δr/(reach − r₀))),
    /// the same slope at the start) instead of crossing it: a finger stops at its straight reach.
    /// An infinite `reach` sets no limit. The variance is [`MarkerTrack::predict`]'s. Falls back to
    /// that prediction at the pivot.
    pub fn predict_about(&self, time: f64, s: &MotionSettings, pivot: DVec3, reach: f64) -> (DVec3, f64) {
        let (x, var) = self.predict(time, s);
        let rel = self.position - pivot;
        let (Some(dir), Some(radial)) = ((x - pivot).try_normalize(), rel.try_normalize()) else { return (x, var) };
        let moved = x - self.position;
        // The radial part of the extrapolated displacement: x' − x = a·v, so a·(v·u) = (x' − x)·u.
        let (r0, dr) = (rel.length(), moved.dot(radial));
        let room = reach - r0;
        let r = if dr > 0.0 && room.is_finite() {
            if room > 0.0 { r0 + room * (1.0 - (-dr / room).exp()) } else { r0 }
        } else {
            (r0 + dr).max(0.0)
        };
        (pivot + dir * r, var)
    }

    fn propagate(&self, time: f64, s: &MotionSettings) -> (DVec3, DVec3, [f64; 3]) {
        let dt = (time - self.time).max(0.0);
        if dt == 0.0 {
            return (self.position, self.velocity, self.covariance);
        }
        let tau = s.velocity_time_constant_s;
        let (a, e) = if tau.is_finite() && tau > 0.0 {
            let e = (-dt / tau).exp();
            (tau * (1.0 - e), e)
        } else {
            (dt, 1.0)
        };
        let x = self.position + a * self.velocity;
        let v = e * self.velocity;
        let [pxx, pxv, pvv] = self.covariance;
        let q = s.acceleration_density;
        // F = [[1, a], [0, e]]; P' = F P Fᵀ + Q.
        let nxx = pxx + 2.0 * a * pxv + a * a * pvv + q * dt * dt * dt / 3.0;
        let nxv = e * pxv + a * e * pvv + q * dt * dt / 2.0;
        let nvv = e * e * pvv + q * dt;
        (x, v, [nxx, nxv, nvv])
    }

    /// Moves the state to `time` and folds in the measurement `z`.
    pub fn update(&mut self, z: DVec3, time: f64, s: &MotionSettings) {
        let (x, v, [pxx, pxv, pvv]) = self.propagate(time, s);
        let r = s.measurement_noise_mm * s.measurement_noise_mm;
        let sxx = pxx + r;
        let (kx, kv) = (pxx / sxx, pxv / sxx);
        let innovation = z - x;
        self.position = x + kx * innovation;
        self.velocity = v + kv * innovation;
        self.covariance = [(1.0 - kx) * pxx, (1.0 - kx) * pxv, pvv - kv * pxv];
        self.time = time.max(self.time);
    }
}

/// Parameters of the One Euro filter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneEuroSettings {
    /// Cut-off frequency at rest (Hz).
    pub min_cutoff_hz: f64,
    /// Increase of the cut-off with speed (Hz per mm/s).
    pub beta: f64,
    /// Cut-off of the speed estimate (Hz).
    pub derivative_cutoff_hz: f64,
}

impl Default for OneEuroSettings {
    fn default() -> Self {
        OneEuroSettings { min_cutoff_hz: 1.0, beta: 0.02, derivative_cutoff_hz: 1.0 }
    }
}

/// The One Euro filter of a 3-D point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OneEuro {
    value: DVec3,
    speed: DVec3,
    time: f64,
    started: bool,
}

fn smoothing(cutoff_hz: f64, dt: f64) -> f64 {
    let r = 2.0 * std::f64::consts::PI * cutoff_hz * dt;
    r / (r + 1.0)
}

impl OneEuro {
    /// Filters the sample `x` taken at `time`; returns the filtered value.
    pub fn filter(&mut self, x: DVec3, time: f64, s: &OneEuroSettings) -> DVec3 {
        let dt = time - self.time;
        if !self.started || !(dt > 0.0) || dt > 1.0 {
            // First sample, a repeated time or a long gap: start over.
            *self = OneEuro { value: x, speed: DVec3::ZERO, time, started: true };
            return x;
        }
        let raw_speed = (x - self.value) / dt;
        self.speed += smoothing(s.derivative_cutoff_hz, dt) * (raw_speed - self.speed);
        let cutoff = s.min_cutoff_hz + s.beta * self.speed.length();
        self.value += smoothing(cutoff, dt) * (x - self.value);
        self.time = time;
        self.value
    }

    pub fn reset(&mut self) {
        self.started = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_velocity_is_learned_and_extrapolated() {
        // Without relaxation and noise-free samples of x = 10 + 200 t, the filter converges to the
        // line, and its prediction 50 ms ahead is the line's value there.
        let s = MotionSettings { velocity_time_constant_s: f64::INFINITY, ..MotionSettings::default() };
        let line = |t: f64| DVec3::new(10.0 + 200.0 * t, -5.0, 3.0 * t);
        let mut track = MarkerTrack::start(line(0.0), 0.0, &s);
        for k in 1..=60 {
            let t = k as f64 / 60.0;
            track.update(line(t), t, &s);
        }
        assert!((track.velocity - DVec3::new(200.0, 0.0, 3.0)).length() < 0.05, "{}", track.velocity);
        let (p, var) = track.predict(1.05, &s);
        assert!((p - line(1.05)).length() < 0.01, "{p}");
        assert!(var > track.covariance[0], "uncertainty grows with the horizon");
    }

    #[test]
    fn relaxation_stops_an_unseen_marker() {
        // With τ, the extrapolated displacement is bounded by τ·v.
        let s = MotionSettings { velocity_time_constant_s: 0.2, ..MotionSettings::default() };
        let mut track = MarkerTrack::start(DVec3::ZERO, 0.0, &s);
        track.velocity = DVec3::new(100.0, 0.0, 0.0);
        let (far, _) = track.predict(100.0, &s);
        assert!((far.x - 20.0).abs() < 1e-9, "{far}");
        let (near, _) = track.predict(0.01, &s);
        // τ(1 − e^(−Δt/τ))·v = 0.2·(1 − e^(−0.05))·100.
        assert!((near.x - 0.2 * (1.0 - (-0.05f64).exp()) * 100.0).abs() < 1e-12);
    }

    #[test]
    fn a_swinging_marker_is_predicted_on_its_arc() {
        // A marker 90 mm from the pivot moving tangentially at 300 mm/s, no relaxation: the
        // straight line leaves the circle, the swing keeps the radius (no radial velocity) and
        // the direction of the straight-line prediction.
        let s = MotionSettings { velocity_time_constant_s: f64::INFINITY, ..MotionSettings::default() };
        let pivot = DVec3::new(10.0, 20.0, 30.0);
        let mut track = MarkerTrack::start(pivot + DVec3::new(90.0, 0.0, 0.0), 0.0, &s);
        track.velocity = DVec3::new(0.0, 300.0, 0.0);
        let (line, _) = track.predict(0.1, &s);
        assert!(((line - pivot).length() - (90.0f64.powi(2) + 30.0f64.powi(2)).sqrt()).abs() < 1e-9);
        let (arc, var) = track.predict_about(0.1, &s, pivot, f64::INFINITY);
        assert!(((arc - pivot).length() - 90.0).abs() < 1e-9, "{arc}");
        assert!(((arc - pivot).normalize() - (line - pivot).normalize()).length() < 1e-12);
        assert_eq!(var, track.predict(0.1, &s).1);
        // A radial velocity of 100 mm/s adds 10 mm of radius in 0.1 s.
        track.velocity = DVec3::new(100.0, 300.0, 0.0);
        let (arc, _) = track.predict_about(0.1, &s, pivot, f64::INFINITY);
        assert!(((arc - pivot).length() - 100.0).abs() < 1e-9, "{arc}");
        // At the pivot: the straight-line prediction.
        let at_pivot = MarkerTrack::start(pivot, 0.0, &s);
        assert_eq!(at_pivot.predict_about(0.1, &s, pivot, f64::INFINITY), at_pivot.predict(0.1, &s));
    }

    #[test]
    fn kalman_gain_matches_the_scalar_formula() {
        // One update from a known prior: x⁺ = x + P/(P + R)·(z − x).
        let s = MotionSettings::default();
        let mut track = MarkerTrack::start(DVec3::ZERO, 0.0, &s);
        track.covariance = [4.0, 0.0, 0.0];
        let s0 = MotionSettings { acceleration_density: 1.0e4, measurement_noise_mm: 1.0, ..s };
        track.update(DVec3::new(5.0, 0.0, 0.0), 0.0, &s0);
        assert!((track.position.x - 4.0).abs() < 1e-12); // 4/(4+1)·5
        assert!((track.covariance[0] - 0.8).abs() < 1e-12); // (1 − 0.8)·4
    }

    #[test]
    fn one_euro_smooths_at_rest_and_follows_a_ramp() {
        let s = OneEuroSettings::default();
        let mut f = OneEuro::default();
        // Alternating ±1 mm noise around 0: the output stays well inside ±1.
        let mut worst: f64 = 0.0;
        for k in 0..240 {
            let t = k as f64 / 120.0;
            let y = f.filter(DVec3::new(if k % 2 == 0 { 1.0 } else { -1.0 }, 0.0, 0.0), t, &s);
            if k > 120 {
                worst = worst.max(y.x.abs());
            }
        }
        assert!(worst < 0.2, "{worst}");
        // A fast ramp (500 mm/s): the lag is a few mm, far less than the 1 Hz cut-off would give (80 mm).
        let mut f = OneEuro::default();
        let mut y = DVec3::ZERO;
        for k in 0..240 {
            let t = k as f64 / 120.0;
            y = f.filter(DVec3::new(500.0 * t, 0.0, 0.0), t, &s);
        }
        let lag = 500.0 * 239.0 / 120.0 - y.x;
        assert!(lag > 0.0 && lag < 15.0, "{lag}");
    }
}
