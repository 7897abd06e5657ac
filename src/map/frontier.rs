//! Frontier cells (spec §3.1): free cells with 2..=7 unknown 8-neighbours, downsampled into
//! 2x2-cell voxels anchored at the world origin with integer arithmetic.

use super::{Cell, OccupancyGrid, Pos};

/// A half-open rectangle of cells `[x0, x1) x [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub x0: i32,
    pub y0: i32,
    pub x1: i32,
    pub y1: i32,
}

impl Rect {
    /// The whole grid.
    pub fn of_grid(g: &OccupancyGrid) -> Rect {
        Rect {
            x0: 0,
            y0: 0,
            x1: g.width() as i32,
            y1: g.height() as i32,
        }
    }
    /// A square of half-size `half` around `c`, clipped to the grid.
    pub fn around(g: &OccupancyGrid, c: Pos, half: i32) -> Rect {
        Rect {
            x0: (c.x - half).max(0),
            y0: (c.y - half).max(0),
            x1: (c.x + half + 1).min(g.width() as i32),
            y1: (c.y + half + 1).min(g.height() as i32),
        }
    }
    #[inline]
    pub fn contains(&self, p: Pos) -> bool {
        p.x >= self.x0 && p.x < self.x1 && p.y >= self.y0 && p.y < self.y1
    }
    pub fn width(&self) -> i32 {
        (self.x1 - self.x0).max(0)
    }
    pub fn height(&self) -> i32 {
        (self.y1 - self.y0).max(0)
    }
}

/// Minimum and maximum unknown 8-neighbours of a frontier cell.
pub const FRONTIER_MIN_UNKNOWN: u32 = 2;
pub const FRONTIER_MAX_UNKNOWN: u32 = 7;

/// Whether `p` (inside `win`) is a frontier cell of the window: free, with 2..=7 unknown
/// 8-neighbours; neighbours outside the window count as not unknown (zero padding).
#[inline]
pub fn is_frontier_in(grid: &OccupancyGrid, win: &Rect, p: Pos) -> bool {
    if grid.at(p) != Cell::Free {
        return false;
    }
    let mut n = 0;
    for dy in -1..=1 {
        for dx in -1..=1 {
            if dx == 0 && dy == 0 {
                continue;
            }
            let q = Pos::new(p.x + dx, p.y + dy);
            if win.contains(q) && grid.at(q) == Cell::Unknown {
                n += 1;
            }
        }
    }
    (FRONTIER_MIN_UNKNOWN..=FRONTIER_MAX_UNKNOWN).contains(&n)
}

/// All frontier cells of a window, in row-major order.
pub fn frontier_cells(grid: &OccupancyGrid, win: Rect) -> Vec<Pos> {
    let mut out = Vec::new();
    let w = grid.width();
    let cells = grid.cells();
    for y in win.y0..win.y1 {
        let row = y as usize * w;
        for x in win.x0..win.x1 {
            // Fast reject: only free cells next to something unknown can qualify.
            if cells[row + x as usize] != Cell::Free {
                continue;
            }
            let p = Pos::new(x, y);
            if is_frontier_in(grid, &win, p) {
                out.push(p);
            }
        }
    }
    out
}

/// Voxel index of a cell offset: truncation toward zero of `k / 2` (spec §3.1, integer version).
#[inline]
fn bucket(k: i32) -> i32 {
    k / 2
}

/// Downsamples frontier cells into 0.8 m (2-cell) voxels anchored at `anchor` (the world origin
/// cell): each voxel keeps the cell closest to its corner `2 * bucket`; ties keep the first seen.
/// Output order: voxels in order of first appearance in the input.
pub fn downsample(cells: &[Pos], anchor: Pos) -> Vec<Pos> {
    use std::collections::HashMap;
    let mut best: HashMap<(i32, i32), usize> = HashMap::with_capacity(cells.len());
    let mut out: Vec<(Pos, i64)> = Vec::with_capacity(cells.len() / 2 + 1);
    for &c in cells {
        let k = c - anchor;
        let b = (bucket(k.x), bucket(k.y));
        let corner = Pos::new(2 * b.0, 2 * b.1);
        let d = k.dist2(corner);
        match best.get(&b) {
            Some(&i) => {
                if d < out[i].1 {
                    out[i] = (c, d);
                }
            }
            None => {
                best.insert(b, out.len());
                out.push((c, d));
            }
        }
    }
    out.into_iter().map(|(c, _)| c).collect()
}

/// Downsampled frontier points of a window.
pub fn frontiers(grid: &OccupancyGrid, win: Rect, anchor: Pos) -> Vec<Pos> {
    downsample(&frontier_cells(grid, win), anchor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frontier_rule_counts_unknown_neighbours() {
        // Free left half, unknown right half: the boundary column is the frontier.
        let mut g = OccupancyGrid::filled(6, 6, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        for y in 0..6 {
            for x in 0..3 {
                g.set(Pos::new(x, y), Cell::Free);
            }
        }
        let f = frontier_cells(&g, Rect::of_grid(&g));
        assert_eq!(f.len(), 6);
        assert!(f.iter().all(|p| p.x == 2));
        // A free cell with a single unknown neighbour is not a frontier.
        let mut h = OccupancyGrid::filled(3, 3, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        h.set(Pos::new(0, 0), Cell::Unknown);
        assert!(!is_frontier_in(&h, &Rect::of_grid(&h), Pos::new(1, 1)));
        // Surrounded by 8 unknown: not a frontier either (isolated speck).
        let mut k = OccupancyGrid::filled(3, 3, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        k.set(Pos::new(1, 1), Cell::Free);
        assert!(!is_frontier_in(&k, &Rect::of_grid(&k), Pos::new(1, 1)));
    }

    #[test]
    fn downsampling_uses_truncating_buckets() {
        let anchor = Pos::new(10, 10);
        // Offsets -1, 0, 1 all fall in bucket 0; 2 and 3 in bucket 1.
        let cells: Vec<Pos> = (-1..=3).map(|dx| Pos::new(10 + dx, 10)).collect();
        let d = downsample(&cells, anchor);
        assert_eq!(d, vec![Pos::new(10, 10), Pos::new(12, 10)]);
    }
}
