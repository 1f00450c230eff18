//! Plane geometry of the arena: points, wall segments, line of sight and the swept-disc
//! collision that keeps a robot from ever passing through a wall.

use std::ops::{Add, Mul, Neg, Sub};

/// How far (metres) a robot stops short of a wall, so that rounding never puts it inside.
pub const CONTACT_SKIN: f64 = 1e-6;

/// A point or vector in the arena plane, metres; `x` to the right, `y` up.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Point {
    /// Horizontal coordinate, metres.
    pub x: f64,
    /// Vertical coordinate, metres.
    pub y: f64,
}

impl Point {
    /// A point from its coordinates.
    pub const fn new(x: f64, y: f64) -> Self {
        Self { x, y }
    }

    /// Dot product.
    pub fn dot(self, other: Self) -> f64 {
        self.x * other.x + self.y * other.y
    }

    /// z component of the 3D cross product (positive when `other` is counter-clockwise).
    pub fn cross(self, other: Self) -> f64 {
        self.x * other.y - self.y * other.x
    }

    /// Euclidean length.
    pub fn norm(self) -> f64 {
        self.x.hypot(self.y)
    }

    /// Distance to another point.
    pub fn distance(self, other: Self) -> f64 {
        (self - other).norm()
    }

    /// Both coordinates finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    /// The vector rotated by +90°.
    pub fn perp(self) -> Self {
        Self::new(-self.y, self.x)
    }
}

impl Add for Point {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Self::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Point {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Self::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Point {
    type Output = Self;
    fn mul(self, k: f64) -> Self {
        Self::new(self.x * k, self.y * k)
    }
}

impl Neg for Point {
    type Output = Self;
    fn neg(self) -> Self {
        Self::new(-self.x, -self.y)
    }
}

/// A straight wall from `a` to `b` (zero thickness; robots keep their radius away from it).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Segment {
    /// One end.
    pub a: Point,
    /// The other end.
    pub b: Point,
}

/// Where a moving disc first touches a wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Fraction of the attempted displacement done before contact, in `[0, 1]`.
    pub t: f64,
    /// Unit normal of the wall surface at the contact, pointing toward the disc.
    pub normal: Point,
}

impl Segment {
    /// A segment between two points.
    pub const fn new(a: Point, b: Point) -> Self {
        Self { a, b }
    }

    /// Length in metres.
    pub fn length(&self) -> f64 {
        self.a.distance(self.b)
    }

    /// The point of the segment nearest to `p`.
    pub fn closest_point(&self, p: Point) -> Point {
        let ab = self.b - self.a;
        let len_sq = ab.dot(ab);
        if len_sq <= 0.0 {
            return self.a;
        }
        let t = ((p - self.a).dot(ab) / len_sq).clamp(0.0, 1.0);
        self.a + ab * t
    }

    /// Distance from `p` to the segment.
    pub fn distance_to(&self, p: Point) -> f64 {
        p.distance(self.closest_point(p))
    }

    /// Whether two closed segments share a point (touching counts: a wall end grazing a sight
    /// line still blocks it).
    pub fn intersects(&self, other: &Segment) -> bool {
        let d1 = orientation(other.a, other.b, self.a);
        let d2 = orientation(other.a, other.b, self.b);
        let d3 = orientation(self.a, self.b, other.a);
        let d4 = orientation(self.a, self.b, other.b);
        if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
            return true;
        }
        (d1 == 0.0 && on_segment(other, self.a))
            || (d2 == 0.0 && on_segment(other, self.b))
            || (d3 == 0.0 && on_segment(self, other.a))
            || (d4 == 0.0 && on_segment(self, other.b))
    }

    /// Earliest contact of a disc of radius `radius` whose centre moves from `p` by `d`, or
    /// `None` if the move stays clear. A disc already touching the wall reports contact at
    /// `t = 0` only when it moves further in, so it can always slide along or back away.
    pub fn sweep_disc(&self, p: Point, d: Point, radius: f64) -> Option<Contact> {
        let here = self.closest_point(p);
        let gap = p.distance(here);
        if gap <= radius {
            let normal = self.outward_normal(p, here);
            return (d.dot(normal) < 0.0).then_some(Contact { t: 0.0, normal });
        }
        let mut best: Option<f64> = None;
        let mut consider = |t: f64| {
            if (0.0..=1.0).contains(&t) && best.is_none_or(|b| t < b) {
                best = Some(t);
            }
        };
        // The swept region is a capsule: two flat sides parallel to the wall, two end caps.
        let ab = self.b - self.a;
        let len = ab.norm();
        if len > 0.0 {
            let u = ab * (1.0 / len);
            let n = u.perp();
            let pn = (p - self.a).dot(n);
            let dn = d.dot(n);
            let side = pn.signum();
            if pn != 0.0 && side * dn < 0.0 {
                let t = (side * radius - pn) / dn;
                let along = (p + d * t - self.a).dot(u);
                if (0.0..=len).contains(&along) {
                    consider(t);
                }
            }
        }
        for c in [self.a, self.b] {
            if let Some(t) = circle_entry(p - c, d, radius) {
                consider(t);
            }
        }
        let t = best?;
        let at = p + d * t;
        let normal = self.outward_normal(at, self.closest_point(at));
        Some(Contact { t, normal })
    }

    /// Unit vector from the wall toward `p`, with a stable choice when `p` lies on the wall.
    fn outward_normal(&self, p: Point, closest: Point) -> Point {
        let v = p - closest;
        let n = v.norm();
        if n > 0.0 {
            return v * (1.0 / n);
        }
        let ab = self.b - self.a;
        let len = ab.norm();
        if len > 0.0 {
            ab.perp() * (1.0 / len)
        } else {
            Point::new(1.0, 0.0)
        }
    }
}

/// Smallest `t ≥ 0` at which `m + t·d` enters the circle of radius `r` around the origin,
/// for a start `m` outside it.
fn circle_entry(m: Point, d: Point, r: f64) -> Option<f64> {
    let a = d.dot(d);
    if a <= 0.0 {
        return None;
    }
    let b = 2.0 * m.dot(d);
    let c = m.dot(m) - r * r;
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 || b >= 0.0 {
        return None;
    }
    Some((-b - disc.sqrt()) / (2.0 * a))
}

/// Sign of the turn `a → b → c` (positive counter-clockwise, 0 collinear).
fn orientation(a: Point, b: Point, c: Point) -> f64 {
    (b - a).cross(c - a)
}

/// For `p` collinear with `s`: whether it lies within the segment's bounding box.
fn on_segment(s: &Segment, p: Point) -> bool {
    p.x >= s.a.x.min(s.b.x)
        && p.x <= s.a.x.max(s.b.x)
        && p.y >= s.a.y.min(s.b.y)
        && p.y <= s.a.y.max(s.b.y)
}

/// Whether the straight line from `from` to `to` crosses none of `walls`.
pub fn line_of_sight(from: Point, to: Point, walls: &[Segment]) -> bool {
    let sight = Segment::new(from, to);
    !walls.iter().any(|w| w.intersects(&sight))
}

/// Result of moving a disc among walls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    /// Where the centre ended.
    pub end: Point,
    /// Path length actually travelled, metres (≤ the attempted displacement's length).
    pub travelled: f64,
    /// Whether any wall stopped or deflected the move.
    pub blocked: bool,
}

/// Moves a disc of `radius` from `start` by `displacement`, stopping at the first wall and
/// sliding along it with what is left (a few bounces, enough for corners). The disc never
/// ends closer to any wall than it started or than its radius, so it never passes through one.
pub fn move_disc(start: Point, displacement: Point, radius: f64, walls: &[Segment]) -> Motion {
    let mut pos = start;
    let mut rest = displacement;
    let mut travelled = 0.0;
    let mut blocked = false;
    for _ in 0..4 {
        let len = rest.norm();
        if len <= 1e-12 || len.is_nan() {
            break;
        }
        let first = walls
            .iter()
            .filter_map(|w| w.sweep_disc(pos, rest, radius))
            .min_by(|x, y| x.t.total_cmp(&y.t));
        match first {
            None => {
                pos = pos + rest;
                travelled += len;
                break;
            }
            Some(contact) => {
                blocked = true;
                let t = (contact.t - CONTACT_SKIN / len).max(0.0);
                pos = pos + rest * t;
                travelled += len * t;
                let left = rest * (1.0 - t);
                let into = left.dot(contact.normal);
                rest = if into < 0.0 {
                    left - contact.normal * into
                } else {
                    left
                };
            }
        }
    }
    // Belt and braces against rounding: a move that would end deeper in a wall is refused.
    let safe = walls.iter().all(|w| {
        let now = w.distance_to(pos);
        now >= radius - 1e-9 || now >= w.distance_to(start) - 1e-12
    });
    if safe {
        Motion {
            end: pos,
            travelled,
            blocked,
        }
    } else {
        Motion {
            end: start,
            travelled: 0.0,
            blocked: true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall() -> Segment {
        Segment::new(Point::new(5.0, -10.0), Point::new(5.0, 10.0))
    }

    #[test]
    fn closest_point_clamps_to_the_ends() {
        let s = wall();
        assert_eq!(
            s.closest_point(Point::new(0.0, 20.0)),
            Point::new(5.0, 10.0)
        );
        assert_eq!(s.closest_point(Point::new(0.0, 3.0)), Point::new(5.0, 3.0));
        assert!((s.distance_to(Point::new(2.0, 0.0)) - 3.0).abs() < 1e-12);
    }

    #[test]
    fn intersection_counts_crossing_and_touching_not_disjoint() {
        let s = wall();
        assert!(s.intersects(&Segment::new(Point::new(0.0, 0.0), Point::new(10.0, 1.0))));
        assert!(s.intersects(&Segment::new(Point::new(0.0, 10.0), Point::new(5.0, 10.0))));
        assert!(!s.intersects(&Segment::new(Point::new(0.0, 11.0), Point::new(10.0, 11.0))));
        assert!(!s.intersects(&Segment::new(Point::new(0.0, 0.0), Point::new(4.9, 0.0))));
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

    #[test]
    fn line_of_sight_blocked_by_wall() {
        assert!(!line_of_sight(
            Point::new(0.0, 0.0),
            Point::new(10.0, 0.0),
            &[wall()]
        ));
        // Passes x = 5 at y = 12.5, above the wall's end.
        assert!(line_of_sight(
            Point::new(0.0, 0.0),
            Point::new(10.0, 25.0),
            &[wall()]
        ));
    }
}
