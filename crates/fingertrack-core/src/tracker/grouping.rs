//! Hand grouping: which hands can reach each point (a spatial grid of reach spheres), and the groups of hands that share points.

use super::TrackerState;
use super::model::TrackerModel;
use glam::DVec3;

impl TrackerState {
    pub(super) fn find(&mut self, mut h: usize) -> usize {
        while self.parent[h] != h {
            self.parent[h] = self.parent[self.parent[h]];
            h = self.parent[h];
        }
        h
    }

    /// Fills `candidates` (which tracked hands' reach spheres hold each point, by a grid of
    /// cells twice the largest sphere's radius) and unites the hands that share a point.
    pub(super) fn find_candidates(&mut self, model: &TrackerModel) {
        let nh = self.hands.len();
        self.parent.clear();
        self.parent.extend(0..nh);
        self.candidates.clear();
        self.grid.clear();
        self.point_group.clear();
        self.point_group.resize(self.points_room.len(), usize::MAX);
        let largest = model.hands.iter().zip(&self.hands).filter(|(_, h)| h.target_pose.is_some()).map(|(m, _)| m.reach_radius).fold(0.0, f64::max);
        if !(largest > 0.0) || self.points_room.is_empty() {
            return;
        }
        let cell = 2.0 * largest;
        let key = |p: DVec3| [(p.x / cell).floor() as i64, (p.y / cell).floor() as i64, (p.z / cell).floor() as i64];
        for (hi, (m, h)) in model.hands.iter().zip(&self.hands).enumerate() {
            if h.target_pose.is_none() {
                continue;
            }
            let c = h.hand_pose.transform_point(m.reach_centre);
            let (lo, hi_k) = (key(c - DVec3::splat(m.reach_radius)), key(c + DVec3::splat(m.reach_radius)));
            for x in lo[0]..=hi_k[0] {
                for y in lo[1]..=hi_k[1] {
                    for z in lo[2]..=hi_k[2] {
                        self.grid.push(([x, y, z], hi));
                    }
                }
            }
        }
        self.grid.sort_unstable();
        for (pi, &p) in self.points_room.iter().enumerate() {
            let k = key(p);
            let start = self.grid.partition_point(|(c, _)| *c < k);
            for &(c, hi) in &self.grid[start..] {
                if c != k {
                    break;
                }
                let (m, h) = (&model.hands[hi], &self.hands[hi]);
                if (h.hand_pose.transform_point(m.reach_centre) - p).length_squared() <= m.reach_radius * m.reach_radius {
                    self.candidates.push((hi, pi));
                }
            }
        }
        self.candidates.sort_unstable();
        // Unite the hands of each point.
        for k in 0..self.candidates.len() {
            let (hi, pi) = self.candidates[k];
            match self.point_group[pi] {
                usize::MAX => self.point_group[pi] = hi,
                other => {
                    let (a, b) = (self.find(other), self.find(hi));
                    if a != b {
                        self.parent[a.max(b)] = a.min(b);
                    }
                }
            }
        }
        for pi in 0..self.points_room.len() {
            if self.point_group[pi] != usize::MAX {
                self.point_group[pi] = self.find(self.point_group[pi]);
            }
        }
    }


    /// Sorts the tracked hands and the reachable points by group (`hand_order`, `point_order`),
    /// so that each group is one run of each.
    pub(super) fn order_groups(&mut self) {
        // Hands and points sorted by group, so that each group is one run of each.
        self.hand_order.clear();
        for hi in 0..self.hands.len() {
            if self.hands[hi].target_pose.is_some() {
                let root = self.find(hi);
                self.hand_order.push((root, hi));
            }
        }
        self.hand_order.sort_unstable();
        self.point_order.clear();
        self.point_order.extend(self.point_group.iter().enumerate().filter(|(_, g)| **g != usize::MAX).map(|(pi, g)| (*g, pi)));
        self.point_order.sort_unstable();
    }

    /// The next group after the runs ending at `(h0, p0)`: its hands `h0..h1` in `hand_order`
    /// and its points `p0..p1` in `point_order`; None after the last.
    pub(super) fn next_group(&self, h0: usize, mut p0: usize) -> Option<(std::ops::Range<usize>, std::ops::Range<usize>)> {
        let &(root, _) = self.hand_order.get(h0)?;
        let h1 = h0 + self.hand_order[h0..].iter().take_while(|(r, _)| *r == root).count();
        while p0 < self.point_order.len() && self.point_order[p0].0 < root {
            p0 += 1;
        }
        let p1 = p0 + self.point_order[p0..].iter().take_while(|(r, _)| *r == root).count();
        Some((h0..h1, p0..p1))
    }
}
