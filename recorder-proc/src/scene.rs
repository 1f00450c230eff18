//! The world of one tick as a `foxglove.SceneUpdate`, drawn in the arena's plane (frame
//! `arena`, metres, z up): one entity per robot (`robot/<id>`, a sphere coloured by its type,
//! its type, status, battery and goal in its metadata, and a line to its goal when it has
//! one), per burning fire (`fire/<id>`, a disc sized by its radius, coloured by its type,
//! opaque as it burns hot) and per wall (`wall/<i>`). Every update first deletes everything, so
//! a fire that went out disappears.
//!
//! A tick's scene needs its frame (the robots' bodies), its truth (the fires) and the
//! assignment in force (the lines); it is drawn as soon as the frame and the truth are in.

use std::collections::BTreeMap;

use bus::{
    AssignmentHeader, BodyStatus, FireTruth, NONE, RobotKind, RobotOrder, RobotSense, TruthHeader,
    Wall,
};
use foxglove::messages::{
    Color, CylinderPrimitive, KeyValuePair, LinePrimitive, Point3, Pose, Quaternion, SceneEntity,
    SceneEntityDeletion, SceneUpdate, SpherePrimitive, Timestamp, Vector3, line_primitive,
    scene_entity_deletion,
};

use crate::process::{RecorderConfig, TypeStyle};
use crate::sample::Sample;

/// The frame every entity is drawn in.
pub const FRAME_ID: &str = "arena";
/// Ticks a frame or a truth waits for its partner before it is given up (realtime drops).
const PENDING_TICKS: u64 = 16;
/// Assignments kept for lines (the one in force is always among the newest).
const KEPT_ASSIGNMENTS: usize = 4;

/// Builds the scene of each tick from the samples, in the order they were taken.
#[derive(Debug)]
pub struct SceneBuilder {
    dt: f64,
    robot_types: Vec<TypeStyle>,
    fire_types: Vec<TypeStyle>,
    walls: Vec<Wall>,
    kinds: Vec<RobotKind>,
    frames: BTreeMap<u64, Vec<RobotSense>>,
    truths: BTreeMap<u64, (TruthHeader, Vec<FireTruth>)>,
    assignments: BTreeMap<u64, (AssignmentHeader, Vec<RobotOrder>)>,
}

/// Nanoseconds of simulated time at `tick` (tick × dt, from 0).
pub fn tick_ns(tick: u64, dt: f64) -> u64 {
    (tick as f64 * dt * 1e9).round() as u64
}

impl SceneBuilder {
    /// A builder for a run of `config`.
    pub fn new(config: &RecorderConfig) -> Self {
        Self {
            dt: config.dt,
            robot_types: config.robot_types.clone(),
            fire_types: config.fire_types.clone(),
            walls: Vec::new(),
            kinds: Vec::new(),
            frames: BTreeMap::new(),
            truths: BTreeMap::new(),
            assignments: BTreeMap::new(),
        }
    }

    /// Takes one sample; returns a tick and its scene when the sample completes one.
    pub fn take(&mut self, sample: &Sample) -> Option<(u64, SceneUpdate)> {
        let tick = match sample {
            Sample::Map(map) => {
                self.walls = map.walls().to_vec();
                self.kinds = map.kinds().to_vec();
                return None;
            }
            Sample::Assignment(h, orders) => {
                self.assignments.insert(h.epoch, (**h, orders.clone()));
                while self.assignments.len() > KEPT_ASSIGNMENTS {
                    self.assignments.pop_first();
                }
                return None;
            }
            Sample::Frame(h, robots) if !sample.is_stop() => {
                self.frames.insert(h.tick, robots.clone());
                h.tick
            }
            Sample::Truth(h, fires) => {
                self.truths.insert(h.tick, (*h, fires.clone()));
                h.tick
            }
            _ => return None,
        };
        let scene = match (self.frames.remove(&tick), self.truths.remove(&tick)) {
            (Some(robots), Some((truth, fires))) => {
                Some((tick, self.draw(&truth, &robots, &fires)))
            }
            (robots, truth) => {
                // Put back what waits for its partner.
                if let Some(r) = robots {
                    self.frames.insert(tick, r);
                }
                if let Some(t) = truth {
                    self.truths.insert(tick, t);
                }
                None
            }
        };
        let oldest = tick.saturating_sub(PENDING_TICKS);
        self.frames.retain(|t, _| *t >= oldest);
        self.truths.retain(|t, _| *t >= oldest);
        scene
    }

    fn draw(&self, truth: &TruthHeader, robots: &[RobotSense], fires: &[FireTruth]) -> SceneUpdate {
        let ns = tick_ns(truth.tick, self.dt);
        let stamp = Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32);
        let entity = |id: String, metadata: Vec<KeyValuePair>| SceneEntity {
            timestamp: Some(stamp),
            frame_id: FRAME_ID.into(),
            id,
            metadata,
            ..Default::default()
        };
        let mut entities = Vec::with_capacity(self.walls.len() + fires.len() + robots.len());
        for (i, wall) in self.walls.iter().enumerate() {
            let mut e = entity(format!("wall/{i}"), Vec::new());
            e.lines.push(line(
                [wall.a.x, wall.a.y],
                [wall.b.x, wall.b.y],
                0.4,
                colour("#1f3fff", 1.0),
            ));
            entities.push(e);
        }
        for fire in fires {
            let style = self.fire_types.get(fire.fire_type as usize);
            let mut e = entity(
                format!("fire/{}", fire.id),
                vec![
                    kv("type", style.map_or("?", |s| s.name.as_str())),
                    kv("intensity", &format!("{:.3}", fire.intensity)),
                    kv("radius_m", &format!("{:.2}", fire.radius)),
                ],
            );
            let d = 2.0 * (fire.radius as f64).max(0.5);
            e.cylinders.push(CylinderPrimitive {
                pose: Some(pose(fire.position.x, fire.position.y, 0.05)),
                size: Some(Vector3 {
                    x: d,
                    y: d,
                    z: 0.1 + fire.intensity as f64,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(colour(
                    style.map_or("#ff7f00", |s| s.colour.as_str()),
                    0.3 + 0.6 * fire.intensity as f64,
                )),
            });
            entities.push(e);
        }
        let assignment = self.assignments.get(&truth.epoch);
        for r in robots {
            let style = self.robot_types.get(r.kind as usize);
            let goal = assignment.and_then(|(h, orders)| {
                let order = orders.get(r.robot as usize)?;
                (order.goal != NONE).then(|| h.goals().get(order.goal as usize))?
            });
            let status = match r.status {
                BodyStatus::ACTIVE => "active",
                BodyStatus::DEPLETED => "depleted",
                _ => "lost",
            };
            let mut e = entity(
                format!("robot/{}", r.robot),
                vec![
                    kv("type", style.map_or("?", |s| s.name.as_str())),
                    kv("status", status),
                    kv("battery", &format!("{:.1}", r.battery)),
                    kv(
                        "goal",
                        &goal.map_or("none".into(), |g| format!("fire/{}", g.fire)),
                    ),
                ],
            );
            let radius = self
                .kinds
                .get(r.kind as usize)
                .map_or(0.5, |k| k.radius as f64);
            let d = 2.0 * radius.max(0.4);
            let alpha = if r.status == BodyStatus::ACTIVE {
                1.0
            } else {
                0.35
            };
            let hue = style.map_or("#555555", |s| s.colour.as_str());
            e.spheres.push(SpherePrimitive {
                pose: Some(pose(r.position.x, r.position.y, d / 2.0)),
                size: Some(Vector3 { x: d, y: d, z: d }),
                color: Some(colour(hue, alpha)),
            });
            if let Some(g) = goal.filter(|_| r.status == BodyStatus::ACTIVE) {
                // The fire where it is now; its last seen position if it is out.
                let to = fires
                    .iter()
                    .find(|f| f.id == g.fire)
                    .map_or(g.position, |f| f.position);
                e.lines.push(line(
                    [r.position.x, r.position.y],
                    [to.x, to.y],
                    0.15,
                    colour(hue, 0.6),
                ));
            }
            entities.push(e);
        }
        SceneUpdate {
            deletions: vec![SceneEntityDeletion {
                timestamp: Some(stamp),
                r#type: scene_entity_deletion::Type::All as i32,
                id: String::new(),
            }],
            entities,
        }
    }
}

fn kv(key: &str, value: &str) -> KeyValuePair {
    KeyValuePair {
        key: key.into(),
        value: value.into(),
    }
}

fn pose(x: f32, y: f32, z: f64) -> Pose {
    Pose {
        position: Some(Vector3 {
            x: x as f64,
            y: y as f64,
            z,
        }),
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }),
    }
}

fn line(a: [f32; 2], b: [f32; 2], thickness: f64, color: Color) -> LinePrimitive {
    let point = |p: [f32; 2]| Point3 {
        x: p[0] as f64,
        y: p[1] as f64,
        z: 0.1,
    };
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose(0.0, 0.0, 0.0)),
        thickness,
        scale_invariant: false,
        points: vec![point(a), point(b)],
        color: Some(color),
        ..Default::default()
    }
}

/// `#rrggbb` and an alpha as a Foxglove colour (grey if the text is no colour).
fn colour(hex: &str, alpha: f64) -> Color {
    let channel = |i: usize| {
        hex.get(1 + 2 * i..3 + 2 * i)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .map_or(0.5, |v| v as f64 / 255.0)
    };
    Color {
        r: channel(0),
        g: channel(1),
        b: channel(2),
        a: alpha,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{FrameHeader, GoalSpec, Point, WorldMap};

    fn config() -> RecorderConfig {
        RecorderConfig {
            dt: 0.5,
            robot_types: vec![TypeStyle {
                name: "water".into(),
                colour: "#17becf".into(),
            }],
            fire_types: vec![TypeStyle {
                name: "wood".into(),
                colour: "#ff7f00".into(),
            }],
            metadata: BTreeMap::new(),
        }
    }

    #[test]
    fn a_tick_is_drawn_when_its_frame_and_truth_are_in() {
        let mut b = SceneBuilder::new(&config());
        let mut map = WorldMap {
            n_walls: 1,
            n_kinds: 1,
            ..Default::default()
        };
        map.walls[0] = Wall {
            a: Point { x: 0.0, y: 0.0 },
            b: Point { x: 10.0, y: 0.0 },
        };
        assert!(b.take(&Sample::Map(Box::new(map))).is_none());
        let mut assignment = AssignmentHeader {
            epoch: 2,
            n_goals: 1,
            ..Default::default()
        };
        assignment.goals[0] = GoalSpec {
            goal: 1,
            fire: 9,
            ..Default::default()
        };
        let orders = vec![RobotOrder { goal: 0 }, RobotOrder::default()];
        assert!(
            b.take(&Sample::Assignment(Box::new(assignment), orders))
                .is_none()
        );
        let robots = vec![
            RobotSense {
                robot: 0,
                ..Default::default()
            },
            RobotSense {
                robot: 1,
                ..Default::default()
            },
        ];
        let frame = FrameHeader {
            tick: 4,
            robots: 2,
            ..Default::default()
        };
        assert!(b.take(&Sample::Frame(frame, robots)).is_none());
        let truth = TruthHeader {
            tick: 4,
            epoch: 2,
            burning: 1,
            ..Default::default()
        };
        let fire = FireTruth {
            id: 9,
            position: Point { x: 5.0, y: 5.0 },
            intensity: 0.5,
            radius: 2.0,
            ..Default::default()
        };
        let (tick, scene) = b.take(&Sample::Truth(truth, vec![fire])).unwrap();
        assert_eq!(tick, 4);
        let ids: Vec<&str> = scene.entities.iter().map(|e| e.id.as_str()).collect();
        assert_eq!(ids, ["wall/0", "fire/9", "robot/0", "robot/1"]);
        // Robot 0 has fire 9 and a line to it; robot 1 explores.
        assert_eq!(scene.entities[2].lines.len(), 1);
        assert_eq!(scene.entities[2].lines[0].points[1].x, 5.0);
        assert!(scene.entities[3].lines.is_empty());
        let goal = |e: &SceneEntity| {
            e.metadata
                .iter()
                .find(|kv| kv.key == "goal")
                .map(|kv| kv.value.clone())
        };
        assert_eq!(goal(&scene.entities[2]).as_deref(), Some("fire/9"));
        assert_eq!(goal(&scene.entities[3]).as_deref(), Some("none"));
        // Logged at tick × dt.
        let stamp = scene.entities[0].timestamp.unwrap();
        assert_eq!(stamp, Timestamp::new(2, 0));
    }

    #[test]
    fn simulated_time_is_tick_times_dt() {
        assert_eq!(tick_ns(0, 0.1), 0);
        assert_eq!(tick_ns(3, 0.1), 300_000_000);
        assert_eq!(tick_ns(2000, 0.5), 1_000_000_000_000);
    }
}
