//! Minimum-cost assignment of points to markers (the Hungarian method with potentials), with a
//! gate: a pair whose cost exceeds the gate is never made, and a row may stay unassigned.
//!
//! Buffers are kept between calls, so the per-frame path does not allocate once warm.

/// Reusable solver for rectangular assignment problems.
#[derive(Clone, Debug, Default)]
pub struct Assigner {
    cost: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    p: Vec<usize>,
    way: Vec<usize>,
    minv: Vec<f64>,
    used: Vec<bool>,
    result: Vec<Option<usize>>,
    /// The last problem's size and forbidden-pair marker, for [`Assigner::pair_cost`].
    shape: (usize, usize),
    forbidden: f64,
}

impl Assigner {
    pub fn new() -> Self {
        Self::default()
    }

    /// Solves: assign each of `rows` rows to at most one of `cols` columns, each column to at most
    /// one row, minimising the total cost, where `cost(r, c)` is the cost of a pair (`None` or a
    /// value above `gate` forbids it) and leaving a row unassigned costs `gate`. Returns, per row,
    /// the chosen column.
    pub fn solve(&mut self, rows: usize, cols: usize, gate: f64, cost: impl FnMut(usize, usize) -> Option<f64>) -> &[Option<usize>] {
        self.solve_gated(rows, cols, |_| gate, cost)
    }

    /// The cost of pairing row `r` with column `c` in the last problem solved, None when the pair
    /// was forbidden (no cost, or beyond the row's gate).
    pub fn pair_cost(&self, r: usize, c: usize) -> Option<f64> {
        let (rows, cols) = self.shape;
        if r >= rows || c >= cols {
            return None;
        }
        let x = self.cost[r * (cols + rows) + c];
        (x < self.forbidden).then_some(x)
    }

    /// As [`Assigner::solve`], with a gate of its own for each row: `gate(r)` is the largest cost
    /// row `r` may take and the cost of leaving it unassigned.
    pub fn solve_gated(
        &mut self,
        rows: usize,
        cols: usize,
        gate: impl Fn(usize) -> f64,
        mut cost: impl FnMut(usize, usize) -> Option<f64>,
    ) -> &[Option<usize>] {
        self.result.clear();
        self.result.resize(rows, None);
        if rows == 0 || cols == 0 {
            return &self.result;
        }
        // Columns: the real ones, then one private "unassigned" column per row.
        let m = cols + rows;
        let n = rows;
        let largest_gate = (0..n).map(&gate).fold(0.0f64, f64::max);
        let forbidden = largest_gate * 4.0 + 1e9;
        self.shape = (rows, cols);
        self.forbidden = forbidden;
        self.cost.clear();
        self.cost.resize(n * m, forbidden);
        for r in 0..n {
            let g = gate(r);
            for c in 0..cols {
                if let Some(x) = cost(r, c)
                    && x.is_finite()
                    && x <= g
                {
                    self.cost[r * m + c] = x;
                }
            }
            self.cost[r * m + cols + r] = g;
        }
        // Hungarian method (rows 1..=n, columns 1..=m; index 0 is the virtual start).
        self.u.clear();
        self.u.resize(n + 1, 0.0);
        self.v.clear();
        self.v.resize(m + 1, 0.0);
        self.p.clear();
        self.p.resize(m + 1, 0);
        self.way.clear();
        self.way.resize(m + 1, 0);
        for i in 1..=n {
            self.p[0] = i;
            let mut j0 = 0usize;
            self.minv.clear();
            self.minv.resize(m + 1, f64::INFINITY);
            self.used.clear();
            self.used.resize(m + 1, false);
            loop {
                self.used[j0] = true;
                let i0 = self.p[j0];
                let mut delta = f64::INFINITY;
                let mut j1 = 0usize;
                for j in 1..=m {
                    if !self.used[j] {
                        let cur = self.cost[(i0 - 1) * m + (j - 1)] - self.u[i0] - self.v[j];
                        if cur < self.minv[j] {
                            self.minv[j] = cur;
                            self.way[j] = j0;
                        }
                        if self.minv[j] < delta {
                            delta = self.minv[j];
                            j1 = j;
                        }
                    }
                }
                for j in 0..=m {
                    if self.used[j] {
                        self.u[self.p[j]] += delta;
                        self.v[j] -= delta;
                    } else {
                        self.minv[j] -= delta;
                    }
                }
                j0 = j1;
                if self.p[j0] == 0 {
                    break;
                }
            }
            loop {
                let j1 = self.way[j0];
                self.p[j0] = self.p[j1];
                j0 = j1;
                if j0 == 0 {
                    break;
                }
            }
        }
        for j in 1..=cols {
            let i = self.p[j];
            if i > 0 && self.cost[(i - 1) * m + (j - 1)] <= gate(i - 1) {
                self.result[i - 1] = Some(j - 1);
            }
        }
        &self.result
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Exhaustive optimum over all partial injective maps (the independent oracle).
    fn brute(rows: usize, cols: usize, gate: f64, c: &[f64]) -> f64 {
        brute_gated(rows, cols, &vec![gate; rows], c)
    }

    #[test]
    fn picks_the_global_optimum_not_the_greedy_one() {
        // Greedy would give row 0 column 0 (cost 1) and row 1 column 1 (cost 10): total 11.
        // The optimum is row 0 → 1 (2), row 1 → 0 (2): total 4.
        let c = [1.0, 2.0, 2.0, 10.0];
        let mut a = Assigner::new();
        let r = a.solve(2, 2, 100.0, |i, j| Some(c[i * 2 + j]));
        assert_eq!(r, &[Some(1), Some(0)]);
        assert_eq!((a.pair_cost(0, 1), a.pair_cost(1, 1), a.pair_cost(2, 0)), (Some(2.0), Some(10.0), None));
        let _ = a.solve(2, 2, 5.0, |i, j| Some(c[i * 2 + j]));
        assert_eq!(a.pair_cost(1, 1), None, "beyond the gate");
    }

    #[test]
    fn gate_leaves_rows_unassigned() {
        let mut a = Assigner::new();
        let r = a.solve(2, 1, 5.0, |i, _| Some(if i == 0 { 9.0 } else { 1.0 }));
        assert_eq!(r, &[None, Some(0)]);
        let r = a.solve(3, 0, 5.0, |_, _| Some(0.0));
        assert_eq!(r, &[None, None, None]);
    }

    proptest! {
        #[test]
        fn matches_exhaustive_search(rows in 1usize..5, cols in 1usize..6, gate in 1.0f64..60.0,
                                     vals in proptest::collection::vec(0.0f64..80.0, 30)) {
            let c: Vec<f64> = (0..rows * cols).map(|k| vals[k % vals.len()] + k as f64 * 1e-3).collect();
            let mut a = Assigner::new();
            let r = a.solve(rows, cols, gate, |i, j| Some(c[i * cols + j])).to_vec();
            let mut total = 0.0;
            let mut used = vec![false; cols];
            for (i, col) in r.iter().enumerate() {
                match col {
                    Some(j) => { prop_assert!(!used[*j]); used[*j] = true; prop_assert!(c[i * cols + j] <= gate); total += c[i * cols + j]; }
                    None => total += gate,
                }
            }
            prop_assert!((total - brute(rows, cols, gate, &c)).abs() < 1e-9);
        }

        #[test]
        fn row_gates_match_exhaustive_search(rows in 1usize..5, cols in 1usize..6, gates in proptest::collection::vec(1.0f64..60.0, 5),
                                             vals in proptest::collection::vec(0.0f64..80.0, 30)) {
            let c: Vec<f64> = (0..rows * cols).map(|k| vals[k % vals.len()] + k as f64 * 1e-3).collect();
            let mut a = Assigner::new();
            let r = a.solve_gated(rows, cols, |i| gates[i], |i, j| Some(c[i * cols + j])).to_vec();
            let mut total = 0.0;
            let mut used = vec![false; cols];
            for (i, col) in r.iter().enumerate() {
                match col {
                    Some(j) => { prop_assert!(!used[*j]); used[*j] = true; prop_assert!(c[i * cols + j] <= gates[i]); total += c[i * cols + j]; }
                    None => total += gates[i],
                }
            }
            prop_assert!((total - brute_gated(rows, cols, &gates, &c)).abs() < 1e-9);
        }
    }

    fn brute_gated(rows: usize, cols: usize, gates: &[f64], c: &[f64]) -> f64 {
        fn rec(r: usize, rows: usize, cols: usize, gates: &[f64], c: &[f64], used: &mut Vec<bool>) -> f64 {
            if r == rows {
                return 0.0;
            }
            let mut best = gates[r] + rec(r + 1, rows, cols, gates, c, used);
            for col in 0..cols {
                let x = c[r * cols + col];
                if !used[col] && x <= gates[r] {
                    used[col] = true;
                    best = best.min(x + rec(r + 1, rows, cols, gates, c, used));
                    used[col] = false;
                }
            }
            best
        }
        rec(0, rows, cols, gates, c, &mut vec![false; cols])
    }
}
