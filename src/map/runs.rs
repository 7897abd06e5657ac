//! Connected components of free cells inside a window, by runs: each row's maximal runs of free
//! cells are joined with the runs of the row above that touch them (8-connectivity: overlapping
//! or diagonally adjacent), with a union-find. Far cheaper than a cell-by-cell flood fill, and
//! answers "is this cell in that component" for any cell of the window.

use super::frontier::Rect;
use super::morph::Connectivity;
use super::{Cell, OccupancyGrid, Pos};

/// Free-cell runs of a window and their component labels.
#[derive(Debug, Clone, Default)]
pub struct FreeRuns {
    win: Rect,
    /// 1 for 8-connectivity (diagonal contact joins runs), 0 for 4-connectivity.
    reach: i32,
    /// Index of the first run of each window row (one extra entry at the end).
    row_start: Vec<u32>,
    /// Runs as half-open column ranges.
    runs: Vec<(i32, i32)>,
    /// Component root of each run.
    label: Vec<u32>,
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let g = parent[parent[a as usize] as usize];
        parent[a as usize] = g;
        a = g;
    }
    a
}

impl FreeRuns {
    /// Labels the free cells of `win` (clipped to the grid) by connected component.
    pub fn build(grid: &OccupancyGrid, win: Rect, conn: Connectivity) -> FreeRuns {
        let mut out = FreeRuns::default();
        out.rebuild(grid, win, conn);
        out
    }

    /// [`Self::build`] reusing this value's buffers.
    pub fn rebuild(&mut self, grid: &OccupancyGrid, win: Rect, conn: Connectivity) {
        self.reach = match conn {
            Connectivity::Four => 0,
            Connectivity::Eight => 1,
        };
        let win = Rect {
            x0: win.x0.max(0),
            y0: win.y0.max(0),
            x1: win.x1.min(grid.width() as i32),
            y1: win.y1.min(grid.height() as i32),
        };
        self.win = win;
        self.row_start.clear();
        self.runs.clear();
        self.label.clear();
        let w = grid.width();
        let cells = grid.cells();
        for y in win.y0..win.y1 {
            self.row_start.push(self.runs.len() as u32);
            let row = &cells[y as usize * w..(y as usize + 1) * w];
            let mut x = win.x0;
            while x < win.x1 {
                if row[x as usize] != Cell::Free {
                    x += 1;
                    continue;
                }
                let s = x;
                while x < win.x1 && row[x as usize] == Cell::Free {
                    x += 1;
                }
                self.runs.push((s, x));
            }
        }
        self.row_start.push(self.runs.len() as u32);
        let mut parent: Vec<u32> = (0..self.runs.len() as u32).collect();
        for r in 1..self.row_start.len().saturating_sub(1) {
            let (a0, a1) = (self.row_start[r - 1] as usize, self.row_start[r] as usize);
            let (b0, b1) = (self.row_start[r] as usize, self.row_start[r + 1] as usize);
            let (mut i, mut j) = (a0, b0);
            while i < a1 && j < b1 {
                let (p, q) = (self.runs[i], self.runs[j]);
                // Touching: the ranges overlap (4-connectivity) or do once widened by one cell
                // (8-connectivity).
                if p.0 < q.1 + self.reach && q.0 < p.1 + self.reach {
                    let (ri, rj) = (find(&mut parent, i as u32), find(&mut parent, j as u32));
                    if ri != rj {
                        parent[ri.max(rj) as usize] = ri.min(rj);
                    }
                }
                if p.1 < q.1 {
                    i += 1;
                } else {
                    j += 1;
                }
            }
        }
        self.label = (0..self.runs.len() as u32)
            .map(|i| find(&mut parent, i))
            .collect();
    }

    /// The component label of a free cell of the window (`None` for other cells).
    pub fn label_at(&self, p: Pos) -> Option<u32> {
        if !self.win.contains(p) {
            return None;
        }
        let r = (p.y - self.win.y0) as usize;
        let (lo, hi) = (self.row_start[r] as usize, self.row_start[r + 1] as usize);
        let row = &self.runs[lo..hi];
        let k = row.partition_point(|&(_, e)| e <= p.x);
        (k < row.len() && row[k].0 <= p.x).then(|| self.label[lo + k])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::NEIGHBORS8;

    /// Same components as a plain BFS (8- and 4-connected), on random grids and windows.
    #[test]
    fn runs_label_like_bfs() {
        for conn in [Connectivity::Eight, Connectivity::Four] {
            runs_label_like_bfs_with(conn);
        }
    }

    fn runs_label_like_bfs_with(conn: Connectivity) {
        let nbrs: &[Pos] = match conn {
            Connectivity::Eight => &NEIGHBORS8,
            Connectivity::Four => &crate::map::NEIGHBORS4,
        };
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for _ in 0..300 {
            let (w, h) = (rng.gen_range(1..40usize), rng.gen_range(1..40usize));
            let cells = (0..w * h)
                .map(|_| match rng.gen_range(0..5) {
                    0 => Cell::Occupied,
                    1 => Cell::Unknown,
                    _ => Cell::Free,
                })
                .collect();
            let g = OccupancyGrid::from_cells(w, h, 0.4, [0.0, 0.0], cells).unwrap();
            let c = Pos::new(rng.gen_range(0..w as i32), rng.gen_range(0..h as i32));
            let win = Rect::around(&g, c, rng.gen_range(0..30));
            let runs = FreeRuns::build(&g, win, conn);
            for seed in g
                .positions()
                .filter(|&p| win.contains(p) && g.at(p) == Cell::Free)
            {
                let mut seen = vec![false; w * h];
                let mut q = vec![seed];
                seen[g.index(seed)] = true;
                while let Some(p) = q.pop() {
                    for &d in nbrs {
                        let n = p + d;
                        if win.contains(n) && g.at(n) == Cell::Free && !seen[g.index(n)] {
                            seen[g.index(n)] = true;
                            q.push(n);
                        }
                    }
                }
                let l = runs.label_at(seed);
                assert!(l.is_some());
                for p in g.positions() {
                    assert_eq!(
                        seen[g.index(p)],
                        runs.label_at(p) == l && l.is_some(),
                        "{p:?}"
                    );
                }
            }
        }
    }
}
