//! The node lattice: grid points every 3.6 m (9 cells at 0.4 m) anchored at the robot's start cell,
//! and the 5x5 neighbour stencil (25 slots, self included).

use crate::map::{OccupancyGrid, Pos};

/// Number of neighbour slots (5x5 stencil, self included).
pub const K_SLOTS: usize = 25;
/// Slot index of the node itself.
pub const SELF_SLOT: usize = 12;

/// Lattice offset `(di, dj)` of a slot: slot = (dj + 2) * 5 + (di + 2).
#[inline]
pub fn slot_offset(slot: usize) -> (i32, i32) {
    ((slot % 5) as i32 - 2, (slot / 5) as i32 - 2)
}

/// The slot of a lattice offset in -2..=2.
#[inline]
pub fn offset_slot(di: i32, dj: i32) -> usize {
    ((dj + 2) * 5 + (di + 2)) as usize
}

/// Lattice geometry over one grid.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lattice {
    pub anchor: Pos,
    pub spacing: i32,
    i_min: i32,
    j_min: i32,
    ni: usize,
    nj: usize,
}

impl Lattice {
    /// The lattice points of `grid` spaced `spacing` cells, aligned to `anchor`.
    pub fn new(grid: &OccupancyGrid, anchor: Pos, spacing: i32) -> Lattice {
        let spacing = spacing.max(1);
        let lo = |a: i32| (-a).div_euclid(spacing) + i32::from((-a).rem_euclid(spacing) != 0);
        let hi = |a: i32, n: usize| (n as i32 - 1 - a).div_euclid(spacing);
        let i_min = lo(anchor.x);
        let j_min = lo(anchor.y);
        let i_max = hi(anchor.x, grid.width());
        let j_max = hi(anchor.y, grid.height());
        Lattice {
            anchor,
            spacing,
            i_min,
            j_min,
            ni: (i_max - i_min + 1).max(0) as usize,
            nj: (j_max - j_min + 1).max(0) as usize,
        }
    }

    /// Number of lattice points.
    pub fn len(&self) -> usize {
        self.ni * self.nj
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Dense index of lattice coordinates, if inside.
    #[inline]
    pub fn dense(&self, i: i32, j: i32) -> Option<usize> {
        let a = i - self.i_min;
        let b = j - self.j_min;
        if a < 0 || b < 0 || a as usize >= self.ni || b as usize >= self.nj {
            None
        } else {
            Some(b as usize * self.ni + a as usize)
        }
    }

    /// Lattice coordinates of a dense index.
    #[inline]
    pub fn coords(&self, d: usize) -> (i32, i32) {
        (
            (d % self.ni) as i32 + self.i_min,
            (d / self.ni) as i32 + self.j_min,
        )
    }

    /// Cell of lattice coordinates.
    #[inline]
    pub fn cell(&self, i: i32, j: i32) -> Pos {
        Pos::new(
            self.anchor.x + i * self.spacing,
            self.anchor.y + j * self.spacing,
        )
    }

    /// Lattice coordinates of a cell that lies exactly on the lattice.
    #[inline]
    pub fn coords_of_cell(&self, p: Pos) -> Option<(i32, i32)> {
        let dx = p.x - self.anchor.x;
        let dy = p.y - self.anchor.y;
        if dx.rem_euclid(self.spacing) != 0 || dy.rem_euclid(self.spacing) != 0 {
            return None;
        }
        let (i, j) = (dx.div_euclid(self.spacing), dy.div_euclid(self.spacing));
        self.dense(i, j).map(|_| (i, j))
    }

    /// Lattice coordinates whose cells fall in the half-open rectangle `[x0, x1) x [y0, y1)`.
    pub fn range_in(
        &self,
        x0: i32,
        y0: i32,
        x1: i32,
        y1: i32,
    ) -> (std::ops::Range<i32>, std::ops::Range<i32>) {
        let s = self.spacing;
        let lo = |v: i32, a: i32| (v - a).div_euclid(s) + i32::from((v - a).rem_euclid(s) != 0);
        let hi = |v: i32, a: i32| (v - 1 - a).div_euclid(s);
        let i0 = lo(x0, self.anchor.x).max(self.i_min);
        let i1 = hi(x1, self.anchor.x).min(self.i_min + self.ni as i32 - 1);
        let j0 = lo(y0, self.anchor.y).max(self.j_min);
        let j1 = hi(y1, self.anchor.y).min(self.j_min + self.nj as i32 - 1);
        (i0..(i1 + 1).max(i0), j0..(j1 + 1).max(j0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Cell;

    #[test]
    fn lattice_covers_the_grid_from_the_anchor() {
        let g = OccupancyGrid::filled(30, 20, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        let l = Lattice::new(&g, Pos::new(4, 3), 9);
        // x: 4, 13, 22 ; y: 3, 12
        assert_eq!(l.len(), 6);
        assert_eq!(l.coords_of_cell(Pos::new(13, 12)), Some((1, 1)));
        assert_eq!(l.coords_of_cell(Pos::new(14, 12)), None);
        for d in 0..l.len() {
            let (i, j) = l.coords(d);
            assert_eq!(l.dense(i, j), Some(d));
            assert!(g.contains(l.cell(i, j)));
        }
        let (ri, rj) = l.range_in(5, 0, 23, 20);
        assert_eq!((ri, rj), (1..3, 0..2));
        for s in 0..K_SLOTS {
            let (a, b) = slot_offset(s);
            assert_eq!(offset_slot(a, b), s);
        }
        assert_eq!(slot_offset(SELF_SLOT), (0, 0));
    }
}
