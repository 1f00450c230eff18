//! One robot's controller and its process loop.
//!
//! [`controller`] and [`nav`] decide what the robot does from what it senses; [`process`] runs
//! that as an OS process on the swarm's bus; [`resources`] measures the process itself.

pub mod controller;
pub mod nav;
pub mod process;
pub mod resources;

pub use controller::{
    Command, Controller, ControllerConfig, ControllerError, FireSeen, Order, RememberedFire,
    RobotParams, Sensing, Status, TickError,
};
pub use nav::{
    DistanceField, GridSpec, Map, NavConfig, Navigator, OccupancyGrid, Path, PlanError, Point,
    Segment,
};
pub use resources::{ProcessResources, ResourceError, ResourceProbe};
