//! Disc motion: how the world moves a disc robot against walls. The swept disc stops at the
//! first wall and slides along it, so a robot never passes through one.

use crate::point::Point;
use crate::segment::Segment;

/// How far (metres) a robot stops short of a wall, so that rounding never puts it inside.
pub const CONTACT_SKIN: f64 = 1e-6;
/// Where a moving disc first touches a wall.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// Fraction of the attempted displacement done before contact, in `[0, 1]`.
    pub t: f64,
    /// Unit normal of the wall surface at the contact, pointing toward the disc.
    pub normal: Point,
}

impl Segment {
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
mod tests;
