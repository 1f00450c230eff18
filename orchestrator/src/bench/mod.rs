//! The benchmarks, kept apart from the runtime's paths: `compare` (every policy on the same
//! seeds), `bench-bus` (the bus against raw iceoryx2, Unix sockets and TCP) and `bench-faults`
//! (what faults cost and how fast they are noticed), `bench-scale` (swarm sizes side by side),
//! `bench-cpus` (what each CPU gives a realtime loop on this machine) and `bench-ab` (this binary
//! against another, their swarms running at the same time). Each drives whole runs or peer
//! processes through the runtime's public types; nothing of the runtime depends on them.

pub mod ab;
pub mod bus;
pub mod compare;
pub mod cpus;
pub mod faults;
pub mod record;
pub mod scale;
