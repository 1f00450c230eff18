//! The weapons of a problem (robots with identical rows are copies of one weapon) and an
//! assignment held as counts: how many copies of each weapon shoot at each target. Copies are
//! interchangeable, so counts are the whole state; nothing searches over which copy goes where.

use crate::model::{IDLE, ObjectiveKind, Problem};
use std::collections::HashMap;

/// Robots grouped into weapons: robots with bit-identical `e` and cost rows.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Weapons {
    /// Robots of each weapon, ascending; weapons ordered by their first robot.
    pub members: Vec<Vec<usize>>,
}

impl Weapons {
    /// Groups the robots of `pb` by identical rows.
    pub fn detect(pb: &Problem) -> Self {
        let (n, m) = (pb.robots(), pb.goals());
        let mut index: HashMap<Vec<u64>, usize> = HashMap::with_capacity(n);
        let mut members: Vec<Vec<usize>> = Vec::new();
        for i in 0..n {
            let key: Vec<u64> = (0..m)
                .flat_map(|j| [pb.e(i, j).to_bits(), pb.cost(i, j).to_bits()])
                .collect();
            let w = *index.entry(key).or_insert_with(|| {
                members.push(Vec::new());
                members.len() - 1
            });
            members[w].push(i);
        }
        Self { members }
    }

    /// Number of weapons.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// No weapons (no robots).
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// Uses (copies) of weapon `w`.
    pub fn uses(&self, w: usize) -> u32 {
        self.members[w].len() as u32
    }
}

/// Whether the copy solver applies to `pb`: the plain weapon–target form (saturating, no
/// budget, no binding capacity, every `e < 1`) with at least one weapon of two or more copies.
/// Returns the weapons when it does. The cheap tests come first, so that problems of another
/// form (the swarm's, with budgets and distinct robots) never pay for the grouping.
pub fn weapons_if_applicable(pb: &Problem) -> Option<Weapons> {
    let plain = pb.objective_kind() == ObjectiveKind::Saturating
        && pb.budget().is_none()
        && !pb.has_capacity()
        && pb.robots() > 1
        && pb.goals() > 0;
    if !plain || (0..pb.robots()).any(|i| (0..pb.goals()).any(|j| pb.e(i, j) >= 1.0)) {
        return None;
    }
    let weapons = Weapons::detect(pb);
    (weapons.len() < pb.robots()).then_some(weapons)
}

/// An assignment as counts `x[w][j]` with per-target log-survival sums; the surviving value
/// `S = Σ_j V_j exp(L_j)` is kept up to date in O(1) per added or removed copy.
#[derive(Debug, Clone)]
pub(crate) struct Shots<'a> {
    pub pb: &'a Problem,
    /// Targets.
    pub m: usize,
    /// Uses per weapon.
    pub mu: Vec<u32>,
    /// `ln(1 - e)` per (weapon, target); 0 for ineligible pairs.
    pub lq: Vec<f64>,
    /// `V_j e` per (weapon, target); 0 for ineligible pairs (so they never gain).
    pub ve: Vec<f64>,
    /// Eligibility per (weapon, target).
    pub ok: Vec<bool>,
    /// Counts per (weapon, target).
    pub x: Vec<u32>,
    /// Copies in use per weapon.
    pub used: Vec<u32>,
    /// `L_j = Σ_w x_wj ln(1 - e_wj)`.
    pub logs: Vec<f64>,
    /// `exp(L_j)`.
    pub surv: Vec<f64>,
    /// `S`.
    pub value: f64,
}

impl<'a> Shots<'a> {
    /// No copy in use.
    pub fn new(pb: &'a Problem, weapons: &Weapons) -> Self {
        let (nw, m) = (weapons.len(), pb.goals());
        let mut lq = vec![0.0; nw * m];
        let mut ve = vec![0.0; nw * m];
        let mut ok = vec![false; nw * m];
        for (w, rows) in weapons.members.iter().enumerate() {
            let i = rows[0];
            for j in 0..m {
                let k = w * m + j;
                ok[k] = pb.eligible(i, j);
                if ok[k] {
                    lq[k] = (1.0 - pb.e(i, j)).ln();
                    ve[k] = pb.weights()[j] * pb.e(i, j);
                }
            }
        }
        let value = pb.total_weight();
        Self {
            pb,
            m,
            mu: (0..nw).map(|w| weapons.uses(w)).collect(),
            lq,
            ve,
            ok,
            x: vec![0; nw * m],
            used: vec![0; nw],
            logs: vec![0.0; m],
            surv: vec![1.0; m],
            value,
        }
    }

    /// Counts of a robot assignment in compact form (idle = [`IDLE`]).
    pub fn from_raw(pb: &'a Problem, weapons: &Weapons, assign: &[u32]) -> Self {
        let mut s = Self::new(pb, weapons);
        for (w, rows) in weapons.members.iter().enumerate() {
            for &i in rows {
                let a = assign[i];
                if a != IDLE && s.ok[w * s.m + a as usize] {
                    s.x[w * s.m + a as usize] += 1;
                    s.used[w] += 1;
                }
            }
        }
        s.recompute();
        s
    }

    /// The robot assignment: weapon `w`'s copies take its targets in ascending order.
    pub fn to_raw(&self, weapons: &Weapons) -> Vec<u32> {
        let mut out = vec![IDLE; self.pb.robots()];
        for (w, rows) in weapons.members.iter().enumerate() {
            let mut copies = rows.iter();
            for j in 0..self.m {
                for _ in 0..self.x[w * self.m + j] {
                    if let Some(&i) = copies.next() {
                        out[i] = j as u32;
                    }
                }
            }
        }
        out
    }

    /// Weapons.
    pub fn weapons(&self) -> usize {
        self.mu.len()
    }

    /// Count of weapon `w` on target `j`.
    #[inline]
    pub fn count(&self, w: usize, j: usize) -> u32 {
        self.x[w * self.m + j]
    }

    /// Rebuilds the sums from the counts (removes rounding drift).
    pub fn recompute(&mut self) {
        self.logs.fill(0.0);
        for w in 0..self.weapons() {
            for j in 0..self.m {
                let c = self.x[w * self.m + j];
                if c > 0 {
                    self.logs[j] += f64::from(c) * self.lq[w * self.m + j];
                }
            }
        }
        let v = self.pb.weights();
        self.value = 0.0;
        for ((surv, log), value) in self.surv.iter_mut().zip(&self.logs).zip(v) {
            *surv = log.exp();
            self.value += value * *surv;
        }
    }

    /// Sets `L_j` and keeps `surv` and `S` in step.
    #[inline]
    fn set_log(&mut self, j: usize, log: f64) {
        let s = log.exp();
        self.value += self.pb.weights()[j] * (s - self.surv[j]);
        self.logs[j] = log;
        self.surv[j] = s;
    }

    /// One more copy of `w` on `j`.
    #[inline]
    pub fn add(&mut self, w: usize, j: usize) {
        let k = w * self.m + j;
        self.x[k] += 1;
        self.used[w] += 1;
        self.set_log(j, self.logs[j] + self.lq[k]);
    }

    /// One copy of `w` less on `j` (there must be one).
    #[inline]
    /// Takes every copy of each weapon in `weapons` off its targets, marking those targets
    /// in `dirty`.
    pub fn lift_weapons(&mut self, weapons: &[usize], dirty: &mut [bool]) {
        for &w in weapons {
            for (j, d) in dirty.iter_mut().enumerate().take(self.m) {
                while self.count(w, j) > 0 {
                    self.remove(w, j);
                    *d = true;
                }
            }
        }
    }

    pub fn remove(&mut self, w: usize, j: usize) {
        let k = w * self.m + j;
        self.x[k] -= 1;
        self.used[w] -= 1;
        self.set_log(j, self.logs[j] - self.lq[k]);
    }

    /// Decrease of `S` if one more copy of `w` shoots at `j`.
    #[inline]
    pub fn gain(&self, w: usize, j: usize) -> f64 {
        self.surv[j] * self.ve[w * self.m + j]
    }

    /// Increase of `S` if one copy of `w` leaves `j`.
    #[inline]
    pub fn loss(&self, w: usize, j: usize) -> f64 {
        let k = w * self.m + j;
        self.pb.weights()[j] * ((self.logs[j] - self.lq[k]).exp() - self.surv[j])
    }

    /// Copies of `w` free to be placed.
    #[inline]
    pub fn free(&self, w: usize) -> u32 {
        self.mu[w] - self.used[w]
    }

    /// Makes `self` equal to `other` (same problem and weapons) without reallocating.
    pub fn copy_from(&mut self, other: &Self) {
        self.x.copy_from_slice(&other.x);
        self.used.copy_from_slice(&other.used);
        self.logs.copy_from_slice(&other.logs);
        self.surv.copy_from_slice(&other.surv);
        self.value = other.value;
    }
}
