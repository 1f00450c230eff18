//! Exact branch and bound for small instances. Robots are branched in order of their best
//! single value; the bound adds to the partial `W` each remaining robot's best marginal gain at
//! the current state, which by submodularity is at least what any completion can add.

use super::{Clock, Run, SolveError, greedy, local};
use crate::model::{Evaluator, Problem};

/// Refuse instances whose full search tree (Π_i (candidates_i + 1)) is larger than this.
pub const EXACT_LIMIT: f64 = 1e10;

/// Size of the full search tree.
pub fn tree_size(pb: &Problem) -> f64 {
    (0..pb.robots())
        .map(|i| (pb.candidates(i).len() + 1) as f64)
        .product()
}

struct Search<'a> {
    order: Vec<usize>,
    best_value: f64,
    best: Vec<Option<usize>>,
    nodes: u64,
    eps: f64,
    clock: &'a Clock,
    timed_out: bool,
    options: Vec<Vec<(f64, Option<usize>)>>,
}

/// Best feasible marginal gain of robot `i` now (0 = idle).
fn best_gain(ev: &Evaluator<'_>, i: usize) -> f64 {
    let pb = ev.problem();
    let mut best = 0.0f64;
    for &j in pb.candidates(i) {
        let j = j as usize;
        if ev.count(j) < pb.capacity(j) && ev.budget_allows(pb.cost(i, j)) {
            best = best.max(ev.gain_of_joining(i, j));
        }
    }
    best
}

impl Search<'_> {
    fn dfs(&mut self, ev: &mut Evaluator<'_>, depth: usize) {
        self.nodes += 1;
        if self.nodes.is_multiple_of(4096) && self.clock.expired() {
            self.timed_out = true;
        }
        if self.timed_out {
            return;
        }
        if depth == self.order.len() {
            if ev.value() > self.best_value + self.eps {
                self.best_value = ev.value();
                self.best = ev.assignment();
            }
            return;
        }
        let rest: f64 = self.order[depth..].iter().map(|&i| best_gain(ev, i)).sum();
        if ev.value() + rest <= self.best_value + self.eps {
            return;
        }
        let pb = ev.problem();
        let i = self.order[depth];
        let mut opts = std::mem::take(&mut self.options[depth]);
        opts.clear();
        for &j in pb.candidates(i) {
            let j = j as usize;
            if ev.count(j) < pb.capacity(j) && ev.budget_allows(pb.cost(i, j)) {
                opts.push((ev.gain_of_joining(i, j), Some(j)));
            }
        }
        opts.sort_by(|a, b| b.0.total_cmp(&a.0));
        opts.push((0.0, None));
        for &(_, to) in &opts {
            ev.apply_move(i, to);
            self.dfs(ev, depth + 1);
            ev.apply_move(i, None);
            if self.timed_out {
                break;
            }
        }
        self.options[depth] = opts;
    }
}

pub(crate) fn branch_and_bound(pb: &Problem, clock: &Clock) -> Result<Run, SolveError> {
    let size = tree_size(pb);
    if size > EXACT_LIMIT {
        return Err(SolveError::TooLargeForExact {
            size,
            limit: EXACT_LIMIT,
        });
    }
    let n = pb.robots();
    let (mut start, _) = greedy::best_greedy(pb);
    local::descend(&mut start, clock);
    let mut order: Vec<usize> = (0..n).collect();
    let single: Vec<f64> = (0..n)
        .map(|i| {
            pb.candidates(i)
                .iter()
                .map(|&j| pb.weights()[j as usize] * pb.e(i, j as usize))
                .fold(0.0, f64::max)
        })
        .collect();
    order.sort_by(|&a, &b| single[b].total_cmp(&single[a]).then(a.cmp(&b)));
    let mut search = Search {
        order,
        best_value: start.value(),
        best: start.assignment(),
        nodes: 0,
        eps: local::epsilon(&start),
        clock,
        timed_out: false,
        options: vec![Vec::new(); n],
    };
    let mut ev = Evaluator::new(pb);
    search.dfs(&mut ev, 0);
    if search.timed_out {
        return Err(SolveError::ExactTimeLimit {
            nodes: search.nodes,
        });
    }
    Ok(Run {
        assignment: search.best,
        iterations: search.nodes,
        proved: true,
        trace: Vec::new(),
        upper_bound: None,
    })
}
