//! Wall segments: closest points, distances, intersection and line of sight.

use std::cmp::Ordering;

use crate::point::Point;

/// A straight wall from `a` to `b` (zero thickness; robots keep their radius away from it).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Segment {
    /// One end.
    pub a: Point,
    /// The other end.
    pub b: Point,
}

impl Segment {
    /// A segment between two points.
    pub const fn new(a: Point, b: Point) -> Self {
        Self { a, b }
    }

    /// The four sides of the axis-aligned rectangle with corners `min` and `max`, counter-clockwise
    /// from `min`: bottom, right, top, left.
    pub const fn rectangle(min: Point, max: Point) -> [Segment; 4] {
        let c = [min, Point::new(max.x, min.y), max, Point::new(min.x, max.y)];
        [
            Segment::new(c[0], c[1]),
            Segment::new(c[1], c[2]),
            Segment::new(c[2], c[3]),
            Segment::new(c[3], c[0]),
        ]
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

    /// Whether two closed segments share a point: a proper crossing, an end touching the other
    /// segment, or a collinear overlap (touching counts: a wall end grazing a sight line still
    /// blocks it).
    ///
    /// Decided by sides first: each segment's ends on different sides of the other's line (one
    /// of them may lie on it) is a meeting. Otherwise only an end lying exactly on the other's
    /// line can meet it, which its bounding box decides (collinear cases). Symmetric:
    /// `s.intersects(&t) == t.intersects(&s)` bit for bit (the same four orientations, the
    /// same rule).
    pub fn intersects(&self, other: &Segment) -> bool {
        let o1 = orientation(self.a, self.b, other.a);
        let o2 = orientation(self.a, self.b, other.b);
        let o3 = orientation(other.a, other.b, self.a);
        let o4 = orientation(other.a, other.b, self.b);
        if o1 != o2 && o3 != o4 {
            return true;
        }
        let on = Ordering::Equal;
        (o1 == on && self.spans(other.a))
            || (o2 == on && self.spans(other.b))
            || (o3 == on && other.spans(self.a))
            || (o4 == on && other.spans(self.b))
    }

    /// Shortest distance between two closed segments (0 if they meet).
    pub fn distance_to_segment(&self, other: &Segment) -> f64 {
        if self.intersects(other) {
            return 0.0;
        }
        other
            .distance_to(self.a)
            .min(other.distance_to(self.b))
            .min(self.distance_to(other.a))
            .min(self.distance_to(other.b))
    }

    /// The segment with `by` metres cut off at both ends, or `None` if nothing would be left.
    pub fn shortened(&self, by: f64) -> Option<Segment> {
        let d = self.b - self.a;
        let len = d.norm();
        if len <= 2.0 * by {
            return None;
        }
        let cut = d * (by / len);
        Some(Segment::new(self.a + cut, self.b - cut))
    }

    /// For `p` collinear with the segment: whether it lies within its bounding box.
    fn spans(&self, p: Point) -> bool {
        p.x >= self.a.x.min(self.b.x)
            && p.x <= self.a.x.max(self.b.x)
            && p.y >= self.a.y.min(self.b.y)
            && p.y <= self.a.y.max(self.b.y)
    }
}

/// Shortest distance between the closed segments `p1`–`p2` and `q1`–`q2`
/// ([`Segment::distance_to_segment`]).
pub fn segment_distance(p1: Point, p2: Point, q1: Point, q2: Point) -> f64 {
    Segment::new(p1, p2).distance_to_segment(&Segment::new(q1, q2))
}

/// Side of the directed line `a → b` that `c` is on: `Greater` left (counter-clockwise),
/// `Less` right, `Equal` on it (also for a NaN cross product, so NaN never counts as a side).
fn orientation(a: Point, b: Point, c: Point) -> Ordering {
    (b - a)
        .cross(c - a)
        .partial_cmp(&0.0)
        .unwrap_or(Ordering::Equal)
}

/// Whether the straight line from `from` to `to` meets none of `walls` (touching blocks).
/// Cost: one [`Segment::intersects`] per wall.
pub fn line_of_sight(from: Point, to: Point, walls: &[Segment]) -> bool {
    let sight = Segment::new(from, to);
    !walls.iter().any(|w| w.intersects(&sight))
}

#[cfg(test)]
mod tests;
