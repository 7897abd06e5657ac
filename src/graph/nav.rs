//! The optimistic navigation graph: every lattice point of the map plus the goal, 5x5-stencil
//! edges (the goal is linked to the lattice points within two spacings), and edge costs that treat
//! unknown space as free. Edges that touch the robot's own vertex must be collision-free in known
//! space, so the first move of any finite-cost path only drives through known free cells.

use super::belief::{edge_cost_cm, heuristic_cm};
use super::lattice::{K_SLOTS, Lattice, SELF_SLOT, slot_offset};
use crate::map::los::{Blocking, line_of_sight};
use crate::map::{OccupancyGrid, Pos};

/// Vertex id: dense lattice index, or `goal_id()` for the goal.
pub type VertexId = u32;

/// Static topology of the navigation graph.
#[derive(Debug, Clone)]
pub struct NavGraph {
    pub lattice: Lattice,
    pub goal: Pos,
    resolution: f64,
    width: usize,
    height: usize,
    adj: Vec<Vec<VertexId>>,
}

impl NavGraph {
    /// The graph over `grid`'s extent, lattice anchored at `anchor`, with the goal cell `goal`.
    pub fn new(grid: &OccupancyGrid, anchor: Pos, spacing: i32, goal: Pos) -> NavGraph {
        let lattice = Lattice::new(grid, anchor, spacing);
        let n = lattice.len();
        let goal_id = n as VertexId;
        let mut adj: Vec<Vec<VertexId>> = vec![Vec::with_capacity(K_SLOTS); n + 1];
        for (d, a) in adj.iter_mut().enumerate().take(n) {
            let (i, j) = lattice.coords(d);
            for s in 0..K_SLOTS {
                if s == SELF_SLOT {
                    continue;
                }
                let (di, dj) = slot_offset(s);
                if let Some(m) = lattice.dense(i + di, j + dj) {
                    a.push(m as VertexId);
                }
            }
        }
        let reach = 2 * lattice.spacing;
        for d in 0..n {
            let (i, j) = lattice.coords(d);
            let c = lattice.cell(i, j);
            if (c.x - goal.x).abs() <= reach && (c.y - goal.y).abs() <= reach {
                adj[d].push(goal_id);
                adj[n].push(d as VertexId);
            }
        }
        NavGraph {
            lattice,
            goal,
            resolution: grid.resolution(),
            width: grid.width(),
            height: grid.height(),
            adj,
        }
    }

    /// Whether this graph was built for a grid of this shape, anchor and goal.
    pub fn matches(&self, grid: &OccupancyGrid, anchor: Pos, goal: Pos) -> bool {
        self.width == grid.width()
            && self.height == grid.height()
            && self.lattice.anchor == anchor
            && self.goal == goal
            && self.resolution == grid.resolution()
    }

    pub fn len(&self) -> usize {
        self.adj.len()
    }

    pub fn is_empty(&self) -> bool {
        self.adj.is_empty()
    }

    pub fn goal_id(&self) -> VertexId {
        self.lattice.len() as VertexId
    }

    /// The cell of a vertex.
    pub fn cell(&self, v: VertexId) -> Pos {
        if v == self.goal_id() {
            self.goal
        } else {
            let (i, j) = self.lattice.coords(v as usize);
            self.lattice.cell(i, j)
        }
    }

    /// The vertex at a cell (the goal first), if any.
    pub fn vertex_at(&self, p: Pos) -> Option<VertexId> {
        if p == self.goal {
            return Some(self.goal_id());
        }
        let (i, j) = self.lattice.coords_of_cell(p)?;
        self.lattice.dense(i, j).map(|d| d as VertexId)
    }

    /// Neighbours of a vertex (undirected, static).
    pub fn neighbours(&self, v: VertexId) -> &[VertexId] {
        &self.adj[v as usize]
    }

    /// Current cost of edge `u`-`v` in centimetres, `None` when blocked: occupied cells block,
    /// unknown cells block only on edges touching the robot's vertex. Symmetric.
    pub fn cost(
        &self,
        belief: &OccupancyGrid,
        robot: VertexId,
        u: VertexId,
        v: VertexId,
    ) -> Option<u64> {
        let (a, b) = (self.cell(u), self.cell(v));
        let blocking = if u == robot || v == robot {
            Blocking::OccupiedOrUnknown
        } else {
            Blocking::Occupied
        };
        line_of_sight(belief, a, b, blocking).then(|| edge_cost_cm(a, b, self.resolution))
    }

    /// Admissible, consistent straight-line heuristic between two vertices (centimetres).
    pub fn heuristic(&self, u: VertexId, v: VertexId) -> u64 {
        heuristic_cm(self.cell(u), self.cell(v), self.resolution)
    }

    /// Upper bound of an edge's length in cells (used to find edges near changed cells).
    pub fn max_edge_cells(&self) -> i32 {
        3 * self.lattice.spacing
    }
}
