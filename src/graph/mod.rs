//! The planning graph: the node lattice, the incremental belief graph with frontier utilities, the
//! optimistic navigation graph, shortest paths and the guidepost.

pub mod belief;
pub mod guidepost;
pub mod lattice;
pub mod nav;
pub mod search;

pub use belief::{BeliefGraph, GraphParams, NO_NODE, Node, NodeId};
pub use lattice::{K_SLOTS, Lattice, SELF_SLOT};
