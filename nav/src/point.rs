//! Points and vectors of the arena plane.

use std::fmt;
use std::ops::{Add, Mul, Neg, Sub};

/// A point or vector in the arena plane, metres; `x` to the right, `y` up.
///
/// Every operation is the plain IEEE formula written out (no fused multiply-add, `hypot` for
/// lengths), so that the world and the robots, which both call these, get the same bits.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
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

/// Euclidean distance between two points, metres ([`Point::distance`]).
pub fn distance(a: Point, b: Point) -> f64 {
    a.distance(b)
}

/// `(x, y)` with both coordinates in full (`{:?}` of each), as in error messages.
impl fmt::Display for Point {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({:?}, {:?})", self.x, self.y)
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
