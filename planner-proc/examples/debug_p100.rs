use planner_proc::generate::{field, FieldConfig};
use planner_proc::*;
use std::time::{Duration, Instant};
fn main() {
    let seed: u64 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let cfg = FieldConfig { budget_fraction: Some(0.25), capacity: if seed % 2 == 1 { Some(15) } else { None }, ineligible: 0.1, objective: ObjectiveKind::Saturating };
    let pb = field(100, 5, 500 + seed, &cfg).unwrap();
    let t = Instant::now();
    let g = solve(&pb, &SolveOptions { algorithm: Algorithm::Greedy, bound_iterations: 0, ..Default::default() }).unwrap();
    println!("greedy {:.6} R {:.6} {:?}", g.objective, g.residual, t.elapsed());
    for lim in [std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(20u64)] {
        let t = Instant::now();
        let f = solve(&pb, &SolveOptions { time_limit: Some(Duration::from_millis(lim)), max_iterations: u64::MAX, bound_iterations: 10, trace: true, ..Default::default() }).unwrap();
        println!("fips {lim}ms: R {:.6} it {} elapsed {:?} wall {:?} first trace {:?}", f.residual, f.iterations, f.elapsed, t.elapsed(), f.trace.first().map(|x| x.elapsed));
    }
}
