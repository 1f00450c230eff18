//! The recorder of a swarm run, a process on the bus like `ros2 bag record`: it subscribes to
//! every topic, takes each sample out of shared memory as it comes, and answers every frame
//! (the lockstep waits for that answer, so nothing is lost); a thread at idle priority turns
//! the samples into an MCAP file and the Foxglove live view.
//!
//! - [`sample`]: a sample taken off the bus, and the tick it belongs to;
//! - [`channels`]: the recording's channels (`/world` and `/bus/<topic>`), their encodings and
//!   schemas, and each sample's JSON;
//! - [`scene`]: the world of a tick as a `foxglove.SceneUpdate`;
//! - [`file`]: the MCAP file;
//! - [`live`]: the live view, a server of the Foxglove WebSocket protocol;
//! - [`process`]: the process: its ports, its answer to every frame, its end.

pub mod channels;
pub mod file;
pub mod live;
pub mod process;
pub mod sample;
pub mod scene;

pub use channels::{Channel, SliceSample};
pub use process::{RecorderArgs, RecorderConfig, TypeStyle};
