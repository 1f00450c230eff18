//! The orchestrator: the simulated world, the clock, and the supervision of every process of a
//! swarm run. The binary (`main.rs`) is a thin command line over [`run::run`].

pub mod bench_bus;
pub mod bench_faults;
pub mod compare;
pub mod faults;
pub mod lockstep;
pub mod render;
pub mod report;
pub mod run;
pub mod scenario;
pub mod swarm;
pub mod wire;
pub mod world;
