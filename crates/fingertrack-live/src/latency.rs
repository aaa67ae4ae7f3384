//! A fixed-size latency histogram (memory stays flat over any run): 1 µs bins up to 2 ms, then
//! 1 ms bins up to 10 s; longer values land in the last bin.

use std::time::Duration;

const FINE_US: usize = 2000;
const COARSE_MS: usize = 10_000;

/// Counts of latencies, with percentiles.
#[derive(Clone, Debug)]
pub struct LatencyHistogram {
    fine: Vec<u64>,
    coarse: Vec<u64>,
    count: u64,
    max_ns: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram { fine: vec![0; FINE_US], coarse: vec![0; COARSE_MS], count: 0, max_ns: 0 }
    }
}

impl LatencyHistogram {
    /// Adds one latency.
    pub fn add(&mut self, d: Duration) {
        let ns = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
        let us = (ns / 1000) as usize;
        if us < FINE_US {
            self.fine[us] += 1;
        } else {
            self.coarse[(us / 1000).min(COARSE_MS - 1)] += 1;
        }
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Latencies added.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The largest latency added.
    pub fn max(&self) -> Duration {
        Duration::from_nanos(self.max_ns)
    }

    /// The upper edge of the bin holding the `q`-quantile (0 < q ≤ 1), in µs; None when empty.
    pub fn quantile_us(&self, q: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, n) in self.fine.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return Some((i + 1) as f64);
            }
        }
        for (i, n) in self.coarse.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return Some(((i + 1) * 1000) as f64);
            }
        }
        Some(self.max_ns as f64 / 1000.0)
    }

    /// Forgets everything (for per-interval figures).
    pub fn clear(&mut self) {
        self.fine.iter_mut().for_each(|n| *n = 0);
        self.coarse.iter_mut().for_each(|n| *n = 0);
        self.count = 0;
        self.max_ns = 0;
    }

    /// "p50 8 µs, p99 21 µs, max 140 µs".
    pub fn summary(&self) -> String {
        match (self.quantile_us(0.5), self.quantile_us(0.99)) {
            (Some(p50), Some(p99)) => format!("p50 ≤ {p50:.0} µs, p99 ≤ {p99:.0} µs, max {:.0} µs", self.max_ns as f64 / 1000.0),
            _ => "no frames".to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_bin_upper_edges() {
        let mut h = LatencyHistogram::default();
        assert_eq!(h.quantile_us(0.5), None);
        // 1..=100 µs, each once (plus 0.5 µs into the first bin).
        for us in 1..=100u64 {
            h.add(Duration::from_nanos(us * 1000 + 500));
        }
        assert_eq!(h.count(), 100);
        assert_eq!(h.quantile_us(0.5), Some(51.0)); // the 50th value is 50.5 µs, bin [50, 51)
        assert_eq!(h.quantile_us(0.99), Some(100.0));
        assert_eq!(h.quantile_us(1.0), Some(101.0));
        // A slow one lands in the millisecond bins.
        h.add(Duration::from_micros(3500));
        assert_eq!(h.quantile_us(1.0), Some(4000.0));
        assert_eq!(h.max(), Duration::from_micros(3500));
        h.add(Duration::from_secs(60));
        assert_eq!(h.quantile_us(1.0), Some(10_000_000.0));
        h.clear();
        assert_eq!(h.count(), 0);
    }
}
