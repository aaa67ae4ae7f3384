//! The clients' reconnect policy: the wait before the next connection attempt, from
//! [`MIN_BACKOFF`] doubling up to [`MAX_BACKOFF`], back to the minimum once a connection works,
//! and the count of reconnects.

use crate::stats::StreamStats;
use std::time::{Duration, Instant};

/// First wait before connecting (or asking a server) again.
pub const MIN_BACKOFF: Duration = Duration::from_millis(250);
/// Longest wait between connection attempts.
pub const MAX_BACKOFF: Duration = Duration::from_secs(5);

/// When a client may try to connect next, and how often it has connected.
#[derive(Clone, Debug)]
pub struct Reconnect {
    backoff: Duration,
    next_attempt: Instant,
    connections: u64,
}

impl Reconnect {
    /// No connection yet; the first attempt may be made at once.
    pub fn new() -> Reconnect {
        Reconnect { backoff: MIN_BACKOFF, next_attempt: Instant::now(), connections: 0 }
    }

    /// The wait that [`Reconnect::failed`] will set.
    pub fn backoff(&self) -> Duration {
        self.backoff
    }

    /// When the next attempt may be made.
    pub fn next_attempt(&self) -> Instant {
        self.next_attempt
    }

    /// An attempt was made (or a connection broke): the next one comes after the current wait,
    /// and the wait after that is twice as long (at most [`MAX_BACKOFF`]).
    pub fn failed(&mut self) {
        self.next_attempt = Instant::now() + self.backoff;
        self.lengthen();
    }

    /// Doubles the wait (at most [`MAX_BACKOFF`]) without moving the next attempt.
    pub fn lengthen(&mut self) {
        self.backoff = (self.backoff * 2).min(MAX_BACKOFF);
    }

    /// The next attempt may be made at once (the wait stays as it is).
    pub fn try_now(&mut self) {
        self.next_attempt = Instant::now();
    }

    /// A connection works: the wait is back to [`MIN_BACKOFF`], the frame numbers start afresh,
    /// and every connection after the first counts as a reconnect.
    pub fn connected(&mut self, stats: &mut StreamStats) {
        self.connections += 1;
        if self.connections > 1 {
            stats.reconnects += 1;
        }
        stats.restart_sequence();
        self.backoff = MIN_BACKOFF;
    }
}

impl Default for Reconnect {
    fn default() -> Reconnect {
        Reconnect::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wait_doubles_to_its_cap_and_a_connection_resets_it() {
        let mut r = Reconnect::new();
        let mut stats = StreamStats::default();
        let mut waits = Vec::new();
        for _ in 0..7 {
            waits.push(r.backoff().as_millis());
            r.failed();
        }
        // 250 ms doubling: 250, 500, 1000, 2000, 4000, then held at 5000.
        assert_eq!(waits, [250, 500, 1000, 2000, 4000, 5000, 5000]);
        assert!(r.next_attempt() > Instant::now());
        r.connected(&mut stats);
        assert_eq!(r.backoff(), MIN_BACKOFF);
        assert_eq!(stats.reconnects, 0, "the first connection is not a reconnect");
        r.failed();
        r.connected(&mut stats);
        assert_eq!(stats.reconnects, 1);
        r.try_now();
        assert!(r.next_attempt() <= Instant::now());
    }
}
