//! Line of sight on a grid: the 4-connected line walk of the reference sensor (spec §2) and the
//! collision rule of graph edges and frontier visibility (spec §5.3.6).
//!
//! Deviation from the reference, on purpose: the walk is made symmetric by always walking from the
//! smaller endpoint (row-major order) to the larger, and both endpoints are tested. In every use
//! (edges between nodes, node-to-frontier visibility) both endpoints are free cells, so the only
//! effect is that `los(a, b) == los(b, a)` holds exactly.

use super::{Cell, OccupancyGrid, Pos};

/// Walks the 4-connected Bresenham variant of spec §2 from `a` to `b` inclusive, calling `visit` on
/// each cell; stops early (returning `false`) when `visit` returns `false`. Exactly one coordinate
/// changes per step, so the walk has `|dx| + |dy| + 1` cells.
#[inline]
pub fn walk_line(a: Pos, b: Pos, mut visit: impl FnMut(Pos) -> bool) -> bool {
    let dx = (b.x - a.x).abs();
    let dy = (b.y - a.y).abs();
    let sx = if b.x > a.x { 1 } else { -1 };
    let sy = if b.y > a.y { 1 } else { -1 };
    let mut err = dx - dy;
    let (mut x, mut y) = (a.x, a.y);
    loop {
        if !visit(Pos::new(x, y)) {
            return false;
        }
        if x == b.x && y == b.y {
            return true;
        }
        if err > 0 {
            x += sx;
            err -= 2 * dy;
        } else {
            y += sy;
            err += 2 * dx;
        }
    }
}

/// [`walk_line`] from the smaller endpoint (row-major order) to the larger, so that the cells
/// visited are the same whichever way round `a` and `b` are given.
#[inline]
pub fn walk_between(a: Pos, b: Pos, visit: impl FnMut(Pos) -> bool) -> bool {
    if (a.y, a.x) <= (b.y, b.x) {
        walk_line(a, b, visit)
    } else {
        walk_line(b, a, visit)
    }
}

/// Which cell states block a line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blocking {
    /// Occupied and unknown cells block (collision check in the belief, spec §5.3.6).
    OccupiedOrUnknown,
    /// Only occupied cells block (optimistic planning through unknown space).
    Occupied,
}

/// Whether the straight line between `a` and `b` crosses no blocking cell (cells outside the grid
/// block). Symmetric in `a` and `b`.
#[inline]
pub fn line_of_sight(grid: &OccupancyGrid, a: Pos, b: Pos, blocking: Blocking) -> bool {
    let cells = grid.cells();
    let w = grid.width();
    walk_between(a, b, |p| {
        if !grid.contains(p) {
            return false;
        }
        let c = cells[p.y as usize * w + p.x as usize];
        match blocking {
            Blocking::OccupiedOrUnknown => c == Cell::Free,
            Blocking::Occupied => c != Cell::Occupied,
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walk_reaches_endpoint_in_manhattan_steps() {
        for (a, b) in [
            (Pos::new(0, 0), Pos::new(5, 3)),
            (Pos::new(4, -2), Pos::new(-3, 7)),
            (Pos::new(1, 1), Pos::new(1, 1)),
        ] {
            let mut n = 0;
            let mut last = a;
            assert!(walk_line(a, b, |p| {
                if n > 0 {
                    assert_eq!((p.x - last.x).abs() + (p.y - last.y).abs(), 1);
                }
                last = p;
                n += 1;
                true
            }));
            assert_eq!(last, b);
            assert_eq!(n, (b.x - a.x).abs() + (b.y - a.y).abs() + 1);
        }
    }

    #[test]
    fn wall_blocks_and_unknown_blocks_only_in_strict_mode() {
        let mut g = OccupancyGrid::filled(10, 10, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        assert!(line_of_sight(
            &g,
            Pos::new(0, 5),
            Pos::new(9, 5),
            Blocking::OccupiedOrUnknown
        ));
        g.set(Pos::new(4, 5), Cell::Unknown);
        assert!(!line_of_sight(
            &g,
            Pos::new(0, 5),
            Pos::new(9, 5),
            Blocking::OccupiedOrUnknown
        ));
        assert!(line_of_sight(
            &g,
            Pos::new(0, 5),
            Pos::new(9, 5),
            Blocking::Occupied
        ));
        g.set(Pos::new(4, 5), Cell::Occupied);
        assert!(!line_of_sight(
            &g,
            Pos::new(9, 5),
            Pos::new(0, 5),
            Blocking::Occupied
        ));
        assert!(!line_of_sight(
            &g,
            Pos::new(0, 0),
            Pos::new(10, 0),
            Blocking::Occupied
        ));
    }
}
