//! A readable account of the last frame's identification, for diagnosing a wrong one.

use super::Tracker;
use super::identify::row_cost;
use super::settings::{PRIOR_GATE, PRIOR_PENALTY, UNASSIGNED_EXTRA};

impl Tracker {
    /// A readable account of the last frame's identification: every lit marker with its
    /// prediction (hand coordinates) and its cost for every point in reach, and what it took.
    /// For diagnosing a wrong identification; allocates.
    pub fn explain(&self) -> String {
        use std::fmt::Write as _;
        let (model, state) = (&self.model, &self.state);
        let mut s = String::new();
        let gate_sigma2 = model.settings.gate_sigma * model.settings.gate_sigma;
        for (r, row) in state.rows.iter().enumerate() {
            let (hm, h) = (&model.hands[row.hand], &state.hands[row.hand]);
            let gate = match row.prediction {
                Some(_) => gate_sigma2 + UNASSIGNED_EXTRA,
                None => PRIOR_PENALTY + PRIOR_GATE,
            };
            let _ = write!(s, "hand {} {:<10}", row.hand, row.marker.name());
            match row.prediction {
                Some((p, var)) => {
                    let _ = write!(s, " predicted [{:.1} {:.1} {:.1}] σ {:.1} mm{}", p.x, p.y, p.z, var.sqrt(), if row.tentative { " (tentative)" } else { "" });
                }
                None => s.push_str(" no track (reach geometry)"),
            }
            let _ = write!(s, ", gate {gate:.1}; costs:");
            for (c, &p_room) in state.points_room.iter().enumerate() {
                let p = h.hand_pose.inverse_transform_point(p_room);
                let cost = row_cost(hm, *row, p, &model.settings);
                let taken = if state.taken_by.get(c).copied().flatten() == Some(r) { "*" } else { "" };
                match cost {
                    Some(x) => {
                        let _ = write!(s, " {}:{x:.2}{taken}", state.point_index[c]);
                    }
                    None => {
                        let _ = write!(s, " {}:-", state.point_index[c]);
                    }
                }
            }
            s.push('\n');
        }
        for (c, &p_room) in state.points_room.iter().enumerate() {
            let _ = write!(s, "point {}: room [{:.1} {:.1} {:.1}]", state.point_index[c], p_room.x, p_room.y, p_room.z);
            for (hi, h) in state.hands.iter().enumerate().filter(|(_, h)| h.target_pose.is_some()) {
                let p = h.hand_pose.inverse_transform_point(p_room);
                let _ = write!(s, ", hand {hi} [{:.1} {:.1} {:.1}]", p.x, p.y, p.z);
                if let Some(row) = state.rows.iter().filter(|r| r.hand == hi).find_map(|r| r.prediction) {
                    let _ = write!(s, " ({:.1} mm from the first prediction)", (p - row.0).length());
                }
            }
            s.push('\n');
        }
        s
    }
}
