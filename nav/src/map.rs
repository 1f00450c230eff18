//! The arena as a robot plans in it: a rectangle with line-segment walls.

use thiserror::Error;

use crate::point::Point;
use crate::segment::{Segment, line_of_sight};

/// How much of a sight line [`Map::line_of_sight`] ignores at each end, metres.
const SIGHT_TRIM: f64 = 1e-6;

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
                    [("x", point.x, self.width), ("y", point.y, self.height)]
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
        Segment::new(from, to)
            .shortened(SIGHT_TRIM)
            .is_none_or(|sight| line_of_sight(sight.a, sight.b, &self.obstacles))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sight_is_blocked_by_walls_only() {
        let map = Map {
            width: 10.0,
            height: 10.0,
            obstacles: vec![Segment {
                a: Point::new(5.0, 2.0),
                b: Point::new(5.0, 8.0),
            }],
        };
        assert!(!map.line_of_sight(Point::new(2.0, 5.0), Point::new(8.0, 5.0)));
        assert!(map.line_of_sight(Point::new(2.0, 1.0), Point::new(8.0, 1.0)));
        // A fire lying on the wall is visible from its side.
        assert!(map.line_of_sight(Point::new(2.0, 5.0), Point::new(5.0, 5.0)));
    }

    #[test]
    fn validation_names_the_field() {
        let mut map = Map {
            width: 10.0,
            height: 10.0,
            obstacles: vec![
                Segment {
                    a: Point::new(1.0, 1.0),
                    b: Point::new(2.0, 2.0),
                },
                Segment {
                    a: Point::new(1.0, 1.0),
                    b: Point::new(2.0, f64::NAN),
                },
            ],
        };
        let err = map.validate().unwrap_err();
        assert_eq!(err.field, "obstacles[1].b.y");
        map.obstacles[1].b = Point::new(11.0, 2.0);
        assert_eq!(map.validate().unwrap_err().field, "obstacles[1].b.x");
        map.obstacles.pop();
        map.width = -1.0;
        assert_eq!(map.validate().unwrap_err().field, "width");
    }
}
