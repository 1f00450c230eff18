//! The orchestrator: the simulated world, the clock, and the supervision of every process of a
//! swarm run. The binary (`main.rs`) is a thin command line over [`run::run`]; the benchmarks
//! live apart in [`bench`].

pub mod bench;
pub mod config;
pub mod consensus;
pub mod error;
pub mod faults;
pub mod host;
pub mod lockstep;
pub mod page;
pub mod plot;
pub mod recording;
pub mod remote;
pub mod render;
pub mod replay;
pub mod report;
pub mod run;
pub mod scenario;
pub mod swarm;
pub mod trace;
pub mod usage;
pub mod wire;
pub mod world;
