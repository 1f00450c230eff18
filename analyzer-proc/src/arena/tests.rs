use crate::Analyzer;
use crate::testing::*;

#[test]
fn a_grid_per_radius_gives_the_same_paths_within_the_clearance_difference() {
    let mut cfg = config();
    cfg.grid.per_radius = true;
    let mut fine = Analyzer::new(cfg, &paper_map()).unwrap();
    let mut shared = analyzer();
    for a in [&mut fine, &mut shared] {
        a.observe(&seeing(
            report(0, 0, 1, (30.0, 40.0)),
            7,
            0,
            (80.0, 40.0),
            0.4,
        ))
        .unwrap();
        a.end_of_tick(0);
    }
    let (p_fine, p_shared) = (
        fine.assess(0, 7).unwrap().path_m,
        shared.assess(0, 7).unwrap().path_m,
    );
    // The scout (radius 0.3) on its own grid keeps 0.1 m less from the wall's end than on the
    // grid of the largest radius (0.4): its path around the wall is no longer, and only a
    // little shorter.
    assert!(
        p_fine <= p_shared + 1e-9 && p_shared - p_fine < 1.0,
        "{p_fine} vs {p_shared}"
    );
}
