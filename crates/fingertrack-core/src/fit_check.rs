//! Does the profile fit the stream? A profile of another hand, a device file with the wrong
//! target or fingers, or a slot schedule that is not the one the markers flash in do not make the
//! tracker fail: it keeps running, calls most points ghosts and reports fingers `predicted` or
//! `lost` for ever. [`FitMonitor`] watches for exactly that, frame by frame, and words a warning
//! that names the likely causes:
//!
//! - **most points are ghosts**: over a window of [`WINDOW_S`] seconds, more than
//!   [`GHOST_SHARE`] of the points near a tracked hand went to no finger (at least
//!   [`MIN_POINTS`] points in the window);
//! - **fingers never measured**: a finger of a hand whose target is seen has not been measured
//!   for [`UNMEASURED_S`] seconds.
//!
//! Each condition warns when it begins, not again while it lasts, and again after it cleared (a
//! finger measured, a window with less than half that ghost share); at most one warning every
//! [`QUIET_S`] seconds.

use crate::anatomy::Finger;

/// Seconds per ghost window.
pub const WINDOW_S: f64 = 5.0;
/// Share of ghost points in a window that raises the warning.
pub const GHOST_SHARE: f64 = 0.5;
/// Fewest points in a window for the ghost share to count.
pub const MIN_POINTS: u64 = 20;
/// Seconds a finger of a seen hand may go unmeasured before the warning.
pub const UNMEASURED_S: f64 = 5.0;
/// Seconds after a warning in which conditions that begin are not warned about again (they stay
/// noted: a finger warned about is warned about again only after it was measured).
pub const QUIET_S: f64 = 30.0;

/// The likely causes, as the warning names them.
pub const CAUSES: &str = "Likely causes: the profile is of another hand or another strapping of the markers (calibrate again: fingertrack calibrate), the device file names the wrong target or fingers (docs/device.md), or the device file's slot schedule (slots, slot_phase) is not the one the markers flash in";

/// Watches one tracker's frames; see the module documentation. Per frame: [`FitMonitor::begin_frame`],
/// [`FitMonitor::finger`] for every solvable finger of every hand whose target is seen, then
/// [`FitMonitor::end_frame`]. Allocates only when it warns.
#[derive(Clone, Debug, Default)]
pub struct FitMonitor {
    window_start: Option<f64>,
    points: u64,
    ghosts: u64,
    ghost_alarm: bool,
    last_now: Option<f64>,
    dt: f64,
    /// Per hand, per finger (interface order): seconds tracked without a measurement, and
    /// whether the warning for it was given.
    unmeasured: Vec<[(f64, bool); 5]>,
    /// Per hand, per finger: its condition holds and has not been warned about.
    pending: Vec<[bool; 5]>,
    now: f64,
    last_warning: Option<f64>,
    /// Warnings given.
    pub warnings: u64,
}

impl FitMonitor {
    /// Starts a frame at time `now` (s) of a tracker with `hands` hands.
    pub fn begin_frame(&mut self, now: f64, hands: usize) {
        self.dt = self.last_now.map_or(0.0, |t| (now - t).clamp(0.0, 0.5));
        self.last_now = Some(now);
        self.now = now;
        if self.unmeasured.len() != hands {
            self.unmeasured = vec![[(0.0, false); 5]; hands];
            self.pending = vec![[false; 5]; hands];
        }
        for p in &mut self.pending {
            *p = [false; 5];
        }
    }

    /// A finger of hand `hand`, whose target is seen in this frame: measured or not.
    pub fn finger(&mut self, hand: usize, finger: Finger, measured: bool) {
        let Some(row) = self.unmeasured.get_mut(hand) else { return };
        let (secs, alarmed) = &mut row[finger.index()];
        if measured {
            *secs = 0.0;
            *alarmed = false;
        } else {
            *secs += self.dt;
            if *secs >= UNMEASURED_S && !*alarmed {
                self.pending[hand][finger.index()] = true;
            }
        }
    }

    /// Ends the frame: `points` of it were near a tracked hand, `ghosts` of those went to no
    /// finger. A warning when a condition begins.
    pub fn end_frame(&mut self, points: u64, ghosts: u64) -> Option<String> {
        let now = self.now;
        self.points += points;
        self.ghosts += ghosts;
        let start = *self.window_start.get_or_insert(now);
        let mut ghost_share = None;
        if now - start >= WINDOW_S || now < start {
            if self.points >= MIN_POINTS {
                let share = self.ghosts as f64 / self.points as f64;
                if share > GHOST_SHARE && !self.ghost_alarm {
                    ghost_share = Some(share);
                } else if share < GHOST_SHARE / 2.0 {
                    self.ghost_alarm = false;
                }
            }
            self.window_start = Some(now);
            self.points = 0;
            self.ghosts = 0;
        }
        let any_pending = self.pending.iter().any(|p| p.contains(&true));
        if ghost_share.is_none() && !any_pending {
            return None;
        }
        if self.last_warning.is_some_and(|t| (0.0..QUIET_S).contains(&(now - t))) {
            return None;
        }
        let unmeasured: Vec<&str> = Finger::ALL.iter().filter(|f| self.pending.iter().any(|p| p[f.index()])).map(|f| f.name()).collect();
        // Warned: latch what was warned about.
        self.last_warning = Some(now);
        self.warnings += 1;
        if ghost_share.is_some() {
            self.ghost_alarm = true;
        }
        for (h, p) in self.pending.iter().enumerate() {
            for f in Finger::ALL {
                if p[f.index()] {
                    self.unmeasured[h][f.index()].1 = true;
                }
            }
        }
        let mut what = Vec::new();
        if let Some(share) = ghost_share {
            what.push(format!("{:.0} % of the points near the hand in the last {WINDOW_S:.0} s went to no finger (ghosts)", 100.0 * share));
        }
        if !unmeasured.is_empty() {
            what.push(format!("{} not measured for {UNMEASURED_S:.0} s while the hand target was seen", unmeasured.join(", ")));
        }
        Some(format!("THE PROFILE DOES NOT FIT THIS STREAM: {}. {CAUSES}.", what.join("; ")))
    }

    /// [`FitMonitor::begin_frame`], [`FitMonitor::finger`] and [`FitMonitor::end_frame`] in one
    /// call: per hand `None` when its target is not seen, else its fingers and whether each was
    /// measured.
    pub fn observe(&mut self, now: f64, points: u64, ghosts: u64, hands: &[Option<&[(Finger, bool)]>]) -> Option<String> {
        self.begin_frame(now, hands.len());
        for (h, seen) in hands.iter().enumerate() {
            for (f, measured) in seen.iter().flat_map(|s| s.iter()) {
                self.finger(h, *f, *measured);
            }
        }
        self.end_frame(points, ghosts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fingers(measured: &[bool; 5]) -> Vec<(Finger, bool)> {
        Finger::ALL.iter().copied().zip(measured.iter().copied()).collect()
    }

    /// A well-fitting stream never warns; most points ghosts warns once, at the end of the
    /// first window, and again only after a good window.
    #[test]
    fn ghosts_warn_once_per_episode() {
        let mut m = FitMonitor::default();
        let all = fingers(&[true; 5]);
        let hands = [Some(&all[..])];
        for i in 0..600 {
            assert_eq!(m.observe(i as f64 / 60.0, 5, 0, &hands), None);
        }
        let mut warned = Vec::new();
        for i in 600..1500 {
            if let Some(w) = m.observe(i as f64 / 60.0, 5, 4, &hands) {
                warned.push((i, w));
            }
        }
        assert_eq!(warned.len(), 1, "{warned:?}");
        assert!(warned[0].1.contains("80 % of the points") && warned[0].1.contains("slot schedule"), "{}", warned[0].1);
        // Recovered, then bad again: a second warning, once the quiet time after the first
        // (at 15 s) is over.
        for i in 1500..2000 {
            assert_eq!(m.observe(i as f64 / 60.0, 5, 0, &hands), None);
        }
        assert!((2000..2650).all(|i| m.observe(i as f64 / 60.0, 5, 5, &hands).is_none()), "within 30 s of the first");
        assert!((2650..3600).any(|i| m.observe(i as f64 / 60.0, 5, 5, &hands).is_some()));
        assert_eq!(m.warnings, 2);
    }

    /// A finger never measured while its hand is seen warns after 5 s (time with the target
    /// missing does not count); measured fingers and a hand out of view do not.
    #[test]
    fn unmeasured_fingers_warn_after_five_seconds_of_a_seen_hand() {
        let mut m = FitMonitor::default();
        let some = fingers(&[false, false, true, true, true]);
        let mut first = None;
        for i in 0..400 {
            let t = i as f64 / 60.0;
            // The target is missing for the first second.
            let hands = if i < 60 { [None] } else { [Some(&some[..])] };
            if let Some(w) = m.observe(t, 4, 0, &hands) {
                first.get_or_insert((t, w));
            }
        }
        let (t, w) = first.expect("a warning");
        assert!((5.9..6.1).contains(&t), "warned at {t} s");
        assert!(w.contains("thumb, index not measured for 5 s"), "{w}");
        assert!(!w.contains("ghosts"), "{w}");
    }
}
