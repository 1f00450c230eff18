//! One robot's controller and its process loop.
//!
//! [`controller`] decides what the robot does from what it senses, planning and following paths
//! with the `nav` crate; [`process`] runs that as an OS process on the swarm's bus;
//! [`consensus`] is its CBBA on the bus when no planner allocates; [`resources`] measures the
//! process itself.

pub mod consensus;
pub mod controller;
pub mod process;
pub mod resources;

pub use controller::{
    Command, Controller, ControllerConfig, ControllerError, FireSeen, Order, RememberedFire,
    RobotParams, Sensing, Status, TickError,
};
pub use resources::{ProcessResources, ResourceError, ResourceProbe};
