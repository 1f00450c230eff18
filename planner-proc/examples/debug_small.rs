use planner_proc::generate::{field, FieldConfig};
use planner_proc::*;
use std::time::Duration;
fn main() {
    let cfg = FieldConfig { budget_fraction: Some(0.4), capacity: None, ineligible: 0.15, objective: ObjectiveKind::Saturating };
    let pb = field(10, 4, 100, &cfg).unwrap();
    println!("budget {:?}", pb.budget());
    for i in 0..10 { println!("r{i}: {:?}", (0..4).map(|j| (format!("{:.3}", pb.e(i,j)), format!("{:.3}", pb.cost(i,j)))).collect::<Vec<_>>()); }
    println!("w {:?}", pb.weights());
    let ex = solve(&pb, &SolveOptions { algorithm: Algorithm::Exact, ..Default::default() }).unwrap();
    println!("exact {:.6} {:?} cost {:.4}", ex.objective, ex.assignment, ex.cost);
    for seed in 0..5 {
        let f = solve(&pb, &SolveOptions { seed, max_iterations: 300, stall_iterations: Some(100), time_limit: Some(Duration::from_millis(100)), ..Default::default() }).unwrap();
        println!("fips {seed} {:.6} {:?} cost {:.4} it {}", f.objective, f.assignment, f.cost, f.iterations);
    }
    let g = solve(&pb, &SolveOptions { algorithm: Algorithm::Greedy, ..Default::default() }).unwrap();
    println!("greedy {:.6} {:?} cost {:.4}", g.objective, g.assignment, g.cost);
}
