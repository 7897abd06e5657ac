//! Beliefs that lose free space. The simulator's beliefs only grow (unknown cells become known),
//! but a robot's map does not: a door closes, a person stands in a corridor, a SLAM map is
//! corrected, or known obstacles are grown by the robot's radius as new walls are seen. Edges are
//! formed once and kept (spec §5.3), so without this a streamed graph sent the robot along an
//! edge through a wall that had since appeared, or to a node whose frontiers it could no longer
//! see. Each update now cuts the edges whose line crosses a cell that stopped being known free,
//! puts a cut edge back once its line is clear again, and drops the frontier points that such cells
//! hide from a node's utility. A belief that only grows changes nothing here, so simulated episodes
//! are unchanged.

use super::{BeliefGraph, NO_NODE, NodeId};
use crate::graph::lattice::{K_SLOTS, SELF_SLOT, offset_slot, slot_offset};
use crate::map::frontier::Rect;
use crate::map::los::{Blocking, line_of_sight};
use crate::map::{Cell, OccupancyGrid, Pos};

/// Where free space changed between two beliefs of one shape: the bounding rectangles of the cells
/// that stopped being free, of those that became free, and of those among them that were
/// occupied (a door that opened; never so in a simulated belief, which only grows; for a grown
/// belief the graph reads these from the grid as sensed).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct FreeChange {
    pub lost: Option<Rect>,
    pub gained: Option<Rect>,
    pub reopened: Option<Rect>,
}

fn grow(r: &mut Option<Rect>, p: Pos) {
    let e = r.get_or_insert(Rect {
        x0: p.x,
        y0: p.y,
        x1: p.x + 1,
        y1: p.y + 1,
    });
    e.x0 = e.x0.min(p.x);
    e.y0 = e.y0.min(p.y);
    e.x1 = e.x1.max(p.x + 1);
    e.y1 = e.y1.max(p.y + 1);
}

/// The free-space change from `prev` to `now` (same shape), looked for only where they differ.
pub(super) fn free_change(prev: &OccupancyGrid, now: &OccupancyGrid) -> FreeChange {
    let mut c = FreeChange::default();
    let Some(r) = prev.changed_rect(now) else {
        return c;
    };
    for y in r.y0..r.y1 {
        for x in r.x0..r.x1 {
            let p = Pos::new(x, y);
            match (prev.at(p), now.at(p) == Cell::Free) {
                (Cell::Free, false) => grow(&mut c.lost, p),
                (Cell::Occupied, true) => {
                    grow(&mut c.gained, p);
                    grow(&mut c.reopened, p);
                }
                (Cell::Unknown, true) => grow(&mut c.gained, p),
                _ => {}
            }
        }
    }
    c
}

/// `into` becomes the bitset (row-major, 64 cells a word) of `grid`'s occupied cells.
pub(super) fn occupied_bits(grid: &OccupancyGrid, into: &mut Vec<u64>) {
    into.clear();
    into.extend(grid.cells().chunks(64).map(|c| {
        c.iter()
            .enumerate()
            .fold(0u64, |w, (i, &v)| w | (u64::from(v == Cell::Occupied) << i))
    }));
}

/// The bounding rectangle of the cells occupied in `bits` (an [`occupied_bits`] of a grid of
/// `now`'s shape) and free in `now`.
pub(super) fn reopened_since(bits: &[u64], now: &OccupancyGrid) -> Option<Rect> {
    let (cells, w) = (now.cells(), now.width());
    if bits.len() != cells.len().div_ceil(64) {
        return None;
    }
    let mut r = None;
    for (k, &word) in bits.iter().enumerate() {
        let mut rest = word;
        while rest != 0 {
            let i = k * 64 + rest.trailing_zeros() as usize;
            rest &= rest - 1;
            if cells.get(i) == Some(&Cell::Free) {
                grow(&mut r, Pos::new((i % w) as i32, (i / w) as i32));
            }
        }
    }
    r
}

/// Whether `p` lies closer than `d` to a cell of `r`.
pub(super) fn near(p: Pos, r: &Rect, d: f64) -> bool {
    let dx = (r.x0 - p.x).max(p.x - (r.x1 - 1)).max(0) as f64;
    let dy = (r.y0 - p.y).max(p.y - (r.y1 - 1)).max(0) as f64;
    dx * dx + dy * dy < d * d
}

/// Whether the segment `a`-`b` has a cell in `r` (its bounding box meets `r`).
fn meets(a: Pos, b: Pos, r: &Rect) -> bool {
    a.x.min(b.x) < r.x1 && a.x.max(b.x) >= r.x0 && a.y.min(b.y) < r.y1 && a.y.max(b.y) >= r.y0
}

impl BeliefGraph {
    /// Cuts the edges that `change.lost` blocks and restores the cut ones `change.gained` may
    /// have cleared, with the rule edges are made by (no occupied or unknown cell on the line);
    /// frontier points that `change.lost` hides from a node no longer count in its utility.
    pub(super) fn repair(&mut self, belief: &OccupancyGrid, change: FreeChange) {
        if let Some(gained) = change.gained {
            let mut kept = Vec::with_capacity(self.cut.len());
            for &(id, s) in &self.cut {
                let (a, m) = (&self.nodes[id as usize], self.edge_end(id, s));
                let Some(m) = m else { continue };
                let b = self.nodes[m as usize].cell;
                if a.nbrs[s] == NO_NODE
                    && meets(a.cell, b, &gained)
                    && line_of_sight(belief, a.cell, b, Blocking::OccupiedOrUnknown)
                {
                    let (di, dj) = slot_offset(s);
                    self.nodes[id as usize].nbrs[s] = m;
                    self.nodes[m as usize].nbrs[offset_slot(-di, -dj)] = id;
                } else if self.nodes[id as usize].nbrs[s] == NO_NODE {
                    kept.push((id, s));
                }
            }
            self.cut = kept;
        }
        let Some(lost) = change.lost else {
            return;
        };
        for id in 0..self.nodes.len() as NodeId {
            for s in 0..K_SLOTS {
                let m = self.nodes[id as usize].nbrs[s];
                // Each edge once, from its smaller end.
                if s == SELF_SLOT || m == NO_NODE || m < id {
                    continue;
                }
                let (a, b) = (self.nodes[id as usize].cell, self.nodes[m as usize].cell);
                if meets(a, b, &lost) && !line_of_sight(belief, a, b, Blocking::OccupiedOrUnknown) {
                    let (di, dj) = slot_offset(s);
                    self.nodes[id as usize].nbrs[s] = NO_NODE;
                    self.nodes[m as usize].nbrs[offset_slot(-di, -dj)] = NO_NODE;
                    self.cut.push((id, s));
                }
            }
        }
        // A node no longer sees a frontier point behind the lost cells (its utility counted it).
        let min = self.params.min_utility;
        for n in self.nodes.iter_mut().filter(|n| n.utility > 0) {
            let cell = n.cell;
            let before = n.observable.len();
            n.observable.retain(|&f| {
                !meets(cell, f, &lost)
                    || line_of_sight(belief, cell, f, Blocking::OccupiedOrUnknown)
            });
            if n.observable.len() != before {
                if n.observable.len() as u32 <= min {
                    n.observable.clear();
                }
                n.utility = n.observable.len() as u32;
            }
        }
    }

    /// Frontier points within the utility range of `reopened` (cells that were occupied and are
    /// free now) may be seen again: the ones given up in residual mode while those cells were
    /// shut are offered again.
    pub(super) fn revive(&mut self, belief: &OccupancyGrid, reopened: Rect) {
        let m = self.params.utility_range.ceil() as i32;
        let (w, h) = (belief.width() as i32, belief.height() as i32);
        for y in (reopened.y0 - m).max(0)..(reopened.y1 + m).min(h) {
            for x in (reopened.x0 - m).max(0)..(reopened.x1 + m).min(w) {
                self.dead[(y * w + x) as usize] = false;
            }
        }
    }

    /// The node across slot `s` of node `id`, when the lattice has one there.
    pub(super) fn edge_end(&self, id: NodeId, s: usize) -> Option<NodeId> {
        let (i, j) = self.nodes[id as usize].lat;
        let (di, dj) = slot_offset(s);
        let d = self.lattice.dense(i + di, j + dj)?;
        let m = self.by_lattice[d];
        (m != NO_NODE).then_some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::belief::GraphParams;
    use std::collections::BTreeSet;

    use crate::service::sample::two_rooms;

    fn edges(g: &BeliefGraph) -> BTreeSet<(NodeId, NodeId)> {
        (0..g.len() as NodeId)
            .flat_map(|a| g.node(a).neighbours().map(move |b| (a.min(b), a.max(b))))
            .collect()
    }

    /// Every edge's line is clear in `belief`, and each edge is kept at both ends.
    fn edges_clear(g: &BeliefGraph, belief: &OccupancyGrid) -> Result<(), String> {
        for a in 0..g.len() as NodeId {
            for b in g.node(a).neighbours() {
                let (pa, pb) = (g.node(a).cell, g.node(b).cell);
                if !line_of_sight(belief, pa, pb, Blocking::OccupiedOrUnknown) {
                    return Err(format!("edge {pa:?}-{pb:?} crosses a blocked cell"));
                }
                if !g.node(b).neighbours().any(|c| c == a) {
                    return Err(format!("edge {pa:?}-{pb:?} is one-way"));
                }
            }
        }
        Ok(())
    }

    #[test]
    fn a_closed_door_cuts_its_edges_and_utility_and_an_opened_one_restores_them() {
        let robot = Pos::new(5, 10);
        let open = two_rooms(true);
        let mut g = BeliefGraph::new(&open, robot, GraphParams::for_resolution(0.4));
        g.update(&open, robot);
        let before = edges(&g);
        let door = g.node_at(Pos::new(14, 10)).expect("a node before the door");
        let across = g.node_at(Pos::new(23, 10)).expect("a node behind it");
        assert!(before.contains(&(door.min(across), door.max(across))));
        assert!(
            g.node(door).utility > 0,
            "sees the far frontier through the door"
        );

        let closed = two_rooms(false);
        g.update(&closed, robot);
        edges_clear(&g, &closed).expect("no edge through the closed door");
        assert!(edges(&g).len() < before.len());
        assert_eq!(g.node(door).utility, 0, "the door hides its frontier now");
        let reach = g.reachable_from(robot);
        assert!(!reach[across as usize], "the far room is cut off");
        assert!(g.utility_cut_off(robot), "its utility is behind the door");

        // The same belief again changes nothing; the open door puts every cut edge back.
        let cut = edges(&g);
        g.update(&closed, robot);
        assert_eq!(edges(&g), cut);
        g.update(&open, robot);
        assert_eq!(edges(&g), before);
        assert!(g.reachable_from(robot)[across as usize]);
        assert!(g.cut.is_empty());
        assert!(!g.utility_cut_off(robot));
        assert!(
            g.node(door).utility > 0,
            "sees the far frontier through the door again"
        );
        // Free space lost away from the door cuts edges but leaves the utility in reach.
        let mut blob = open.clone();
        for y in 3..=6 {
            for x in 8..=11 {
                blob.set(Pos::new(x, y), Cell::Occupied);
            }
        }
        g.update(&blob, robot);
        assert!(!g.cut.is_empty(), "the blob cuts edges");
        assert!(!g.utility_cut_off(robot), "the far room is still in reach");
    }

    /// A robot of radius 3 cells driving along a wall 2 cells from it: in the grown grid its way
    /// out moves with it, cells occupied at one step free at the next. Read from the grid as
    /// sensed, that is no door opening, and the frontier points given up stay given up; read
    /// from the grown grid it was one at every step. A door that opens in the sensed grid still
    /// offers them again.
    #[test]
    fn a_grown_robots_moving_way_out_is_no_door_opening() {
        use crate::map::distance::inflate;
        let params = GraphParams::for_resolution(0.4);
        let open = two_rooms(true);
        let start = Pos::new(3, 2);
        let (mut sensed_read, mut grown_read) = (
            BeliefGraph::new(&open, start, params),
            BeliefGraph::new(&open, start, params),
        );
        let mut revived_by_grown = 0;
        for x in 3..16 {
            let robot = Pos::new(x, 2);
            let grown = inflate(&open, 3.0, &[robot]);
            assert_eq!(grown.at(robot), Cell::Free);
            sensed_read.dead.fill(true);
            grown_read.dead.fill(true);
            sensed_read.update_sensed(&grown, Some(&open), robot);
            grown_read.update(&grown, robot);
            assert!(
                sensed_read.dead.iter().all(|&d| d),
                "step to {robot:?}: given-up points offered again"
            );
            revived_by_grown += usize::from(grown_read.dead.iter().any(|&d| !d));
        }
        assert!(revived_by_grown > 5, "{revived_by_grown} steps revived");
        // The radius dropped to 0 on the same map: the grown walls that are gone are no door.
        sensed_read.dead.fill(true);
        sensed_read.update(&open, Pos::new(15, 2));
        assert!(sensed_read.dead.iter().all(|&d| d), "radius 0: revived");

        // The door shuts and opens again in the sensed grid.
        let robot = Pos::new(5, 10);
        let closed = two_rooms(false);
        sensed_read.update_sensed(&inflate(&closed, 3.0, &[robot]), Some(&closed), robot);
        sensed_read.dead.fill(true);
        sensed_read.update_sensed(&inflate(&open, 3.0, &[robot]), Some(&open), robot);
        let door = open.index(Pos::new(19, 10));
        assert!(
            !sensed_read.dead[door],
            "the opened door's points are offered again"
        );
        // So they are when the radius comes with the door opening (the last grid had none).
        let mut g = BeliefGraph::new(&closed, robot, params);
        g.update(&closed, robot);
        g.dead.fill(true);
        g.update_sensed(&inflate(&open, 3.0, &[robot]), Some(&open), robot);
        assert!(
            !g.dead[door],
            "radius from now on: the door's points not offered again"
        );
    }

    /// On random worlds, blobs of known free cells that turn occupied or unknown and back never
    /// leave an edge through a blocked cell, and a belief that only grows cuts nothing.
    #[test]
    fn edges_stay_clear_while_free_space_comes_and_goes() {
        use crate::sim::worlds::{WorldSpec, generate};
        use crate::sim::{LayoutKind, Lidar};
        use rand::{Rng, SeedableRng};
        for (k, kind) in LayoutKind::ALL.into_iter().enumerate() {
            let world = generate(&WorldSpec::new(kind, 70 + k as u64).with_size(120, 90)).unwrap();
            let mut belief = world.grid.like(Cell::Unknown);
            let mut g = BeliefGraph::new(&belief, world.start, GraphParams::for_resolution(0.4));
            let mut rng = rand::rngs::StdRng::seed_from_u64(k as u64);
            let free: Vec<Pos> = world
                .grid
                .positions()
                .filter(|&p| world.grid.is_free(p))
                .collect();
            let mut robot = world.start;
            for i in 0..30 {
                Lidar::default().scan(&world.grid, &mut belief, robot);
                g.update(&belief, robot);
                assert!(
                    g.cut.is_empty(),
                    "{kind} scan {i}: a growing belief cut edges"
                );
                edges_clear(&g, &belief).unwrap_or_else(|e| panic!("{kind} scan {i}: {e}"));
                robot = free[(i * 7919 + 13) % free.len()];
                if belief.at(robot) != Cell::Free {
                    robot = world.start;
                }
            }
            let grown = belief.clone();
            let mut lost = belief.clone();
            for round in 0..8 {
                for _ in 0..6 {
                    let c = free[rng.gen_range(0..free.len())];
                    let v = if rng.gen_bool(0.5) {
                        Cell::Occupied
                    } else {
                        Cell::Unknown
                    };
                    for dy in -2..=2 {
                        for dx in -2..=2 {
                            let p = Pos::new(c.x + dx, c.y + dy);
                            if lost.get(p) == Some(Cell::Free) && p != world.start {
                                lost.set(p, v);
                            }
                        }
                    }
                }
                g.update(&lost, world.start);
                edges_clear(&g, &lost).unwrap_or_else(|e| panic!("{kind} round {round}: {e}"));
                if round % 3 == 2 {
                    lost = grown.clone();
                }
            }
            g.update(&grown, world.start);
            edges_clear(&g, &grown).expect("restored");
            assert!(g.cut.is_empty(), "{kind}: every cut edge is back");
        }
    }
}
