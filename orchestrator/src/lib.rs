//! placeholder

pub mod render;
pub mod scenario;
pub mod world;
