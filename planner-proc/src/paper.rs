//! The paper's example data (Table II costs, Table III qualities) as a planning instance.
//!
//! How the 8x8 instance is built: Table II's rows are read as the robots `R*` (its caption says
//! "cost ... by robot i") and its columns as the goals, one goal per threat `T*`, so
//! `c_ij = TABLE_II[i][j]` (a printed 0 is a zero cost, not an ineligible pair). Table III keeps
//! only its per-threat row `f(x_ij)` (its sparse body did not survive the text extraction, see
//! `docs/MODEL.md`), so every robot gets that threat's quality: `e_ij = TABLE_III_F[j]`. The
//! paper gives no `P_k q_k` for the example, so every goal is worth `w_j = 1`, and no `C_des`,
//! so the benchmark uses budgets 0.5, 1, 2 and none.

use crate::model::{ModelError, ObjectiveKind, Problem, ProblemSpec};

/// Table II: cost of damage prevention, rows = robots, columns = threats (goals).
pub const TABLE_II: [[f64; 8]; 8] = [
    [0.6, 0.7, 0.6, 0.3, 0.6, 0.6, 0.2, 1.0],
    [0.7, 0.6, 0.6, 0.7, 0.5, 0.4, 0.8, 0.9],
    [0.4, 0.3, 0.4, 0.2, 0.3, 0.2, 0.1, 0.0],
    [0.0, 0.0, 0.0, 0.4, 0.0, 0.3, 0.2, 0.1],
    [0.2, 0.2, 0.0, 0.2, 0.25, 0.2, 0.0, 0.0],
    [0.6, 0.5, 0.6, 0.4, 0.3, 0.3, 0.3, 0.0],
    [0.5, 0.5, 0.5, 0.7, 0.5, 0.5, 0.7, 0.0],
    [0.8, 0.7, 0.9, 0.9, 0.8, 0.8, 0.5, 0.9],
];

/// Table III's quality degree `f(x_ij)` per threat.
pub const TABLE_III_F: [f64; 8] = [0.9, 0.8, 1.0, 1.0, 0.8, 1.0, 0.8, 0.9];

/// The paper's 8x8 example with budget `budget` (see the module docs for the construction).
pub fn paper_8x8(budget: Option<f64>, objective: ObjectiveKind) -> Result<Problem, ModelError> {
    Problem::new(ProblemSpec {
        objective,
        weights: vec![1.0; 8],
        p: vec![TABLE_III_F.to_vec(); 8],
        cost: Some(
            TABLE_II
                .iter()
                .map(|row| row.iter().map(|&c| Some(c)).collect())
                .collect(),
        ),
        budget,
        capacity: None,
        robot_ids: None,
        goal_ids: None,
    })
}
