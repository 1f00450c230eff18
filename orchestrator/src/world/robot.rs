//! Robots as the world sees them: holonomic discs with a speed limit and a battery.
//! Robot–robot collisions are ignored (robots may overlap); walls and the arena border are not.

use nav::{Point, Segment, move_disc};

use crate::scenario::RobotType;

/// Whether a robot can act.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum RobotStatus {
    /// Moving and suppressing on command.
    Active,
    /// Battery empty: it stays where it is and does nothing.
    Depleted,
    /// Its process died (`World::mark_lost`): it stays where it is and does nothing.
    Lost,
}

/// What came of a robot's suppression command in the last step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum AttemptResult {
    /// The attempt knocked the fire down a step.
    Success,
    /// The attempt was made and failed.
    Failure,
    /// In reach, but the fire had no room for another robot (its type's `crews`).
    CrowdedOut,
    /// Not attempted: unknown or extinguished fire, out of reach, or an empty battery.
    Refused,
}

/// A robot's last suppression command and its result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LastSuppression {
    /// The tick the command was for.
    pub tick: u32,
    /// The fire it named.
    pub fire: u32,
    /// What came of it.
    pub result: AttemptResult,
}

/// One robot's physical state.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Robot {
    /// Id, `0..fleet.count`.
    pub id: u32,
    /// Index into the scenario's robot types.
    pub robot_type: usize,
    /// Centre, metres.
    pub position: Point,
    /// Direction of its last move, radians from +x.
    pub heading: f64,
    /// Disc radius, metres.
    pub radius: f64,
    /// Speed limit, m/s.
    pub speed_limit: f64,
    /// Energy left.
    pub battery: f64,
    /// Energy when full.
    pub battery_capacity: f64,
    /// Active, depleted or lost.
    pub status: RobotStatus,
    /// Total distance driven, metres.
    pub travelled: f64,
    /// Its last suppression command and what came of it (kept until the next one).
    pub last_suppression: Option<LastSuppression>,
}

impl Robot {
    /// Whether it obeys commands.
    pub fn is_active(&self) -> bool {
        self.status == RobotStatus::Active
    }

    /// Battery left as a fraction of capacity.
    pub fn battery_fraction(&self) -> f64 {
        if self.battery_capacity > 0.0 {
            (self.battery / self.battery_capacity).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Spends `energy`; an empty battery makes the robot depleted. Returns whether it did.
    pub(crate) fn spend(&mut self, energy: f64) -> bool {
        self.battery = (self.battery - energy).max(0.0);
        // A rounding crumb of energy is no energy: without this a robot could creep forever.
        if self.battery <= 1e-9 {
            self.battery = 0.0;
        }
        if self.battery <= 0.0 && self.status == RobotStatus::Active {
            self.status = RobotStatus::Depleted;
            return true;
        }
        false
    }

    /// Drives for one tick at `velocity` (clamped to the speed limit, and to what the battery
    /// can still pay for), colliding with `walls`. Returns the distance travelled.
    pub(crate) fn drive(
        &mut self,
        velocity: Point,
        dt: f64,
        ty: &RobotType,
        walls: &[Segment],
    ) -> f64 {
        if !self.is_active() || !velocity.is_finite() {
            return 0.0;
        }
        let speed = velocity.norm();
        let mut reach = speed.min(self.speed_limit) * dt;
        if ty.drain_per_metre > 0.0 {
            reach = reach.min(self.battery / ty.drain_per_metre);
        }
        // Validated inputs keep these finite; `<=` also catches a zero speed limit.
        if speed <= 0.0 || reach <= 0.0 {
            return 0.0;
        }
        let displacement = velocity * (reach / speed);
        let motion = move_disc(self.position, displacement, self.radius, walls);
        let moved = motion.end - self.position;
        if moved.norm() > 0.0 {
            self.heading = moved.y.atan2(moved.x);
        }
        self.position = motion.end;
        self.travelled += motion.travelled;
        motion.travelled
    }
}
