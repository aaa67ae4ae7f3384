//! Identification: which lit marker each point is, by cost, gates and a joint assignment (the passes for points beyond the tight gates are in `open_points`), with thumb pairs, ambiguity and relabelling.

use super::TrackerState;
use super::model::{HandModel, TrackerModel};
use super::predict::{marker_pivot, predict_marker, score_predictors, synergy_blend, thumb_pivot};
use super::settings::*;
use super::PointAssignment;
use crate::anatomy::{Finger, MarkerSite};
use crate::long_finger::LongFingerIkSeed;
use crate::motion::{MarkerTrack, MotionSettings};
use crate::thumb::{self, ThumbIkSeed};
use glam::DVec3;

/// The pairs of long fingers (long indices) checked for swapped young tracks.
pub(super) const LONG_PAIRS: [(usize, usize); 6] = [(0, 1), (1, 2), (2, 3), (0, 2), (1, 3), (0, 3)];

#[derive(Clone, Copy, Debug)]
pub(super) struct Row {
    pub(super) hand: usize,
    /// Index of the hand in its assignment group.
    pub(super) local_hand: usize,
    pub(super) marker: MarkerSite,
    /// Live track: predicted position (hand coordinates) and its variance (mm², with the floor).
    pub(super) prediction: Option<(DVec3, f64)>,
    /// The track is young ([`CONFIRM_UPDATES`]): the reach geometry may still relabel it.
    pub(super) tentative: bool,
    /// Live track: the radius (mm) of its physiological gate about the prediction, from the
    /// time since it was last measured ([`TrackerSettings::finger_speed_mm_s`]).
    pub(super) reach_mm: f64,
    /// A long finger's live track: the centre (hand coordinates) and variance (mm², with the
    /// floor) of its wide gate ([`TrackerState::take_in_wide_gate`]).
    pub(super) wide_gate: Option<(DVec3, f64)>,
}

impl Row {
    /// A live track past its tentative start: its identity is no longer open to the reach geometry.
    pub(super) fn confirmed(&self) -> bool {
        self.prediction.is_some() && !self.tentative
    }
}

/// Exchanges two markers' names in a hand's assignments of this frame (after their tracks were swapped).
pub(super) fn swap_assignment_labels(assignments: &mut [PointAssignment], hand: usize, a: MarkerSite, b: MarkerSite) {
    for pa in assignments.iter_mut().filter(|pa| pa.hand == hand) {
        if pa.marker == a {
            pa.marker = b;
        } else if pa.marker == b {
            pa.marker = a;
        }
    }
}


impl TrackerState {
    /// Continuity keeps identities through crossings, but it also keeps a wrong first guess: a
    /// finger's marker re-acquired while its neighbour's was hidden. While at least one of two
    /// long fingers' tracks is young, the hand's reach geometry votes, frame by frame, on whether
    /// their two measured markers are swapped; a clear, sustained vote swaps the tracks.
    pub(super) fn relabel_young_tracks(&mut self, model: &TrackerModel, now: f64) {
        let slack = model.settings.reach_slack_mm;
        for (hi, (hm, h)) in model.hands.iter().zip(self.hands.iter_mut()).enumerate() {
            if h.target_pose.is_none() {
                continue;
            }
            for (k, &(a, b)) in LONG_PAIRS.iter().enumerate() {
                let (ma, mb) = (Finger::LONG[a].tip_marker(), Finger::LONG[b].tip_marker());
                let (Some(pa), Some(pb)) = (h.markers[ma.index()].seen, h.markers[mb.index()].seen) else { continue };
                let young = |m: MarkerSite| now - h.markers[m.index()].started < YOUNG_TRACK_S;
                if !young(ma) && !young(mb) {
                    h.swap_evidence[k] = (0.0, 0);
                    continue;
                }
                let cost = |m: MarkerSite, p: DVec3| prior_cost(hm, m, p, slack).unwrap_or(PRIOR_GATE).min(PRIOR_GATE);
                let advantage = cost(ma, pa) + cost(mb, pb) - cost(ma, pb) - cost(mb, pa);
                let (mean, n) = h.swap_evidence[k];
                let n = n + 1;
                let mean = mean + (advantage - mean) / f64::from(n.min(RELABEL_FRAMES));
                h.swap_evidence[k] = (mean, n);
                if n >= RELABEL_FRAMES && mean > RELABEL_EVIDENCE {
                    h.markers.swap(ma.index(), mb.index());
                    h.long_ik_seeds[a] = LongFingerIkSeed::default();
                    h.long_ik_seeds[b] = LongFingerIkSeed::default();
                    h.swap_evidence[k] = (0.0, 0);
                    self.stats.relabels += 1;
                    swap_assignment_labels(&mut self.assignments, hi, ma, mb);
                }
            }
        }
    }

    /// Assigns the points of one group (root hand `root`) to the lit markers of its hands.
    pub(super) fn assign_group(&mut self, model: &TrackerModel, hands: std::ops::Range<usize>, points: std::ops::Range<usize>, frame_number: u64, now: f64) {
        self.group_hands.clear();
        for k in hands {
            let hi = self.hand_order[k].1;
            self.hands[hi].local = self.group_hands.len();
            self.group_hands.push(hi);
        }
        self.group_points.clear();
        self.group_points.extend(self.point_order[points].iter().map(|(_, pi)| *pi));
        let gp = self.group_points.len();
        // The group's points in each of its hands' coordinates, where in reach.
        self.group_points_hand.clear();
        self.group_points_hand.resize(self.group_hands.len() * gp, DVec3::NAN);
        for &hi in &self.group_hands {
            let h = &self.hands[hi];
            let from = self.candidates.partition_point(|&(c, _)| c < hi);
            for &(c, pi) in &self.candidates[from..] {
                if c != hi {
                    break;
                }
                if let Ok(lc) = self.group_points.binary_search(&pi) {
                    self.group_points_hand[h.local * gp + lc] = h.hand_pose.inverse_transform_point(self.points_room[pi]);
                }
            }
        }
        // Rows: the lit markers of the group's hands, with their predictions.
        let first_row = self.rows.len();
        let settings = &model.settings;
        let floor2 = settings.prediction_floor_mm * settings.prediction_floor_mm;
        for &hi in &self.group_hands {
            let (hm, h) = (&model.hands[hi], &mut self.hands[hi]);
            let slot = h.phase.slot_of_frame(&hm.device, frame_number);
            for &m in &hm.device.slots[slot] {
                let pivot = thumb_pivot(hm, m);
                let mi = m.index();
                if h.markers[mi].track.active && now - h.markers[mi].track.time > settings.lost_after_s {
                    h.markers[mi].track.active = false;
                }
                // A long finger unseen for a while: the prediction it will be solved from (the
                // motion model blended with the other fingers' bending, [`synergy_blend`]) centres
                // its wide gate, widened by how far the two disagree. (Its own gate keeps the
                // motion model: centred on the blend, two fingers side by side in a fist with
                // three slots and faults took each other's points.)
                let synergy = match m.finger().long_index() {
                    Some(li) if h.markers[mi].track.active && !settings.hold_last => {
                        let motion = predict_marker(&h.markers[mi].track, now, &settings.motion, marker_pivot(hm, m)).0;
                        synergy_blend(hm, h, li, motion, now).map(|(p, d2)| (p, d2 * GATE_DISAGREEMENT_WEIGHT))
                    }
                    _ => None,
                };
                let mem = &h.markers[mi];
                let wide_gate = (mem.track.active && m.finger().long_index().is_some()).then(|| {
                    let wide = MotionSettings { acceleration_density: settings.long_finger_wide_gate_acceleration_density, ..settings.motion };
                    let (p, var) = mem.track.predict(now, &wide);
                    match synergy {
                        Some((blend, extra)) => (blend, var + extra + floor2),
                        None => (p, var + floor2),
                    }
                });
                let prediction = mem.track.active.then(|| {
                    let (p, mut var) = predict_marker(&mem.track, now, &settings.motion, marker_pivot(hm, m));
                    if pivot.is_some() {
                        // A thumb marker: its gate grows faster than the motion model assumes.
                        let gate_motion = MotionSettings { acceleration_density: settings.thumb_gate_acceleration_density, ..settings.motion };
                        var = mem.track.predict(now, &gate_motion).1;
                    }
                    (p, var + floor2)
                });
                let tentative = prediction.is_some() && mem.updates < CONFIRM_UPDATES;
                let reach_mm = if mem.track.active {
                    settings.gate_sigma * settings.prediction_floor_mm + settings.finger_speed_mm_s * (now - mem.track.time).max(0.0)
                } else {
                    0.0
                };
                self.rows.push(Row { hand: hi, local_hand: h.local, marker: m, prediction, tentative, wide_gate, reach_mm });
            }
        }
        let nrows = self.rows.len() - first_row;
        if nrows == 0 || gp == 0 {
            return;
        }
        self.find_thumb_pairs(model, first_row);
        let gate_sigma2 = settings.gate_sigma * settings.gate_sigma;
        let (hands, models) = (&self.hands, &model.hands);
        let rows = &self.rows[first_row..];
        let points_hand = &self.group_points_hand;
        let row_gate = |r: usize| match rows[r].prediction {
            Some(_) => gate_sigma2 + UNASSIGNED_EXTRA,
            None => PRIOR_PENALTY + PRIOR_GATE,
        };
        let cost = |r: usize, c: usize| {
            let row = rows[r];
            let h = &hands[row.hand];
            let base = row_cost(&models[row.hand], row, points_hand[row.local_hand * gp + c], settings);
            match (row.marker.finger(), h.thumb_pair) {
                // The thumb's two markers, found as a pair: each row is drawn to its point.
                (Finger::Thumb, Some((tip, nail))) => {
                    let own = if row.marker == MarkerSite::ThumbTip { tip } else { nail };
                    if c == own { Some(base.map_or(PRIOR_PENALTY, |x| x.min(PRIOR_PENALTY))) } else { base.map(|x| x + THUMB_PAIR_MISS) }
                }
                _ => base,
            }
        };
        let assignment = self.assigner.solve_gated(nrows, gp, row_gate, cost);
        for (r, a) in assignment.iter().enumerate() {
            if let Some(lc) = *a {
                self.taken_by[self.group_points[lc]] = Some(first_row + r);
            }
        }
        self.take_in_wide_gate(model, first_row);
        self.take_by_common_shift(model, first_row);
        while self.take_in_reach(model, first_row) > 0 {}
        self.take_in_order(model, first_row);
        self.check_group(model, first_row);
        self.mark_missed_near(model, first_row);
    }

    /// For each hand of the group whose two thumb markers are lit without confirmed tracks, the
    /// pair of the group's points that best fits a thumb: two points at the markers' fixed
    /// separation (± 6 mm) whose labelling as tip and nail gives thumb joint angles inside the
    /// range of motion. The reach geometry of a single point hardly tells a thumb marker from a
    /// long finger's; the pair does.
    fn find_thumb_pairs(&mut self, model: &TrackerModel, first_row: usize) {
        let gp = self.group_points.len();
        for k in 0..self.group_hands.len() {
            let hi = self.group_hands[k];
            self.hands[hi].thumb_pair = None;
            let unconfirmed = |m: MarkerSite| self.rows[first_row..].iter().any(|r| r.hand == hi && r.marker == m && !r.confirmed());
            if !unconfirmed(MarkerSite::ThumbTip) || !unconfirmed(MarkerSite::ThumbNail) {
                continue;
            }
            let (hm, h) = (&model.hands[hi], &self.hands[hi]);
            let Some(t) = &hm.profile.thumb else { continue };
            let sep = t.geometry.marker_separation();
            let slack = model.settings.reach_slack_mm;
            let mut best = (f64::INFINITY, None);
            for a in 0..gp {
                let pa = self.group_points_hand[h.local * gp + a];
                let Some(ca) = prior_cost(hm, MarkerSite::ThumbTip, pa, slack) else { continue };
                for b in 0..gp {
                    let pb = self.group_points_hand[h.local * gp + b];
                    if a == b || !((pa - pb).length() - sep).abs().lt(&THUMB_PAIR_FIND_MM) {
                        continue;
                    }
                    let Some(cb) = prior_cost(hm, MarkerSite::ThumbNail, pb, slack) else { continue };
                    let implausible = thumb_implausibility(&t.geometry, pa, pb);
                    if implausible > THUMB_PAIR_IMPLAUSIBLE_DEG {
                        continue;
                    }
                    let score = ca + cb + implausible / THUMB_LABEL_MARGIN_DEG;
                    if score < best.0 {
                        best = (score, Some((a, b)));
                    }
                }
            }
            self.hands[hi].thumb_pair = best.1;
        }
    }

    /// Swaps avoided, ambiguous pairs and impossible thumb pairs in one group's assignment (rows
    /// from `first_row` on; the group's scratch buffers are current).
    fn check_group(&mut self, model: &TrackerModel, first_row: usize) {
        let gp = self.group_points.len();
        let nrows = self.rows.len() - first_row;
        // Local column of each row's point.
        let mut column_of = [usize::MAX; 64];
        let checked = nrows.min(column_of.len());
        for (lc, &pi) in self.group_points.iter().enumerate() {
            if let Some(r) = self.taken_by[pi]
                && r - first_row < checked
            {
                column_of[r - first_row] = lc;
            }
        }
        let ph = |row: Row, lc: usize| self.group_points_hand[row.local_hand * gp + lc];
        // The costs the assignment used (row index local to the group).
        let assigner = &self.assigner;
        let cost = |r: usize, lc: usize| assigner.pair_cost(r, lc);
        let mut ambiguous = [false; 64];
        let mut drop = [false; 64];
        for a in 0..checked {
            let ca = column_of[a];
            if ca == usize::MAX {
                continue;
            }
            let ra = self.rows[first_row + a];
            // The point nearest to this marker's prediction went to another marker?
            if let Some((pred, _)) = ra.prediction {
                let mut nearest = (f64::INFINITY, usize::MAX);
                for lc in 0..gp {
                    let d = (ph(ra, lc) - pred).length_squared();
                    if d < nearest.0 {
                        nearest = (d, lc);
                    }
                }
                if nearest.1 != ca && nearest.1 != usize::MAX && self.taken_by[self.group_points[nearest.1]].is_some() {
                    self.stats.swaps_avoided += 1;
                }
            }
            for b in a + 1..checked {
                let cb = column_of[b];
                if cb == usize::MAX {
                    continue;
                }
                let rb = self.rows[first_row + b];
                let (Some(kept_a), Some(kept_b)) = (cost(a, ca), cost(b, cb)) else { continue };
                if let (Some(sw_a), Some(sw_b)) = (cost(a, cb), cost(b, ca))
                    && sw_a + sw_b - (kept_a + kept_b) < AMBIGUITY_MARGIN
                {
                    self.stats.ambiguous += 1;
                    ambiguous[a] = true;
                    ambiguous[b] = true;
                }
                // Two thumb markers of one hand must keep their separation.
                if ra.hand == rb.hand && ra.marker.finger() == Finger::Thumb && rb.marker.finger() == Finger::Thumb {
                    let Some(t) = &model.hands[ra.hand].profile.thumb else { continue };
                    let d = (ph(ra, ca) - ph(rb, cb)).length();
                    if (d - t.geometry.marker_separation()).abs() > THUMB_PAIR_TOLERANCE_MM {
                        // Drop the less likely one: a guess from the reach geometry before a tracked one, else the costlier.
                        let drop_a = match (ra.prediction.is_some(), rb.prediction.is_some()) {
                            (false, true) => true,
                            (true, false) => false,
                            _ => kept_a > kept_b,
                        };
                        drop[if drop_a { a } else { b }] = true;
                        self.stats.thumb_pair_rejections += 1;
                    }
                }
            }
        }
        // Markers without a confirmed track keep the fingers' side-by-side order: of two long
        // fingers of one hand, the one nearer the thumb has the point nearer the thumb. (The reach
        // geometry alone can tie when a finger is abducted toward its neighbour; confirmed tracks
        // are left alone, so fingers that cross while tracked keep their identities.)
        for a in 0..checked {
            for b in a + 1..checked {
                let (ra, rb) = (self.rows[first_row + a], self.rows[first_row + b]);
                let (ca, cb) = (column_of[a], column_of[b]);
                let (Some(la), Some(lb)) = (ra.marker.finger().long_index(), rb.marker.finger().long_index()) else { continue };
                if ra.hand != rb.hand || ca == usize::MAX || cb == usize::MAX || ra.confirmed() || rb.confirmed() || drop[a] || drop[b] {
                    continue;
                }
                let h = &model.hands[ra.hand];
                let Some(side) = h.long_index[la].zip(h.long_index[lb]).map(|(ka, kb)| {
                    (h.profile.long_fingers[ka].geometry.thumbward + h.profile.long_fingers[kb].geometry.thumbward).normalize()
                }) else {
                    continue;
                };
                let (sa, sb) = (ph(ra, ca).dot(side), ph(rb, cb).dot(side));
                // la < lb: finger a is nearer the thumb, so its point should be too.
                let inverted = if la < lb { sa < sb - ORDER_MARGIN_MM } else { sb < sa - ORDER_MARGIN_MM };
                if inverted && cost(a, cb).is_some() && cost(b, ca).is_some() {
                    column_of.swap(a, b);
                    self.taken_by[self.group_points[column_of[a]]] = Some(first_row + a);
                    self.taken_by[self.group_points[column_of[b]]] = Some(first_row + b);
                    self.stats.relabels += 1;
                }
            }
        }
        for r in 0..checked {
            let row = self.rows[first_row + r];
            if ambiguous[r] {
                self.hands[row.hand].markers[row.marker.index()].ambiguous = true;
            }
            if drop[r] {
                self.taken_by[self.group_points[column_of[r]]] = None;
            }
        }
    }
}

/// Normalised cost of giving point `p` (hand coordinates) to a lit marker, or None if impossible.
pub(super) fn row_cost(h: &HandModel, row: Row, p: DVec3, settings: &TrackerSettings) -> Option<f64> {
    if !p.is_finite() {
        return None;
    }
    let prior = prior_cost(h, row.marker, p, settings.reach_slack_mm)?;
    let by_geometry = (prior <= PRIOR_GATE).then_some(PRIOR_PENALTY + prior);
    match (prediction_cost(h, row, p, settings), row.confirmed()) {
        (Some(c), true) => Some(c),
        (None, true) => None,
        (Some(c), false) => Some(by_geometry.map_or(c, |g| g.min(c))),
        (None, false) => by_geometry,
    }
}

/// Cost of `p` given the row's prediction, None without one or beyond `gate_mm`: the negative
/// log-likelihood of a 3-D Gaussian up to a constant, d²/σ² + 3·ln(σ²/σ_floor²), so that of two
/// markers claiming a point the one with the sharper prediction wins at equal normalised distance,
/// plus a weak pull toward the reach geometry ([`ANATOMY_WEIGHT`]).
pub(super) fn prediction_cost(h: &HandModel, row: Row, p: DVec3, settings: &TrackerSettings) -> Option<f64> {
    let (pred, var) = row.prediction?;
    let d2 = (p - pred).length_squared();
    if d2 > settings.gate_mm * settings.gate_mm || d2 > settings.gate_sigma * settings.gate_sigma * var {
        return None;
    }
    let floor2 = settings.prediction_floor_mm * settings.prediction_floor_mm;
    let anatomy = prior_cost(h, row.marker, p, settings.reach_slack_mm).unwrap_or(PRIOR_GATE).min(PRIOR_GATE);
    Some(d2 / var + spread_cost(var, floor2) + ANATOMY_WEIGHT * anatomy)
}

/// 3·ln(σ²/σ_floor²): the cost of a prediction's spread.
fn spread_cost(var: f64, floor2: f64) -> f64 {
    3.0 * (var / floor2).max(1.0).ln()
}

/// Normalised reach-geometry cost of point `p` (hand coordinates) for marker `m`, None when out of reach.
pub(super) fn prior_cost(h: &HandModel, m: MarkerSite, p: DVec3, slack: f64) -> Option<f64> {
    match m.finger().long_index() {
        Some(li) => {
            let g = &h.profile.long_fingers[h.long_index[li]?].geometry;
            let rel = p - g.mcp;
            let reach = rel.length();
            if reach > g.straight_distance() + slack || reach < h.fold_reach[li] - slack {
                return None;
            }
            let off_plane = rel.dot(g.thumbward) / PLANE_SIGMA_MM;
            Some(off_plane * off_plane)
        }
        None => {
            let t = &h.profile.thumb.as_ref()?.geometry;
            let rel = p - t.cmc;
            let d = rel.length();
            if d > t.straight_distance() + slack {
                return None;
            }
            let expected = if m == MarkerSite::ThumbTip { 0.85 * t.straight_distance() } else { 0.85 * t.straight_distance() - t.marker_separation() };
            let radial = (d - expected) / THUMB_DISTANCE_SIGMA_MM;
            let off_plane = rel.dot(t.plane_normal) / THUMB_PLANE_SIGMA_MM;
            Some(radial * radial + off_plane * off_plane)
        }
    }
}

/// How far (degrees) the thumb's joint angles fall outside their range of motion for a labelling
/// of its two markers ([`thumb::range_violation_deg`]), the plane's sign from the calibrated plane
/// alone: the mirror rule of [`thumb::inverse`] would make a swapped labelling look plausible.
fn thumb_implausibility(geom: &crate::thumb::ThumbGeometry, tip: DVec3, nail: DVec3) -> f64 {
    let mut state = ThumbIkSeed::default();
    match thumb::inverse_sign_continuous(geom, tip, nail, &mut state) {
        Ok(s) => thumb::range_violation_deg(s.pose.mcp_angle.to_degrees(), s.pose.ip_angle.to_degrees()),
        Err(_) => f64::INFINITY,
    }
}


impl TrackerState {
    /// Folds this frame's assigned points into their markers' tracks and lists the assignments;
    /// counts identified points and ghosts.
    pub(super) fn fold_measurements(&mut self, model: &TrackerModel, now: f64) {
        let settings = &model.settings;
        let np = self.points_room.len();
        self.assignments.clear();
        let mut assigned = 0u64;
        for c in 0..np {
            let Some(r) = self.taken_by[c] else { continue };
            let row = self.rows[r];
            let (hm, h) = (&model.hands[row.hand], &mut self.hands[row.hand]);
            let p = h.hand_pose.inverse_transform_point(self.points_room[c]);
            // A tentative track that took a point its prediction would have gated out took it by
            // the reach geometry: it restarts there.
            let relabelled = row.tentative && !h.markers[row.marker.index()].wide_gated && prediction_cost(hm, row, p, settings).is_none();
            let jumped = h.markers[row.marker.index()].reach_gated;
            if !relabelled && !jumped {
                score_predictors(hm, h, row.marker, p, now, settings);
            }
            let pivot = thumb_pivot(hm, row.marker);
            if !relabelled && h.markers[row.marker.index()].track.active {
                // How far the prediction the finger was solved with missed this point.
                let track = &h.markers[row.marker.index()].track;
                let age = now - track.time;
                let mut predicted = predict_marker(track, now, &settings.motion, marker_pivot(hm, row.marker)).0;
                if let Some(li) = row.marker.finger().long_index()
                    && !settings.hold_last
                    && let Some((blend, _)) = synergy_blend(hm, h, li, predicted, now)
                {
                    predicted = blend;
                }
                h.surprise.observe(row.marker, (p - predicted).length(), age, now);
            }
            let mem = &mut h.markers[row.marker.index()];
            mem.seen = Some(p);
            mem.last_seen = p;
            mem.missed_near = false;
            if jumped {
                // Taken in the physiological gate: the track restarts there as a new one (its
                // finger is reported again from the next measurement: a single far point, a
                // reflection while the marker is hidden, never moves a finger), the time its
                // identity was set kept.
                mem.track = MarkerTrack::start(p, now, &settings.motion);
                mem.updates = 1;
            } else if mem.track.active && !relabelled {
                let motion = &settings.motion;
                if pivot.is_some() {
                    mem.prior = Some((predict_marker(&mem.track, now, motion, pivot).0, now - mem.track.time));
                }
                mem.track.update(p, now, motion);
                mem.updates = mem.updates.saturating_add(1);
            } else {
                mem.track = MarkerTrack::start(p, now, &settings.motion);
                mem.updates = 1;
                mem.started = now;
            }
            self.assignments.push(PointAssignment { point: self.point_index[c], hand: row.hand, marker: row.marker });
            assigned += 1;
        }
        self.stats.identified += assigned;
        if self.hands.iter().any(|h| h.target_pose.is_some()) {
            self.stats.ghosts += np as u64 - assigned;
        } else {
            self.stats.points_without_target += np as u64;
        }
    }

    /// Until a thumb pair has confirmed tracks, its two markers are told apart by anatomy: the
    /// labelling whose inverse kinematics gives joint angles inside the thumb's range (the
    /// reach geometry hardly tells the tip from the nail, 20 mm apart on one phalanx).
    pub(super) fn label_thumbs_by_anatomy(&mut self, model: &TrackerModel) {
        for r in 0..self.rows.len() {
            let row = self.rows[r];
            if row.marker != MarkerSite::ThumbTip || row.confirmed() {
                continue;
            }
            let (hm, h) = (&model.hands[row.hand], &mut self.hands[row.hand]);
            let (ti, ni) = (MarkerSite::ThumbTip.index(), MarkerSite::ThumbNail.index());
            let nail_unconfirmed = self.rows.iter().any(|o| o.hand == row.hand && o.marker == MarkerSite::ThumbNail && !o.confirmed());
            if let (Some(t), Some(a), Some(b), true) = (&hm.profile.thumb, h.markers[ti].seen, h.markers[ni].seen, nail_unconfirmed)
                && thumb_implausibility(&t.geometry, b, a) + THUMB_LABEL_MARGIN_DEG < thumb_implausibility(&t.geometry, a, b)
            {
                h.markers.swap(ti, ni);
                swap_assignment_labels(&mut self.assignments, row.hand, MarkerSite::ThumbTip, MarkerSite::ThumbNail);
            }
        }
    }
}
