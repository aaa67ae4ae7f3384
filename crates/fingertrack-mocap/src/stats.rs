//! Counters of a live mocap client.

use std::collections::BTreeMap;
use std::fmt;

/// How many problems are reported as messages before only counting them.
pub const MAX_MESSAGES: u64 = 10;

/// A frame number this far or more below the last one starts the count anew (the system started
/// a new measurement or looped a playback); closer below, the frame is late (out of order).
pub const RESTART_WINDOW: u64 = 100;

/// What a client received and what went wrong, by reason.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StreamStats {
    /// Packets received (of every kind).
    pub packets: u64,
    /// Frames delivered.
    pub frames: u64,
    /// Packets rejected (truncated, wrong sizes, unknown version or kind): counted by reason.
    pub rejected: u64,
    /// Frames the counter skipped: gaps in the frame numbers.
    pub dropped: u64,
    /// Frames that came after a later one (not delivered).
    pub out_of_order: u64,
    /// Connections opened after the first.
    pub reconnects: u64,
    /// Times the frame numbers started again lower (a new measurement, a looped playback).
    pub restarts: u64,
    /// Connection attempts that failed, or connections that broke.
    pub connection_failures: u64,
    /// Reason → count, over rejections and connection failures.
    pub reasons: BTreeMap<String, u64>,
    problems: u64,
    messages: Vec<String>,
    last_frame: Option<u64>,
}

impl StreamStats {
    /// Counts a rejected packet; the first few give a message.
    pub fn reject(&mut self, reason: &str, detail: impl fmt::Display) {
        self.rejected += 1;
        self.problem(format!("packet: {reason}"), format!("packet rejected ({reason}): {detail}"));
    }

    /// Counts a failed connection attempt or a broken connection.
    pub fn connection_failed(&mut self, reason: &str, detail: impl fmt::Display) {
        self.connection_failures += 1;
        self.problem(format!("connection: {reason}"), format!("{reason}: {detail}"));
    }

    fn problem(&mut self, key: String, message: String) {
        *self.reasons.entry(key).or_default() += 1;
        self.problems += 1;
        if self.problems <= MAX_MESSAGES {
            self.messages.push(message);
        } else if self.problems == MAX_MESSAGES + 1 {
            self.messages.push("more input problems; only counting them from now on (see the summary)".into());
        }
    }

    /// A message for the user (always given).
    pub fn say(&mut self, message: impl Into<String>) {
        self.messages.push(message.into());
    }

    /// Messages since the last call.
    pub fn take_messages(&mut self) -> Vec<String> {
        std::mem::take(&mut self.messages)
    }

    /// Checks a frame number against the last one delivered: gaps are counted as dropped, a
    /// number not above the last as out of order, one [`RESTART_WINDOW`] or more below it as a
    /// restart of the count. True when the frame is to be delivered.
    pub fn sequence(&mut self, number: u64) -> bool {
        match self.last_frame {
            Some(last) if number + RESTART_WINDOW <= last => {
                self.restarts += 1;
                *self.reasons.entry("frame numbers started again".into()).or_default() += 1;
                self.last_frame = Some(number);
                true
            }
            Some(last) if number <= last => {
                self.out_of_order += 1;
                false
            }
            Some(last) => {
                self.dropped += number - last - 1;
                self.last_frame = Some(number);
                true
            }
            None => {
                self.last_frame = Some(number);
                true
            }
        }
    }

    /// Forgets the last frame number (a new connection may start counting anew).
    pub fn restart_sequence(&mut self) {
        self.last_frame = None;
    }

    /// One line, then one line per reason.
    pub fn summary(&self) -> String {
        let mut s = format!(
            "{} packets, {} frames, {} rejected, {} dropped (frame-number gaps), {} out of order, {} reconnects",
            self.packets, self.frames, self.rejected, self.dropped, self.out_of_order, self.reconnects
        );
        for (reason, n) in &self.reasons {
            s += &format!("\n  {n:>8} × {reason}");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_and_reordering_are_counted() {
        let mut s = StreamStats::default();
        assert!(s.sequence(10));
        assert!(s.sequence(11));
        assert!(s.sequence(15)); // 12, 13, 14 lost
        assert!(!s.sequence(13)); // late
        assert!(!s.sequence(15)); // duplicate
        assert!(s.sequence(16));
        assert_eq!((s.dropped, s.out_of_order), (3, 2));
        s.restart_sequence();
        assert!(s.sequence(1));
        // A new measurement: numbers far below the last start the count again.
        assert!(s.sequence(5000));
        assert!(!s.sequence(4901)); // 99 below: late
        assert!(s.sequence(4900)); // 100 below: a restart
        assert!(s.sequence(4901));
        assert_eq!((s.restarts, s.out_of_order), (1, 3));
    }

    #[test]
    fn messages_are_bounded_counts_are_not() {
        let mut s = StreamStats::default();
        for i in 0..50 {
            s.reject("truncated", i);
        }
        assert_eq!(s.rejected, 50);
        assert_eq!(s.reasons["packet: truncated"], 50);
        assert_eq!(s.take_messages().len() as u64, MAX_MESSAGES + 1);
    }
}
