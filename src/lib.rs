//! cogniplan: uncertainty-guided exploration and navigation planning (CogniPlan, CoRL 2025).
//!
//! Modules: [`map`] (grids and codecs), [`sim`] (worlds, LiDAR, episodes), [`graph`] (planning
//! graph), [`plan`] (planners), [`bench`] (evaluation harness), [`render`] (pictures).

pub mod bench;
pub mod graph;
pub mod map;
pub mod plan;
pub mod policy;
pub mod predict;
pub mod render;
pub mod service;
pub mod sim;
