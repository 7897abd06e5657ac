//! The planning graph: the node lattice, the incremental belief graph with frontier utilities, the
//! optimistic navigation graph, shortest paths, the guidepost and the
//! learned planner's graph observation.

pub mod belief;
pub mod goal;
pub mod guidepost;
pub mod lattice;
pub mod nav;
pub mod observe;
pub mod search;

pub use belief::{BeliefGraph, GraphParams, NO_NODE, Node, NodeId};
pub use goal::NAV_NODE_DIM;
pub use lattice::{K_SLOTS, Lattice, SELF_SLOT};
pub use observe::{
    LatticeGraph, MAX_NODES, NODE_DIM, Observation, ObserveError, ObserveOptions,
    critic_observation, policy_observation,
};
