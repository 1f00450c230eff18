//! The orchestrator: the simulated world, the clock, and the supervision of every process of a
//! swarm run. The binary (`main.rs`) is a thin command line over [`run::run`]; the benchmarks
//! live apart in [`bench`].

pub mod bench;
pub mod config;
pub mod error;
pub mod faults;
pub mod lockstep;
pub mod render;
pub mod report;
pub mod run;
pub mod scenario;
pub mod swarm;
pub mod wire;
pub mod world;
