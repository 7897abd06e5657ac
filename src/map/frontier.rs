//! Frontier cells (spec §3.1): free cells with 2..=7 unknown 8-neighbours, downsampled into
//! 2x2-cell voxels anchored at the world origin with integer arithmetic.

use super::{Cell, OccupancyGrid, Pos};

/// A half-open rectangle of cells `[x0, x1) x [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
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

/// All frontier cells of a window, in row-major order (neighbours outside the window count as not
/// unknown).
pub fn frontier_cells(grid: &OccupancyGrid, win: Rect) -> Vec<Pos> {
    frontier_cells_in(grid, win, win)
}

/// Frontier cells inside `iter`, in row-major order, where neighbours outside `nbhd` count as not
/// unknown. Same result as testing [`is_frontier_in`] with `nbhd` on every cell of `iter`, computed
/// with rolling row sums of unknown cells (a few additions per cell).
pub fn frontier_cells_in(grid: &OccupancyGrid, iter: Rect, nbhd: Rect) -> Vec<Pos> {
    let g = Rect::of_grid(grid);
    let clip = |r: Rect| Rect {
        x0: r.x0.max(g.x0),
        y0: r.y0.max(g.y0),
        x1: r.x1.min(g.x1),
        y1: r.y1.min(g.y1),
    };
    let (iter, nbhd) = (clip(iter), clip(nbhd));
    let mut out = Vec::new();
    if iter.width() == 0 || iter.height() == 0 {
        return out;
    }
    let w = grid.width();
    let cells = grid.cells();
    // Buffer index i <-> x = iter.x0 - 1 + i.
    let n = iter.width() as usize + 2;
    let base = iter.x0 - 1;
    let xa = (iter.x0 - 1).max(nbhd.x0);
    let xb = (iter.x1 + 1).min(nbhd.x1);
    let fill = |y: i32, buf: &mut Vec<u8>| {
        buf.iter_mut().for_each(|v| *v = 0);
        if y < nbhd.y0 || y >= nbhd.y1 || xa >= xb {
            return;
        }
        let row = &cells[y as usize * w..(y as usize + 1) * w];
        let dst = &mut buf[(xa - base) as usize..(xb - base) as usize];
        for (d, c) in dst.iter_mut().zip(&row[xa as usize..xb as usize]) {
            *d = u8::from(*c == Cell::Unknown);
        }
    };
    let (mut up, mut mid, mut down) = (vec![0u8; n], vec![0u8; n], vec![0u8; n]);
    fill(iter.y0 - 1, &mut up);
    fill(iter.y0, &mut mid);
    let mut col = vec![0u8; n];
    for y in iter.y0..iter.y1 {
        fill(y + 1, &mut down);
        for i in 0..n {
            col[i] = up[i] + mid[i] + down[i];
        }
        let row = &cells[y as usize * w..(y as usize + 1) * w];
        for i in 1..n - 1 {
            let x = base + i as i32;
            if row[x as usize] != Cell::Free {
                continue;
            }
            // The cell itself is free, so it adds nothing to the 3x3 sum.
            let k = u32::from(col[i - 1] + col[i] + col[i + 1]);
            if (FRONTIER_MIN_UNKNOWN..=FRONTIER_MAX_UNKNOWN).contains(&k) {
                out.push(Pos::new(x, y));
            }
        }
        std::mem::swap(&mut up, &mut mid);
        std::mem::swap(&mut mid, &mut down);
    }
    out
}

/// The frontier cells of window `win` (as [`frontier_cells`] gives them), derived from `raw`, the
/// row-major frontier cells of the whole grid: inside the window's border ring they are the same;
/// the ring itself is tested again, because there neighbours outside the window do not count.
pub fn window_cells_from(grid: &OccupancyGrid, raw: &[Pos], win: Rect) -> Vec<Pos> {
    let inner = Rect {
        x0: win.x0 + 1,
        y0: win.y0 + 1,
        x1: win.x1 - 1,
        y1: win.y1 - 1,
    };
    let mut out: Vec<Pos> = raw.iter().copied().filter(|&c| inner.contains(c)).collect();
    let mut ring = |c: Pos| {
        if grid.contains(c) && is_frontier_in(grid, &win, c) {
            out.push(c);
        }
    };
    for y in win.y0..win.y1 {
        if y == win.y0 || y == win.y1 - 1 {
            (win.x0..win.x1).for_each(|x| ring(Pos::new(x, y)));
        } else {
            ring(Pos::new(win.x0, y));
            if win.x1 - 1 > win.x0 {
                ring(Pos::new(win.x1 - 1, y));
            }
        }
    }
    out.sort_by_key(|c| (c.y, c.x));
    out.dedup();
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

    /// The row-sum kernel equals the per-cell rule on random grids, windows and neighbourhoods.
    #[test]
    fn fast_kernel_matches_the_cell_rule() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200 {
            let (w, h) = (rng.gen_range(1..30), rng.gen_range(1..30));
            let cells = (0..w * h)
                .map(|_| match rng.gen_range(0..3) {
                    0 => Cell::Free,
                    1 => Cell::Occupied,
                    _ => Cell::Unknown,
                })
                .collect();
            let g = OccupancyGrid::from_cells(w, h, 0.4, [0.0, 0.0], cells).unwrap();
            let mut r = || {
                let x0 = rng.gen_range(-3..w as i32);
                let y0 = rng.gen_range(-3..h as i32);
                Rect {
                    x0,
                    y0,
                    x1: x0 + rng.gen_range(0..w as i32 + 4),
                    y1: y0 + rng.gen_range(0..h as i32 + 4),
                }
            };
            let (iter, nbhd) = (r(), r());
            let nb = Rect {
                x0: nbhd.x0.max(0),
                y0: nbhd.y0.max(0),
                x1: nbhd.x1.min(w as i32),
                y1: nbhd.y1.min(h as i32),
            };
            let slow: Vec<Pos> = g
                .positions()
                .filter(|&p| iter.contains(p) && is_frontier_in(&g, &nb, p))
                .collect();
            assert_eq!(frontier_cells_in(&g, iter, nbhd), slow);
            let whole = Rect::of_grid(&g);
            let raw = frontier_cells_in(&g, whole, whole);
            let win = Rect {
                x0: iter.x0.max(0),
                y0: iter.y0.max(0),
                x1: iter.x1.min(w as i32),
                y1: iter.y1.min(h as i32),
            };
            if win.width() > 0 && win.height() > 0 {
                assert_eq!(window_cells_from(&g, &raw, win), frontier_cells(&g, win));
            }
        }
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
