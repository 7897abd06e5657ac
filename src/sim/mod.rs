//! The simulator: procedural worlds, the LiDAR model and exploration / navigation episodes.

pub mod dataset;
pub mod episode;
pub mod lidar;
pub mod load;
pub mod world;
pub mod worlds;

pub use episode::{Episode, EpisodeConfig, EpisodeOutcome, SimError, StepRecord};
pub use lidar::Lidar;
pub use world::{LayoutKind, World};
