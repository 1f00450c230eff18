use planner_proc::generate::{field, FieldConfig};
use planner_proc::*;
use std::time::Duration;
fn main() {
    let cfg = FieldConfig { budget_fraction: Some(0.25), capacity: Some(15), ineligible: 0.1, objective: ObjectiveKind::Saturating };
    let pb = field(100, 5, 501, &cfg).unwrap();
    let mut tot = Duration::ZERO; let mut first = Duration::ZERO; let mut mx = Duration::ZERO;
    for s in 0..300 {
        let f = solve(&pb, &SolveOptions { seed: s, time_limit: Some(Duration::from_millis(4)), max_iterations: u64::MAX, bound_iterations: 10, trace: true, ..Default::default() }).unwrap();
        if f.elapsed > Duration::from_millis(8) { println!("seed {s} {:?} it {} init {:?}", f.elapsed, f.iterations, f.trace[0].elapsed); }
        tot += f.elapsed; first += f.trace[0].elapsed; mx = mx.max(f.elapsed);
    }
    println!("mean {:?} max {:?} init {:?}", tot / 300, mx, first / 300);
}
