//! Points no tight gate held: the wide gate, the common shift, the physiological gate within the
//! finger's reach, the contest by layout among the open markers, and the markers that missed a point near them.

use super::TrackerState;
use super::identify::*;
use super::model::TrackerModel;
use super::settings::*;
use crate::anatomy::{Finger, MarkerSite};
use glam::DVec3;

impl TrackerState {
    /// Tracked markers of the group that are lit and took no point while a point no marker took
    /// lies inside their physiological gate and reach: their predictions have likely lost them
    /// ([`super::model::MarkerMemory::missed_near`], which lowers their fingers' confidence).
    pub(super) fn mark_missed_near(&mut self, model: &TrackerModel, first_row: usize) {
        let gp = self.group_points.len();
        let slack = model.settings.reach_slack_mm;
        for r in first_row..self.rows.len() {
            let row = self.rows[r];
            let Some((pred, _)) = row.prediction else { continue };
            if self.group_points.iter().any(|&pi| self.taken_by[pi] == Some(r)) {
                continue;
            }
            let near = (0..gp).any(|lc| {
                let p = self.group_points_hand[row.local_hand * gp + lc];
                self.taken_by[self.group_points[lc]].is_none()
                    && p.is_finite()
                    && (p - pred).length_squared() <= row.reach_mm * row.reach_mm
                    && prior_cost(&model.hands[row.hand], row.marker, p, slack).is_some()
            });
            if near {
                self.hands[row.hand].markers[row.marker.index()].missed_near = true;
            }
        }
    }

    /// A tracked long-finger marker that took no point may take one beyond its own gate but within
    /// its wide gate ([`TrackerSettings::long_finger_wide_gate_acceleration_density`]): a point no
    /// marker took, that no other lit marker of the group could have taken (its cost within that
    /// marker's gate, or the point inside that marker's wide gate), inside the finger's reach, and
    /// the only such point. Contested points keep
    /// the tight gates, so a finger next to another (a crossing, a fist) never takes its
    /// neighbour's point this way.
    pub(super) fn take_in_wide_gate(&mut self, model: &TrackerModel, first_row: usize) {
        let gp = self.group_points.len();
        let nrows = self.rows.len() - first_row;
        let settings = &model.settings;
        let gate_sigma2 = settings.gate_sigma * settings.gate_sigma;
        let gate_mm2 = settings.gate_mm * settings.gate_mm;
        let row_gate = |row: &Row| if row.prediction.is_some() { gate_sigma2 + UNASSIGNED_EXTRA } else { PRIOR_PENALTY + PRIOR_GATE };
        for r in 0..nrows {
            let row = self.rows[first_row + r];
            let (Some(_), Some((pred, wide))) = (row.prediction, row.wide_gate) else { continue };
            if self.group_points.iter().any(|&pi| self.taken_by[pi] == Some(first_row + r)) {
                continue;
            }
            let hm = &model.hands[row.hand];
            let mut found = None;
            for lc in 0..gp {
                if self.taken_by[self.group_points[lc]].is_some() {
                    continue;
                }
                let p = self.group_points_hand[row.local_hand * gp + lc];
                let d2 = (p - pred).length_squared();
                if !(d2 <= gate_sigma2 * wide && d2 <= gate_mm2) || prior_cost(hm, row.marker, p, settings.reach_slack_mm).is_none() {
                    continue;
                }
                let contested = (0..nrows).any(|o| {
                    let other = &self.rows[first_row + o];
                    let in_wide_gate = other.wide_gate.is_some_and(|(c, var)| {
                        let q = self.group_points_hand[other.local_hand * gp + lc];
                        (q - c).length_squared() <= gate_sigma2 * var
                    });
                    o != r && (in_wide_gate || self.assigner.pair_cost(o, lc).is_some_and(|c| c <= row_gate(other)))
                });
                if contested {
                    continue;
                }
                if found.is_some() {
                    // Two candidates: the wide gate cannot tell which.
                    found = None;
                    break;
                }
                found = Some(lc);
            }
            if let Some(lc) = found {
                self.taken_by[self.group_points[lc]] = Some(first_row + r);
                self.hands[row.hand].markers[row.marker.index()].wide_gated = true;
                self.stats.wide_gate += 1;
            }
        }
    }

    /// What the tight and wide gates left: every tracked marker that took no point against every
    /// point no marker took, each marker within its physiological gate (the distance its finger
    /// can have moved since the marker was last measured, [`TrackerSettings::finger_speed_mm_s`])
    /// and inside its finger's reach.
    /// A pair that wins both its contests clearly (the point nearest, relative to each gate, to
    /// this marker, and this marker's nearest point) is taken, however far from the prediction;
    /// a point inside exactly one such gate, that gate holding no other point, always is. What no
    /// finger can reach, or what loses a contest, stays a ghost.
    /// Fills `open_rows` (tracked markers of the group that took no point) and `open_points`
    /// (points no marker took, and that no lit marker without a track could take by the reach
    /// geometry).
    pub(super) fn find_open(&mut self, model: &TrackerModel, first_row: usize) {
        let gp = self.group_points.len();
        let slack = model.settings.reach_slack_mm;
        self.open_rows.clear();
        for r in first_row..self.rows.len() {
            if self.rows[r].prediction.is_some() && !self.group_points.iter().any(|&pi| self.taken_by[pi] == Some(r)) {
                self.open_rows.push(r);
            }
        }
        // A point that a lit marker without a track could take by the reach geometry is left to it.
        let (rows, hands, points_hand, taken_by, group_points) = (&self.rows, &model.hands, &self.group_points_hand, &self.taken_by, &self.group_points);
        let claimed_by_geometry = |lc: usize| {
            rows[first_row..].iter().enumerate().any(|(k, row)| {
                row.prediction.is_none()
                    && !group_points.iter().any(|&pi| taken_by[pi] == Some(first_row + k))
                    && prior_cost(&hands[row.hand], row.marker, points_hand[row.local_hand * gp + lc], slack).is_some_and(|c| c <= PRIOR_GATE)
            })
        };
        self.open_points.clear();
        self.open_points.extend((0..gp).filter(|&lc| taken_by[group_points[lc]].is_none() && !claimed_by_geometry(lc)));
    }

    /// Tracked markers of one hand that took no point while their points moved together (the
    /// whole hand turned against its target, a fast fist): the common displacement that most of
    /// them agree on, found from one marker's candidate point and confirmed by at least one other
    /// open marker of the hand with a point within [`SHIFT_TOLERANCE_MM`] of its prediction moved
    /// as much. The open markers then take the points nearest to their shifted predictions
    /// (within that tolerance, jointly), as measurements.
    pub(super) fn take_by_common_shift(&mut self, model: &TrackerModel, first_row: usize) {
        self.find_open(model, first_row);
        if self.open_rows.len() < 2 || self.open_points.len() < 2 {
            return;
        }
        let gp = self.group_points.len();
        let slack = model.settings.reach_slack_mm;
        let tol2 = SHIFT_TOLERANCE_MM * SHIFT_TOLERANCE_MM;
        let (rows, open_rows, open_points, points_hand) = (&self.rows, &self.open_rows, &self.open_points, &self.group_points_hand);
        let point = |r: usize, c: usize| points_hand[rows[open_rows[r]].local_hand * gp + open_points[c]];
        let in_reach = |r: usize, c: usize| {
            let row = rows[open_rows[r]];
            let p = point(r, c);
            row.prediction.is_some_and(|(pred, _)| (p - pred).length_squared() <= row.reach_mm * row.reach_mm)
                && p.is_finite()
                && prior_cost(&model.hands[row.hand], row.marker, p, slack).is_some()
        };
        let (nr, nc) = (open_rows.len(), open_points.len());
        // The best shift: (support, hand, shift).
        let mut best: (usize, usize, DVec3) = (0, usize::MAX, DVec3::ZERO);
        for r in 0..nr {
            let (Some((pred, _)), hand) = (rows[open_rows[r]].prediction, rows[open_rows[r]].hand) else { continue };
            for c in 0..nc {
                if !in_reach(r, c) {
                    continue;
                }
                let t = point(r, c) - pred;
                let support = (0..nr)
                    .filter(|&o| o != r && rows[open_rows[o]].hand == hand)
                    .filter(|&o| {
                        let q = rows[open_rows[o]].prediction.map_or(DVec3::NAN, |(p, _)| p) + t;
                        (0..nc).any(|k| k != c && (point(o, k) - q).length_squared() <= tol2 && in_reach(o, k))
                    })
                    .count();
                if support > best.0 {
                    best = (support, hand, t);
                }
            }
        }
        let (support, hand, t) = best;
        if support == 0 {
            return;
        }
        let cost = |r: usize, c: usize| {
            let row = rows[open_rows[r]];
            let (pred, _) = row.prediction?;
            let d2 = (point(r, c) - (pred + t)).length_squared();
            (row.hand == hand && d2 <= tol2 && in_reach(r, c)).then(|| d2 / tol2)
        };
        let taken = self.shift_assigner.solve(nr, nc, 1.0, cost);
        for (k, a) in taken.iter().enumerate() {
            if let Some(c) = *a {
                let r = self.open_rows[k];
                let row = self.rows[r];
                self.taken_by[self.group_points[self.open_points[c]]] = Some(r);
                self.hands[row.hand].markers[row.marker.index()].wide_gated = true;
                self.stats.common_shift += 1;
            }
        }
    }

    /// Returns how many pairs it took: a pair taken can leave another clear (a marker whose
    /// only rival for a point just took another point), so the caller repeats until none is taken.
    pub(super) fn take_in_reach(&mut self, model: &TrackerModel, first_row: usize) -> usize {
        let gp = self.group_points.len();
        let slack = model.settings.reach_slack_mm;
        self.find_open(model, first_row);
        if self.open_rows.is_empty() || self.open_points.is_empty() {
            return 0;
        }
        let (rows, open_rows, open_points, points_hand) = (&self.rows, &self.open_rows, &self.open_points, &self.group_points_hand);
        let cost = |r: usize, c: usize| {
            let row = rows[open_rows[r]];
            let p = points_hand[row.local_hand * gp + open_points[c]];
            let (pred, _) = row.prediction?;
            let d2 = (p - pred).length_squared();
            let r2 = row.reach_mm * row.reach_mm;
            (p.is_finite() && d2 <= r2 && prior_cost(&model.hands[row.hand], row.marker, p, slack).is_some()).then(|| d2 / r2)
        };
        // Only pairs that win their contests clearly: the point nearer (relative to each gate) to
        // this marker than to any other open marker by [`REACH_CONTEST_MARGIN`], and this marker
        // nearer to the point than to any other open point by as much. A point inside exactly
        // one open marker's gate, that gate holding no other open point, always wins.
        let (nr, nc) = (open_rows.len(), open_points.len());
        self.reach_pairs.clear();
        for (r, &row) in open_rows.iter().enumerate() {
            for (c, &lc) in open_points.iter().enumerate() {
                let Some(x) = cost(r, c) else { continue };
                let clear = |y: Option<f64>| y.is_none_or(|y| REACH_CONTEST_MARGIN * x < y);
                if (0..nr).all(|o| o == r || clear(cost(o, c))) && (0..nc).all(|k| k == c || clear(cost(r, k))) {
                    self.reach_pairs.push((row, lc));
                }
            }
        }
        for k in 0..self.reach_pairs.len() {
            let (r, lc) = self.reach_pairs[k];
            let row = self.rows[r];
            self.taken_by[self.group_points[lc]] = Some(r);
            self.hands[row.hand].markers[row.marker.index()].reach_gated = true;
            self.stats.physiological_gate += 1;
        }
        self.reach_pairs.len()
    }

    /// What the clear contests of [`TrackerState::take_in_reach`] left: open markers of one hand
    /// contesting as many open points, each point inside the physiological gate and reach of at
    /// least one of them and of no marker outside the set (a connected contest). The points go
    /// to the markers by the least total squared distance to their predictions, which does not
    /// depend on a displacement the markers share (a hand turning against its target, fingers
    /// moving together), so their layout decides, when every pair lies inside its marker's gate
    /// and reach. The tracks restart there, as in the physiological gate. A contest with more
    /// points than markers (a ghost among them), fewer, or markers of two hands is left alone.
    pub(super) fn take_in_order(&mut self, model: &TrackerModel, first_row: usize) {
        let gp = self.group_points.len();
        let slack = model.settings.reach_slack_mm;
        self.find_open(model, first_row);
        let (nr, nc) = (self.open_rows.len(), self.open_points.len());
        if nr < 2 || nc < 2 || nr > 16 || nc > 32 {
            return;
        }
        let (rows, open_rows, open_points, points_hand) = (&self.rows, &self.open_rows, &self.open_points, &self.group_points_hand);
        let point = |r: usize, c: usize| points_hand[rows[open_rows[r]].local_hand * gp + open_points[c]];
        let reaches = |r: usize, c: usize| {
            let row = rows[open_rows[r]];
            let p = point(r, c);
            row.prediction.is_some_and(|(pred, _)| (p - pred).length_squared() <= row.reach_mm * row.reach_mm)
                && p.is_finite()
                && prior_cost(&model.hands[row.hand], row.marker, p, slack).is_some()
        };
        // Connected contests: rows and points labelled by component (flood fill over the gates).
        let (mut row_comp, mut col_comp) = ([usize::MAX; 16], [usize::MAX; 32]);
        let mut ncomp = 0;
        for start in 0..nr {
            if row_comp[start] != usize::MAX {
                continue;
            }
            row_comp[start] = ncomp;
            let mut changed = true;
            while changed {
                changed = false;
                for (r, rc) in row_comp.iter_mut().enumerate().take(nr) {
                    for (c, cc) in col_comp.iter_mut().enumerate().take(nc) {
                        if (*rc == ncomp) == (*cc == ncomp) || !reaches(r, c) {
                            continue;
                        }
                        *rc = ncomp;
                        *cc = ncomp;
                        changed = true;
                    }
                }
            }
            ncomp += 1;
        }
        // The contests that qualify: one hand, at least two markers, as many points.
        let mut qualifies = [false; 16];
        for (comp, q) in qualifies.iter_mut().enumerate().take(ncomp) {
            let n = (0..nr).filter(|&r| row_comp[r] == comp).count();
            let m = (0..nc).filter(|&c| col_comp[c] == comp).count();
            let hand = (0..nr).find(|&r| row_comp[r] == comp).map(|r| rows[open_rows[r]].hand);
            let one_hand = (0..nr).filter(|&r| row_comp[r] == comp).all(|r| Some(rows[open_rows[r]].hand) == hand);
            *q = n >= 2 && n == m && one_hand;
        }
        if !qualifies.iter().any(|&q| q) {
            return;
        }
        // Every qualifying contest at once: pairs only within a contest, leaving a marker open
        // dearer than any pair, so that each contest is matched completely when it can be.
        let cost = |r: usize, c: usize| {
            let comp = row_comp[r];
            let (pred, _) = rows[open_rows[r]].prediction?;
            (qualifies[comp] && col_comp[c] == comp && reaches(r, c)).then(|| (point(r, c) - pred).length_squared())
        };
        let largest = (0..nr).map(|r| rows[open_rows[r]].reach_mm).fold(0.0, f64::max);
        let gate = 4.0 * largest * largest * nr as f64 + 1.0;
        let mut picks = [None; 16];
        picks[..nr].copy_from_slice(self.shift_assigner.solve(nr, nc, gate, cost));
        let mut complete = qualifies;
        for r in 0..nr {
            if picks[r].is_none() {
                complete[row_comp[r]] = false;
            }
        }
        // The markers of a contest moved together: each one's displacement within
        // [`ORDER_SHIFT_TOLERANCE_MM`] of the mean displacement of the contest's markers of its
        // kind (the long fingers, the thumb: the thumb swings about its own base).
        let kind = |r: usize| 2 * row_comp[r] + usize::from(self.rows[self.open_rows[r]].marker.finger() == Finger::Thumb);
        let mut mean_shift = [(DVec3::ZERO, 0.0f64); 32];
        for r in 0..nr {
            if let (Some(c), Some((pred, _))) = (picks[r], self.rows[self.open_rows[r]].prediction) {
                let row = self.rows[self.open_rows[r]];
                let d = self.group_points_hand[row.local_hand * gp + self.open_points[c]] - pred;
                mean_shift[kind(r)].0 += d;
                mean_shift[kind(r)].1 += 1.0;
            }
        }
        for r in 0..nr {
            if let (Some(c), Some((pred, _))) = (picks[r], self.rows[self.open_rows[r]].prediction) {
                let row = self.rows[self.open_rows[r]];
                let d = self.group_points_hand[row.local_hand * gp + self.open_points[c]] - pred;
                let (sum, n) = mean_shift[kind(r)];
                if (d - sum / n.max(1.0)).length() > ORDER_SHIFT_TOLERANCE_MM {
                    complete[row_comp[r]] = false;
                }
            }
        }
        // The matching must also be anatomical: long fingers' points in the fingers' order
        // across the hand, and a thumb marker at its separation from its partner's point.
        for a in 0..nr {
            let Some(ca) = picks[a] else { continue };
            if !complete[row_comp[a]] {
                continue;
            }
            let ra = self.rows[self.open_rows[a]];
            let hm = &model.hands[ra.hand];
            let pa = self.group_points_hand[ra.local_hand * gp + self.open_points[ca]];
            let ok = match ra.marker.finger().long_index() {
                Some(la) => (0..nr).all(|b| {
                    let rb = self.rows[self.open_rows[b]];
                    let (Some(cb), Some(lb)) = (picks[b], rb.marker.finger().long_index()) else { return true };
                    if row_comp[b] != row_comp[a] || lb <= la {
                        return true;
                    }
                    let (Some(ka), Some(kb)) = (hm.long_index[la], hm.long_index[lb]) else { return true };
                    let side = (hm.profile.long_fingers[ka].geometry.thumbward + hm.profile.long_fingers[kb].geometry.thumbward).normalize_or_zero();
                    let pb = self.group_points_hand[rb.local_hand * gp + self.open_points[cb]];
                    // Finger a is nearer the thumb: its point must not lie clearly beyond b's.
                    pa.dot(side) >= pb.dot(side) - ORDER_MARGIN_MM
                }),
                None => {
                    let partner = if ra.marker == MarkerSite::ThumbTip { MarkerSite::ThumbNail } else { MarkerSite::ThumbTip };
                    let partner_row = (first_row..self.rows.len()).find(|&r| self.rows[r].hand == ra.hand && self.rows[r].marker == partner);
                    let open_partner = (0..nr).find(|&b| Some(self.open_rows[b]) == partner_row);
                    let partner_point = match open_partner {
                        Some(b) if complete[row_comp[b]] => picks[b].map(|cb| self.open_points[cb]),
                        Some(_) => None,
                        None => partner_row.and_then(|pr| (0..gp).find(|&lc| self.taken_by[self.group_points[lc]] == Some(pr))),
                    };
                    match (partner_point, &hm.profile.thumb) {
                        (Some(lc), Some(t)) => {
                            let q = self.group_points_hand[ra.local_hand * gp + lc];
                            ((pa - q).length() - t.geometry.marker_separation()).abs() <= THUMB_PAIR_TOLERANCE_MM
                        }
                        _ => false,
                    }
                }
            };
            if !ok {
                complete[row_comp[a]] = false;
            }
        }
        for r in 0..nr {
            let Some(c) = picks[r] else { continue };
            if !complete[row_comp[r]] {
                continue;
            }
            let (ri, lc) = (self.open_rows[r], self.open_points[c]);
            let row = self.rows[ri];
            self.taken_by[self.group_points[lc]] = Some(ri);
            self.hands[row.hand].markers[row.marker.index()].reach_gated = true;
            self.stats.physiological_gate += 1;
        }
    }
}
