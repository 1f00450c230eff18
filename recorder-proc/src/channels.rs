//! The recording's channels: `/world`, the world of every tick as a `foxglove.SceneUpdate`
//! (protobuf, the Foxglove schema), and `/bus/<topic>`, every sample of a bus topic as JSON
//! with a JSON Schema generated from the message types (field names as in the Rust types).

use std::borrow::Cow;

use bus::{
    AnalyzerStatus, AssignmentHeader, Candidate, FireTruth, FrameHeader, Presence, ProblemHeader,
    RobotOrder, RobotReport, RobotSense, TruthHeader, WorldMap,
};
use foxglove::Encode;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::sample::Sample;

/// A channel of the recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// `/world`: the scene of every tick.
    World,
    /// `/bus/map`.
    Map,
    /// `/bus/frame`.
    Frame,
    /// `/bus/report`.
    Report,
    /// `/bus/problem`.
    Problem,
    /// `/bus/assignment`.
    Assignment,
    /// `/bus/analyzer-status`.
    AnalyzerStatus,
    /// `/bus/presence`.
    Presence,
    /// `/bus/truth`: the world's truth the scene is drawn from (damage, fires).
    Truth,
}

/// A schema: name, encoding, data.
#[derive(Debug, Clone)]
pub struct SchemaData {
    /// Schema name (`foxglove.SceneUpdate`, `swarm.RobotReport`, …).
    pub name: String,
    /// `protobuf` or `jsonschema`.
    pub encoding: &'static str,
    /// The schema itself: a protobuf `FileDescriptorSet` or a JSON Schema.
    pub data: Cow<'static, [u8]>,
}

impl Channel {
    /// Every channel, in the order they are registered.
    pub const ALL: [Channel; 9] = [
        Channel::World,
        Channel::Map,
        Channel::Frame,
        Channel::Report,
        Channel::Problem,
        Channel::Assignment,
        Channel::AnalyzerStatus,
        Channel::Presence,
        Channel::Truth,
    ];

    /// The channel's topic in the recording.
    pub fn topic(self) -> &'static str {
        match self {
            Channel::World => "/world",
            Channel::Map => "/bus/map",
            Channel::Frame => "/bus/frame",
            Channel::Report => "/bus/report",
            Channel::Problem => "/bus/problem",
            Channel::Assignment => "/bus/assignment",
            Channel::AnalyzerStatus => "/bus/analyzer-status",
            Channel::Presence => "/bus/presence",
            Channel::Truth => "/bus/truth",
        }
    }

    /// The channel whose topic is `topic`.
    pub fn from_topic(topic: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.topic() == topic)
    }

    /// `protobuf` for `/world`, `json` for the bus.
    pub fn message_encoding(self) -> &'static str {
        match self {
            Channel::World => "protobuf",
            _ => "json",
        }
    }

    /// The channel's schema.
    pub fn schema(self) -> SchemaData {
        fn json<T: JsonSchema>(name: &str) -> SchemaData {
            let schema = schemars::schema_for!(T);
            SchemaData {
                name: format!("swarm.{name}"),
                encoding: "jsonschema",
                data: Cow::Owned(serde_json::to_vec(&schema).unwrap_or_default()),
            }
        }
        match self {
            Channel::World => {
                // The SDK always has the schema of its own messages.
                let schema = foxglove::messages::SceneUpdate::get_schema();
                SchemaData {
                    name: schema
                        .as_ref()
                        .map_or_else(|| "foxglove.SceneUpdate".into(), |s| s.name.clone()),
                    encoding: "protobuf",
                    data: schema.map_or(Cow::Borrowed(&[][..]), |s| s.data),
                }
            }
            Channel::Map => json::<WorldMap>("WorldMap"),
            Channel::Frame => json::<SliceSample<FrameHeader, RobotSense>>("Frame"),
            Channel::Report => json::<RobotReport>("RobotReport"),
            Channel::Problem => json::<SliceSample<ProblemHeader, Candidate>>("Problem"),
            Channel::Assignment => json::<SliceSample<AssignmentHeader, RobotOrder>>("Assignment"),
            Channel::AnalyzerStatus => json::<AnalyzerStatus>("AnalyzerStatus"),
            Channel::Presence => json::<Presence>("Presence"),
            Channel::Truth => json::<SliceSample<TruthHeader, FireTruth>>("Truth"),
        }
    }
}

/// A sample of a slice topic as JSON: its header and its entries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SliceSample<H, E> {
    /// The header.
    pub header: H,
    /// The entries (a frame: one per robot; a problem: the candidate pairs; an assignment: one
    /// order per robot; the truth: the burning fires).
    pub entries: Vec<E>,
}

/// [`SliceSample`] without copying.
#[derive(Serialize)]
struct SliceRef<'a, H, E> {
    header: &'a H,
    entries: &'a [E],
}

/// Writes `sample`'s JSON into `buf`.
pub fn write_json(sample: &Sample, buf: &mut Vec<u8>) -> Result<(), serde_json::Error> {
    fn slice<H: Serialize, E: Serialize>(
        buf: &mut Vec<u8>,
        header: &H,
        entries: &[E],
    ) -> Result<(), serde_json::Error> {
        serde_json::to_writer(buf, &SliceRef { header, entries })
    }
    match sample {
        Sample::Map(m) => serde_json::to_writer(buf, m.as_ref()),
        Sample::Frame(h, e) => slice(buf, h, e),
        Sample::Report(r) => serde_json::to_writer(buf, r.as_ref()),
        Sample::Problem(h, e) => slice(buf, h.as_ref(), e),
        Sample::Assignment(h, e) => slice(buf, h.as_ref(), e),
        Sample::Status(s) => serde_json::to_writer(buf, s.as_ref()),
        Sample::Presence(p) => serde_json::to_writer(buf, p),
        Sample::Truth(h, e) => slice(buf, h, e),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_channel_has_a_schema_and_a_distinct_topic() {
        let mut topics: Vec<&str> = Channel::ALL.iter().map(|c| c.topic()).collect();
        topics.sort_unstable();
        topics.dedup();
        assert_eq!(topics.len(), Channel::ALL.len());
        for c in Channel::ALL {
            let s = c.schema();
            assert!(!s.data.is_empty(), "{c:?}");
            assert_eq!(Channel::from_topic(c.topic()), Some(c));
        }
        assert_eq!(Channel::World.schema().name, "foxglove.SceneUpdate");
    }

    #[test]
    fn a_report_is_json_with_the_rust_field_names_and_reads_back() {
        let report = RobotReport {
            tick: 7,
            battery: 3.5,
            ..Default::default()
        };
        let mut buf = Vec::new();
        write_json(&Sample::Report(Box::new(report)), &mut buf).unwrap();
        let value: serde_json::Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(value["tick"], 7);
        assert_eq!(value["meta"]["seq"], 0);
        assert_eq!(value["detections"].as_array().unwrap().len(), 8);
        let back: RobotReport = serde_json::from_slice(&buf).unwrap();
        assert_eq!(back, report);
        // The schema names the same fields.
        let schema: serde_json::Value =
            serde_json::from_slice(&Channel::Report.schema().data).unwrap();
        assert!(schema["properties"]["assignment_epoch"].is_object());
    }

    #[test]
    fn a_problem_with_all_its_goals_reads_back() {
        let mut header = ProblemHeader {
            epoch: 3,
            n_goals: 1,
            ..Default::default()
        };
        header.goals[127].weight = 2.0;
        let candidates = vec![Candidate {
            robot: 1,
            goal: 0,
            effect: 0.5,
            cost: 1.0,
        }];
        let mut buf = Vec::new();
        write_json(
            &Sample::Problem(Box::new(header), candidates.clone()),
            &mut buf,
        )
        .unwrap();
        let back: SliceSample<ProblemHeader, Candidate> = serde_json::from_slice(&buf).unwrap();
        assert_eq!(back.header, header);
        assert_eq!(back.entries, candidates);
    }
}
