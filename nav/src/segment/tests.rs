use proptest::prelude::*;

use super::*;
use crate::proptest_config;

fn p(x: f64, y: f64) -> Point {
    Point::new(x, y)
}

fn crosses(p1: Point, p2: Point, q1: Point, q2: Point) -> bool {
    Segment::new(p1, p2).intersects(&Segment::new(q1, q2))
}

fn point_segment_distance(q: Point, a: Point, b: Point) -> f64 {
    Segment::new(a, b).distance_to(q)
}

fn wall() -> Segment {
    Segment::new(p(5.0, -10.0), p(5.0, 10.0))
}

#[test]
fn closest_point_clamps_to_the_ends() {
    let s = wall();
    assert_eq!(s.closest_point(p(0.0, 20.0)), p(5.0, 10.0));
    assert_eq!(s.closest_point(p(0.0, 3.0)), p(5.0, 3.0));
    assert!((s.distance_to(p(2.0, 0.0)) - 3.0).abs() < 1e-12);
}

#[test]
fn intersection_counts_crossing_and_touching_not_disjoint() {
    let s = wall();
    assert!(s.intersects(&Segment::new(p(0.0, 0.0), p(10.0, 1.0))));
    assert!(s.intersects(&Segment::new(p(0.0, 10.0), p(5.0, 10.0))));
    assert!(!s.intersects(&Segment::new(p(0.0, 11.0), p(10.0, 11.0))));
    assert!(!s.intersects(&Segment::new(p(0.0, 0.0), p(4.9, 0.0))));
}

#[test]
fn crossing_touching_and_parallel_segments() {
    assert!(crosses(p(0.0, 0.0), p(2.0, 2.0), p(0.0, 2.0), p(2.0, 0.0)));
    // An end resting on the other segment counts as touching.
    assert!(crosses(p(0.0, 0.0), p(1.0, 1.0), p(1.0, 1.0), p(2.0, 0.0)));
    assert!(crosses(p(0.0, 0.0), p(2.0, 0.0), p(1.0, 0.0), p(1.0, 5.0)));
    // Collinear overlap and collinear gap.
    assert!(crosses(p(0.0, 0.0), p(2.0, 0.0), p(1.0, 0.0), p(3.0, 0.0)));
    assert!(!crosses(p(0.0, 0.0), p(1.0, 0.0), p(2.0, 0.0), p(3.0, 0.0)));
    // Parallel, apart.
    assert!(!crosses(p(0.0, 0.0), p(2.0, 0.0), p(0.0, 1.0), p(2.0, 1.0)));
    // Would cross only if extended.
    assert!(!crosses(p(0.0, 0.0), p(1.0, 1.0), p(3.0, 0.0), p(2.0, 1.5)));
}

#[test]
fn distances_match_hand_computed_values() {
    assert!((point_segment_distance(p(1.0, 1.0), p(0.0, 0.0), p(2.0, 0.0)) - 1.0).abs() < 1e-12);
    // Beyond the end: distance to the end point.
    assert!((point_segment_distance(p(5.0, 4.0), p(0.0, 0.0), p(2.0, 0.0)) - 5.0).abs() < 1e-12);
    assert!((point_segment_distance(p(3.0, 4.0), p(0.0, 0.0), p(0.0, 0.0)) - 5.0).abs() < 1e-12);
    let d = segment_distance(p(0.0, 1.0), p(2.0, 1.0), p(1.0, -1.0), p(1.0, 0.5));
    assert!((d - 0.5).abs() < 1e-12);
    assert_eq!(
        segment_distance(p(0.0, 0.0), p(2.0, 2.0), p(0.0, 2.0), p(2.0, 0.0)),
        0.0
    );
}

#[test]
fn line_of_sight_blocked_by_wall() {
    assert!(!line_of_sight(p(0.0, 0.0), p(10.0, 0.0), &[wall()]));
    // Passes x = 5 at y = 12.5, above the wall's end.
    assert!(line_of_sight(p(0.0, 0.0), p(10.0, 25.0), &[wall()]));
}

#[test]
fn shortened_cuts_both_ends_and_nothing_of_a_short_segment() {
    let s = Segment::new(p(0.0, 0.0), p(4.0, 0.0));
    assert_eq!(
        s.shortened(1.0),
        Some(Segment::new(p(1.0, 0.0), p(3.0, 0.0)))
    );
    assert_eq!(s.shortened(2.0), None);
}

// ---- Naive references, for the property tests ----

/// Closed-segment intersection in exact integer arithmetic, by solving
/// `p1 + t·(p2 − p1) = q1 + u·(q2 − q1)` for `t, u ∈ [0, 1]` (no orientations), with the
/// parallel and degenerate cases worked out by projection.
fn naive_intersects(p1: (i64, i64), p2: (i64, i64), q1: (i64, i64), q2: (i64, i64)) -> bool {
    let sub = |a: (i64, i64), b: (i64, i64)| (a.0 - b.0, a.1 - b.1);
    let cross = |a: (i64, i64), b: (i64, i64)| a.0 * b.1 - a.1 * b.0;
    let dot = |a: (i64, i64), b: (i64, i64)| a.0 * b.0 + a.1 * b.1;
    let (r, s, w) = (sub(p2, p1), sub(q2, q1), sub(q1, p1));
    let denom = cross(r, s);
    if denom != 0 {
        // t = cross(w, s) / denom, u = cross(w, r) / denom, both within [0, 1].
        let within = |num: i64| {
            if denom > 0 {
                (0..=denom).contains(&num)
            } else {
                (denom..=0).contains(&num)
            }
        };
        return within(cross(w, s)) && within(cross(w, r));
    }
    if cross(w, r) != 0 || cross(w, s) != 0 {
        return false; // parallel on different lines
    }
    // On one line (or points): project everything onto a direction of that line.
    let dir = if r != (0, 0) {
        r
    } else if s != (0, 0) {
        s
    } else {
        return p1 == q1;
    };
    let (a0, a1) = (dot(p1, dir), dot(p2, dir));
    let (b0, b1) = (dot(q1, dir), dot(q2, dir));
    a0.min(a1) <= b0.max(b1) && b0.min(b1) <= a0.max(a1)
}

/// Distance from `q` to the segment `a`–`b`: the perpendicular distance when the foot falls
/// inside the segment, else the nearer end (written independently of `closest_point`).
fn naive_point_distance(q: Point, a: Point, b: Point) -> f64 {
    let ends = ((q.x - a.x).powi(2) + (q.y - a.y).powi(2))
        .sqrt()
        .min(((q.x - b.x).powi(2) + (q.y - b.y).powi(2)).sqrt());
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let len = (dx * dx + dy * dy).sqrt();
    if len == 0.0 {
        return ends;
    }
    let along = ((q.x - a.x) * dx + (q.y - a.y) * dy) / len;
    if (0.0..=len).contains(&along) {
        ((q.x - a.x) * dy - (q.y - a.y) * dx).abs() / len
    } else {
        ends
    }
}

fn small() -> impl Strategy<Value = (i64, i64)> {
    (-12i64..=12, -12i64..=12)
}

fn arena() -> impl Strategy<Value = Point> {
    (0.0f64..100.0, 0.0f64..100.0).prop_map(|(x, y)| Point::new(x, y))
}

fn lattice(q: (i64, i64)) -> Point {
    Point::new(q.0 as f64, q.1 as f64)
}

proptest! {
    #![proptest_config(proptest_config(0x5e9, 2048))]

    /// On small integer coordinates every float operation of the predicate is exact, so it
    /// must agree with the exact parametric solution everywhere, degenerate cases included
    /// (touching ends, collinear overlaps and gaps, zero-length segments).
    #[test]
    fn intersects_is_exact_on_the_lattice(p1 in small(), p2 in small(), q1 in small(), q2 in small()) {
        let ours = crosses(lattice(p1), lattice(p2), lattice(q1), lattice(q2));
        prop_assert_eq!(ours, naive_intersects(p1, p2, q1, q2));
    }

    /// The same on one line: four points `base + k·dir` (collinear overlaps, shared ends, gaps,
    /// zero-length segments), where only the bounding-box tests decide.
    #[test]
    fn intersects_is_exact_on_a_line(
        base in small(),
        dir in (-3i64..=3, -3i64..=3),
        k in proptest::array::uniform4(-4i64..=4),
    ) {
        let at = |k: i64| (base.0 + k * dir.0, base.1 + k * dir.1);
        let (p1, p2, q1, q2) = (at(k[0]), at(k[1]), at(k[2]), at(k[3]));
        let ours = crosses(lattice(p1), lattice(p2), lattice(q1), lattice(q2));
        prop_assert_eq!(ours, naive_intersects(p1, p2, q1, q2));
    }

    /// Line of sight is "meets no wall", on the same exact lattice.
    #[test]
    fn line_of_sight_is_no_wall_met(
        from in small(),
        to in small(),
        walls in proptest::collection::vec((small(), small()), 0..5),
    ) {
        let segments: Vec<Segment> =
            walls.iter().map(|&(a, b)| Segment::new(lattice(a), lattice(b))).collect();
        let naive = walls.iter().all(|&(a, b)| !naive_intersects(from, to, a, b));
        prop_assert_eq!(line_of_sight(lattice(from), lattice(to), &segments), naive);
    }
}

proptest! {
    #![proptest_config(proptest_config(0x5e9, 512))]

    /// Arbitrary arena coordinates: the predicate is symmetric bit for bit, and away from
    /// degenerate configurations it agrees with the parametric solution in floats.
    #[test]
    fn intersects_matches_the_parametric_solution(p1 in arena(), p2 in arena(), q1 in arena(), q2 in arena()) {
        let (s, t) = (Segment::new(p1, p2), Segment::new(q1, q2));
        prop_assert_eq!(s.intersects(&t), t.intersects(&s));
        let (r, d, w) = (p2 - p1, q2 - q1, q1 - p1);
        let denom = r.cross(d);
        prop_assume!(denom.abs() > 1.0);
        let (tt, u) = (w.cross(d) / denom, w.cross(r) / denom);
        let margin = 1e-6;
        prop_assume!([tt, u].iter().all(|v| (v.abs() > margin) && ((v - 1.0).abs() > margin)));
        let naive = (0.0..=1.0).contains(&tt) && (0.0..=1.0).contains(&u);
        prop_assert_eq!(s.intersects(&t), naive);
    }

    /// Distances to a segment agree with the perpendicular-foot formula, and the closest point
    /// lies on the segment no farther than any point sampled along it.
    #[test]
    fn point_distance_matches_the_foot_formula(a in arena(), b in arena(), q in arena()) {
        let s = Segment::new(a, b);
        let ours = s.distance_to(q);
        prop_assert!((ours - naive_point_distance(q, a, b)).abs() < 1e-9);
        let c = s.closest_point(q);
        prop_assert!(naive_point_distance(c, a, b) < 1e-9);
        for k in 0..=100 {
            let on = a + (b - a) * (f64::from(k) / 100.0);
            prop_assert!(ours <= q.distance(on) + 1e-9);
        }
    }

    /// Segment distance is 0 exactly when they meet, otherwise the smallest end-to-segment
    /// distance, and never more than the distance of any two points sampled on them.
    #[test]
    fn segment_distance_matches_sampling(p1 in arena(), p2 in arena(), q1 in arena(), q2 in arena()) {
        let (s, t) = (Segment::new(p1, p2), Segment::new(q1, q2));
        let ours = s.distance_to_segment(&t);
        prop_assert_eq!(ours, t.distance_to_segment(&s));
        if s.intersects(&t) {
            prop_assert_eq!(ours, 0.0);
        } else {
            let naive = naive_point_distance(p1, q1, q2)
                .min(naive_point_distance(p2, q1, q2))
                .min(naive_point_distance(q1, p1, p2))
                .min(naive_point_distance(q2, p1, p2));
            prop_assert!((ours - naive).abs() < 1e-9, "{} vs {}", ours, naive);
        }
        for i in 0..=40 {
            let x = p1 + (p2 - p1) * (f64::from(i) / 40.0);
            for j in 0..=40 {
                let y = q1 + (q2 - q1) * (f64::from(j) / 40.0);
                prop_assert!(ours <= x.distance(y) + 1e-9);
            }
        }
    }
}

#[test]
fn rectangle_runs_counter_clockwise_from_min() {
    let [bottom, right, top, left] = Segment::rectangle(p(1.0, 2.0), p(4.0, 6.0));
    assert_eq!(bottom, Segment::new(p(1.0, 2.0), p(4.0, 2.0)));
    assert_eq!(right, Segment::new(p(4.0, 2.0), p(4.0, 6.0)));
    assert_eq!(top, Segment::new(p(4.0, 6.0), p(1.0, 6.0)));
    assert_eq!(left, Segment::new(p(1.0, 6.0), p(1.0, 2.0)));
}
