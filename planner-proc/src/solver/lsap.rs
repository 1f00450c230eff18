//! Rectangular linear assignment on `f64` weights by shortest augmenting paths (Jonker–Volgenant
//! as reformulated by Crouse 2016, the method behind SciPy's `linear_sum_assignment`). The copy
//! search runs hundreds of these per second; `pathfinding`'s Hungarian method wants integer
//! weights on a matrix padded with one dummy column per row and spent four fifths of the search
//! time there.

/// Maximum-weight matching of `rows` to `cols` on a dense row-major `weights` matrix; an entry
/// that is not positive (or not finite) is never used. Returns each row's column, `None` for a
/// row left unmatched.
pub(crate) fn max_weight_matching(rows: usize, cols: usize, weights: &[f64]) -> Vec<Option<usize>> {
    debug_assert_eq!(weights.len(), rows * cols);
    // Every cost is at most zero (weight zero = unmatched), so a full matching of the rows is
    // as good as any partial one; columns of weight zero make the matrix as wide as it is tall.
    let width = cols.max(rows);
    let cost = |r: usize, c: usize| -> f64 {
        if c < cols {
            let w = weights[r * cols + c];
            if w > 0.0 && w.is_finite() { -w } else { 0.0 }
        } else {
            0.0
        }
    };
    let mut u = vec![0.0f64; rows];
    let mut v = vec![0.0f64; width];
    let mut shortest = vec![f64::INFINITY; width];
    let mut path = vec![usize::MAX; width];
    let mut col_of = vec![usize::MAX; rows];
    let mut row_of = vec![usize::MAX; width];
    let mut in_rows = vec![false; rows];
    let mut in_cols = vec![false; width];
    let mut remaining: Vec<usize> = Vec::with_capacity(width);
    for start in 0..rows {
        shortest.fill(f64::INFINITY);
        in_rows.fill(false);
        in_cols.fill(false);
        remaining.clear();
        remaining.extend((0..width).rev());
        let (mut min_val, mut i) = (0.0f64, start);
        let sink = loop {
            in_rows[i] = true;
            let (mut index, mut lowest) = (usize::MAX, f64::INFINITY);
            for (it, &j) in remaining.iter().enumerate() {
                let r = min_val + cost(i, j) - u[i] - v[j];
                if r < shortest[j] {
                    path[j] = i;
                    shortest[j] = r;
                }
                if shortest[j] < lowest || (shortest[j] == lowest && row_of[j] == usize::MAX) {
                    lowest = shortest[j];
                    index = it;
                }
            }
            // Every cost is finite, so some column is always reachable.
            min_val = lowest;
            let j = remaining.swap_remove(index);
            in_cols[j] = true;
            if row_of[j] == usize::MAX {
                break j;
            }
            i = row_of[j];
        };
        u[start] += min_val;
        for r in 0..rows {
            if in_rows[r] && r != start {
                u[r] += min_val - shortest[col_of[r]];
            }
        }
        for c in 0..width {
            if in_cols[c] {
                v[c] -= min_val - shortest[c];
            }
        }
        let mut j = sink;
        loop {
            let r = path[j];
            row_of[j] = r;
            std::mem::swap(&mut col_of[r], &mut j);
            if r == start {
                break;
            }
        }
    }
    col_of
        .iter()
        .enumerate()
        .map(|(r, &c)| (c < cols && cost(r, c) < 0.0).then_some(c))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::max_weight_matching;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Best total weight over every matching, by brute force.
    fn brute(rows: usize, cols: usize, w: &[f64], r: usize, used: &mut Vec<bool>) -> f64 {
        if r == rows {
            return 0.0;
        }
        let mut best = brute(rows, cols, w, r + 1, used);
        for c in 0..cols {
            if !used[c] && w[r * cols + c] > 0.0 {
                used[c] = true;
                best = best.max(w[r * cols + c] + brute(rows, cols, w, r + 1, used));
                used[c] = false;
            }
        }
        best
    }

    #[test]
    fn matches_brute_force_on_small_matrices() {
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        for _ in 0..300 {
            let rows = rng.random_range(0..6);
            let cols = rng.random_range(0..6);
            let w: Vec<f64> = (0..rows * cols)
                .map(|_| {
                    if rng.random_bool(0.25) {
                        f64::NEG_INFINITY
                    } else {
                        rng.random_range(-1.0..3.0)
                    }
                })
                .collect();
            let chosen = max_weight_matching(rows, cols, &w);
            assert_eq!(chosen.len(), rows);
            let mut seen = vec![false; cols];
            let mut total = 0.0;
            for (r, c) in chosen.iter().enumerate() {
                if let Some(c) = *c {
                    assert!(!seen[c], "column {c} used twice");
                    seen[c] = true;
                    assert!(w[r * cols + c] > 0.0);
                    total += w[r * cols + c];
                }
            }
            let best = brute(rows, cols, &w, 0, &mut vec![false; cols]);
            assert!((total - best).abs() < 1e-9, "{total} vs {best}");
        }
    }
}
