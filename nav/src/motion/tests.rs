use proptest::prelude::*;

use super::*;
use crate::proptest_config;

fn wall() -> Segment {
    Segment::new(Point::new(5.0, -10.0), Point::new(5.0, 10.0))
}

#[test]
fn head_on_move_stops_one_radius_short() {
    let m = move_disc(Point::new(0.0, 0.0), Point::new(10.0, 0.0), 0.5, &[wall()]);
    assert!(m.blocked);
    assert!((m.end.x - 4.5).abs() < 1e-5, "{m:?}");
    assert!(m.end.x <= 4.5);
    assert!((m.travelled - 4.5).abs() < 1e-5);
}

#[test]
fn oblique_move_slides_along_the_wall() {
    let m = move_disc(Point::new(4.0, 0.0), Point::new(2.0, 2.0), 0.5, &[wall()]);
    assert!(m.blocked);
    assert!(m.end.x <= 4.5);
    // Kept the tangential part: ends ~2 m up the wall.
    assert!((m.end.y - 2.0).abs() < 1e-5, "{m:?}");
}

#[test]
fn cap_contact_at_the_wall_end() {
    // Aimed just above the upper end: must round the cap, not tunnel through it.
    let m = move_disc(Point::new(0.0, 10.2), Point::new(10.0, 0.0), 0.5, &[wall()]);
    assert!(m.blocked);
    let s = wall();
    assert!(s.distance_to(m.end) >= 0.5 - 1e-9, "{m:?}");
}

#[test]
fn clear_move_is_exact() {
    let m = move_disc(Point::new(0.0, 0.0), Point::new(1.0, 2.0), 0.5, &[wall()]);
    assert!(!m.blocked);
    assert_eq!(m.end, Point::new(1.0, 2.0));
}

#[test]
fn corner_of_two_walls_holds() {
    let walls = [
        Segment::new(Point::new(0.0, 0.0), Point::new(10.0, 0.0)),
        Segment::new(Point::new(10.0, 0.0), Point::new(10.0, 10.0)),
    ];
    let m = move_disc(Point::new(8.0, 2.0), Point::new(5.0, -5.0), 0.5, &walls);
    for w in &walls {
        assert!(w.distance_to(m.end) >= 0.5 - 1e-9, "{m:?}");
    }
}

fn point() -> impl Strategy<Value = Point> {
    (0.0f64..20.0, 0.0f64..20.0).prop_map(|(x, y)| Point::new(x, y))
}

fn step() -> impl Strategy<Value = Point> {
    (-6.0f64..6.0, -6.0f64..6.0).prop_map(|(x, y)| Point::new(x, y))
}

fn walls() -> impl Strategy<Value = Vec<Segment>> {
    proptest::collection::vec(
        (point(), point()).prop_map(|(a, b)| Segment::new(a, b)),
        1..5,
    )
}

/// Distance from the disc's centre to the wall at `k` of `n` equal steps along the move.
fn gaps(w: &Segment, p: Point, d: Point, n: u32) -> impl Iterator<Item = (f64, f64)> + '_ {
    (0..=n).map(move |k| {
        let t = f64::from(k) / f64::from(n);
        (t, w.distance_to(p + d * t))
    })
}

proptest! {
    #![proptest_config(proptest_config(0xd15c, 512))]

    /// The contact is the first touch: before it the disc keeps its radius from the wall
    /// (checked at 2000 points of the move), at it the disc touches, and the normal is the
    /// unit vector from the wall to the disc. No contact means the whole move keeps clear.
    #[test]
    fn sweep_finds_the_first_touch(w in (point(), point()).prop_map(|(a, b)| Segment::new(a, b)),
                                   p in point(), d in step(), radius in 0.2f64..1.5) {
        prop_assume!(w.distance_to(p) > radius + 1e-6);
        match w.sweep_disc(p, d, radius) {
            None => {
                for (t, gap) in gaps(&w, p, d, 2000) {
                    prop_assert!(gap >= radius - 1e-9, "t {}: gap {}", t, gap);
                }
            }
            Some(c) => {
                prop_assert!((0.0..=1.0).contains(&c.t));
                let at = p + d * c.t;
                prop_assert!((w.distance_to(at) - radius).abs() < 1e-7, "{:?}", c);
                for (t, gap) in gaps(&w, p, d, 2000).take_while(|&(t, _)| t < c.t) {
                    prop_assert!(gap >= radius - 1e-7, "t {}: gap {} before {:?}", t, gap, c);
                }
                prop_assert!((c.normal.norm() - 1.0).abs() < 1e-9);
                let away = at - w.closest_point(at);
                prop_assert!((away * (1.0 / away.norm()) - c.normal).norm() < 1e-6);
            }
        }
    }

    /// Among several walls a disc that starts clear never ends within its radius of one, never
    /// travels more than asked, and moves exactly as asked when the straight move keeps clear.
    #[test]
    fn move_keeps_clear_and_is_exact_when_nothing_is_in_the_way(
        walls in walls(), start in point(), d in step(), radius in 0.2f64..1.5,
    ) {
        prop_assume!(walls.iter().all(|w| w.distance_to(start) > radius + 1e-6));
        let m = move_disc(start, d, radius, &walls);
        for w in &walls {
            prop_assert!(w.distance_to(m.end) >= radius - 1e-9, "{:?} ends in {:?}", m, w);
        }
        prop_assert!(m.travelled <= d.norm() + 1e-12);
        prop_assert!(m.end.distance(start) <= m.travelled + 1e-9);
        let path = Segment::new(start, start + d);
        if walls.iter().all(|w| path.distance_to_segment(w) > radius + 1e-6) {
            prop_assert!(!m.blocked);
            prop_assert_eq!(m.end, start + d);
            prop_assert_eq!(m.travelled, d.norm());
        }
    }
}
