//! The arena as the robot knows it: a rectangle with line-segment walls, and the exact
//! geometry (distances, crossings, line of sight) that planning and sensing rely on.

use thiserror::Error;

/// A point or vector in arena coordinates, metres, `(x, y)`.
pub type Point = (f64, f64);

/// One straight wall from `a` to `b` (metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// One end of the wall.
    pub a: Point,
    /// The other end of the wall.
    pub b: Point,
}

/// The arena: `[0, width] × [0, height]` metres with line-segment walls.
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    /// Extent along x, metres.
    pub width: f64,
    /// Extent along y, metres.
    pub height: f64,
    /// Walls the robot must not cross.
    pub obstacles: Vec<Segment>,
}

/// A map field that cannot describe an arena, e.g. `obstacles[3].b.y: NaN`.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("map field `{field}`: {reason}")]
pub struct MapError {
    /// Path of the offending field, e.g. `obstacles[3].b.y`.
    pub field: String,
    /// Why the value is rejected.
    pub reason: String,
}

impl Map {
    /// Checks that the arena has a positive finite size and every wall end is a finite point
    /// inside it.
    pub fn validate(&self) -> Result<(), MapError> {
        for (name, value) in [("width", self.width), ("height", self.height)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(MapError {
                    field: name.to_owned(),
                    reason: format!("must be a positive finite number of metres, got {value}"),
                });
            }
        }
        for (i, segment) in self.obstacles.iter().enumerate() {
            for (end, point) in [("a", segment.a), ("b", segment.b)] {
                for (axis, value, limit) in
                    [("x", point.0, self.width), ("y", point.1, self.height)]
                {
                    if !value.is_finite() {
                        return Err(MapError {
                            field: format!("obstacles[{i}].{end}.{axis}"),
                            reason: format!("must be finite, got {value}"),
                        });
                    }
                    if !(0.0..=limit).contains(&value) {
                        return Err(MapError {
                            field: format!("obstacles[{i}].{end}.{axis}"),
                            reason: format!("{value} lies outside the arena [0, {limit}]"),
                        });
                    }
                }
            }
        }
        Ok(())
    }

    /// True when no wall crosses or touches the sight line from `from` to `to`.
    ///
    /// The line is shortened by a micrometre at both ends so that an observer or a fire lying
    /// exactly on a wall is not hidden by that wall alone. Cost: one test per wall.
    pub fn line_of_sight(&self, from: Point, to: Point) -> bool {
        let d = sub(to, from);
        let len = norm(d);
        if len <= 2.0 * SIGHT_TRIM {
            return true;
        }
        let trim = scale(d, SIGHT_TRIM / len);
        let (p, q) = (add(from, trim), sub(to, trim));
        !self
            .obstacles
            .iter()
            .any(|s| segments_intersect(p, q, s.a, s.b))
    }
}

const SIGHT_TRIM: f64 = 1e-6;

pub(crate) fn add(a: Point, b: Point) -> Point {
    (a.0 + b.0, a.1 + b.1)
}

pub(crate) fn sub(a: Point, b: Point) -> Point {
    (a.0 - b.0, a.1 - b.1)
}

pub(crate) fn scale(a: Point, k: f64) -> Point {
    (a.0 * k, a.1 * k)
}

fn dot(a: Point, b: Point) -> f64 {
    a.0 * b.0 + a.1 * b.1
}

fn cross(a: Point, b: Point) -> f64 {
    a.0 * b.1 - a.1 * b.0
}

pub(crate) fn norm(a: Point) -> f64 {
    a.0.hypot(a.1)
}

/// Euclidean distance between two points, metres.
pub fn distance(a: Point, b: Point) -> f64 {
    norm(sub(a, b))
}

/// Shortest distance from point `p` to the closed segment `a`–`b`.
pub fn point_segment_distance(p: Point, a: Point, b: Point) -> f64 {
    let ab = sub(b, a);
    let len2 = dot(ab, ab);
    if len2 == 0.0 {
        return distance(p, a);
    }
    let t = (dot(sub(p, a), ab) / len2).clamp(0.0, 1.0);
    distance(p, add(a, scale(ab, t)))
}

/// Which side of the directed line `a→b` the point `c` is on: +1 left, -1 right, 0 on it.
fn orientation(a: Point, b: Point, c: Point) -> i8 {
    let v = cross(sub(b, a), sub(c, a));
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}

/// For `c` known to be collinear with `a`–`b`: is it within their bounding box?
fn on_segment(a: Point, b: Point, c: Point) -> bool {
    c.0 >= a.0.min(b.0) && c.0 <= a.0.max(b.0) && c.1 >= a.1.min(b.1) && c.1 <= a.1.max(b.1)
}

/// True when the closed segments `p1`–`p2` and `q1`–`q2` share at least one point
/// (proper crossing, touching, or collinear overlap).
pub fn segments_intersect(p1: Point, p2: Point, q1: Point, q2: Point) -> bool {
    let o1 = orientation(p1, p2, q1);
    let o2 = orientation(p1, p2, q2);
    let o3 = orientation(q1, q2, p1);
    let o4 = orientation(q1, q2, p2);
    if o1 != o2 && o3 != o4 {
        // Each segment's ends lie on different sides of (or on) the other's line.
        return true;
    }
    (o1 == 0 && on_segment(p1, p2, q1))
        || (o2 == 0 && on_segment(p1, p2, q2))
        || (o3 == 0 && on_segment(q1, q2, p1))
        || (o4 == 0 && on_segment(q1, q2, p2))
}

/// Shortest distance between the closed segments `p1`–`p2` and `q1`–`q2` (0 if they meet).
pub fn segment_distance(p1: Point, p2: Point, q1: Point, q2: Point) -> f64 {
    if segments_intersect(p1, p2, q1, q2) {
        return 0.0;
    }
    point_segment_distance(p1, q1, q2)
        .min(point_segment_distance(p2, q1, q2))
        .min(point_segment_distance(q1, p1, p2))
        .min(point_segment_distance(q2, p1, p2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_touching_and_parallel_segments() {
        assert!(segments_intersect(
            (0.0, 0.0),
            (2.0, 2.0),
            (0.0, 2.0),
            (2.0, 0.0)
        ));
        // An end resting on the other segment counts as touching.
        assert!(segments_intersect(
            (0.0, 0.0),
            (1.0, 1.0),
            (1.0, 1.0),
            (2.0, 0.0)
        ));
        assert!(segments_intersect(
            (0.0, 0.0),
            (2.0, 0.0),
            (1.0, 0.0),
            (1.0, 5.0)
        ));
        // Collinear overlap and collinear gap.
        assert!(segments_intersect(
            (0.0, 0.0),
            (2.0, 0.0),
            (1.0, 0.0),
            (3.0, 0.0)
        ));
        assert!(!segments_intersect(
            (0.0, 0.0),
            (1.0, 0.0),
            (2.0, 0.0),
            (3.0, 0.0)
        ));
        // Parallel, apart.
        assert!(!segments_intersect(
            (0.0, 0.0),
            (2.0, 0.0),
            (0.0, 1.0),
            (2.0, 1.0)
        ));
        // Would cross only if extended.
        assert!(!segments_intersect(
            (0.0, 0.0),
            (1.0, 1.0),
            (3.0, 0.0),
            (2.0, 1.5)
        ));
    }

    #[test]
    fn distances_match_hand_computed_values() {
        assert!((point_segment_distance((1.0, 1.0), (0.0, 0.0), (2.0, 0.0)) - 1.0).abs() < 1e-12);
        // Beyond the end: distance to the end point.
        assert!((point_segment_distance((5.0, 4.0), (0.0, 0.0), (2.0, 0.0)) - 5.0).abs() < 1e-12);
        assert!((point_segment_distance((3.0, 4.0), (0.0, 0.0), (0.0, 0.0)) - 5.0).abs() < 1e-12);
        let d = segment_distance((0.0, 1.0), (2.0, 1.0), (1.0, -1.0), (1.0, 0.5));
        assert!((d - 0.5).abs() < 1e-12);
        assert_eq!(
            segment_distance((0.0, 0.0), (2.0, 2.0), (0.0, 2.0), (2.0, 0.0)),
            0.0
        );
    }

    #[test]
    fn sight_is_blocked_by_walls_only() {
        let map = Map {
            width: 10.0,
            height: 10.0,
            obstacles: vec![Segment {
                a: (5.0, 2.0),
                b: (5.0, 8.0),
            }],
        };
        assert!(!map.line_of_sight((2.0, 5.0), (8.0, 5.0)));
        assert!(map.line_of_sight((2.0, 1.0), (8.0, 1.0)));
        // A fire lying on the wall is visible from its side.
        assert!(map.line_of_sight((2.0, 5.0), (5.0, 5.0)));
    }

    #[test]
    fn validation_names_the_field() {
        let mut map = Map {
            width: 10.0,
            height: 10.0,
            obstacles: vec![
                Segment {
                    a: (1.0, 1.0),
                    b: (2.0, 2.0),
                },
                Segment {
                    a: (1.0, 1.0),
                    b: (2.0, f64::NAN),
                },
            ],
        };
        let err = map.validate().unwrap_err();
        assert_eq!(err.field, "obstacles[1].b.y");
        map.obstacles[1].b = (11.0, 2.0);
        assert_eq!(map.validate().unwrap_err().field, "obstacles[1].b.x");
        map.obstacles.pop();
        map.width = -1.0;
        assert_eq!(map.validate().unwrap_err().field, "width");
    }
}
