//! Prediction on grids of another cell size: the generator was trained on 0.4 m cells, robots
//! publish maps at 0.05-0.1 m. The belief is resampled to the model's cell size (a coarse cell is
//! occupied if any of its fine cells is, else free if at least half of them are free, else
//! unknown), predicted there, and the layouts and P(free) are mapped back cell by cell (each fine
//! cell takes the value of the coarse cell holding its centre); known fine cells are restored
//! exactly.

use super::post::{Prediction, ProbabilityGrid, combine};
use crate::map::frontier::Rect;
use crate::map::{Cell, OccupancyGrid, Pos};

/// A coarse copy of a fine grid and the map between them.
#[derive(Debug, Clone)]
pub struct Resampled {
    pub coarse: OccupancyGrid,
    /// Fine cell size / coarse cell size.
    scale: f64,
}

fn coarse_index(p: Pos, scale: f64) -> Pos {
    Pos::new(
        ((p.x as f64 + 0.5) * scale).floor() as i32,
        ((p.y as f64 + 0.5) * scale).floor() as i32,
    )
}

impl Resampled {
    /// `fine` at cell size `resolution` (metres).
    pub fn new(fine: &OccupancyGrid, resolution: f64) -> Resampled {
        let scale = fine.resolution() / resolution;
        let w = ((fine.width() as f64 * scale).ceil() as usize).max(1);
        let h = ((fine.height() as f64 * scale).ceil() as usize).max(1);
        // Per coarse cell: (occupied, free, unknown) counts.
        let mut counts = vec![[0u32; 3]; w * h];
        for p in fine.positions() {
            let c = coarse_index(p, scale);
            let (cx, cy) = ((c.x as usize).min(w - 1), (c.y as usize).min(h - 1));
            let k = match fine.at(p) {
                Cell::Occupied => 0,
                Cell::Free => 1,
                Cell::Unknown => 2,
            };
            counts[cy * w + cx][k] += 1;
        }
        let cells = counts
            .iter()
            .map(|[o, f, u]| {
                if *o > 0 {
                    Cell::Occupied
                } else if *f > 0 && f >= u {
                    Cell::Free
                } else {
                    Cell::Unknown
                }
            })
            .collect();
        let coarse = OccupancyGrid::from_cells(w, h, resolution, fine.origin(), cells)
            .unwrap_or_else(|_| fine.clone());
        Resampled { coarse, scale }
    }

    /// The coarse cell of a fine cell.
    pub fn to_coarse(&self, p: Pos) -> Pos {
        let c = coarse_index(p, self.scale);
        Pos::new(
            c.x.clamp(0, self.coarse.width() as i32 - 1),
            c.y.clamp(0, self.coarse.height() as i32 - 1),
        )
    }

    /// A coarse prediction mapped back onto the fine belief.
    pub fn back(&self, fine: &OccupancyGrid, p: &Prediction) -> Prediction {
        let layouts: Vec<OccupancyGrid> = p
            .layouts
            .iter()
            .map(|l| {
                let mut g = fine.clone();
                for q in fine.positions() {
                    if fine.at(q) == Cell::Unknown {
                        g.set(q, l.at(self.to_coarse(q)));
                    }
                }
                g
            })
            .collect();
        let w = &p.window;
        let inv = 1.0 / self.scale;
        let window = Rect {
            x0: (w.x0 as f64 * inv).floor() as i32,
            y0: (w.y0 as f64 * inv).floor() as i32,
            x1: ((w.x1 as f64 * inv).ceil() as i32).min(fine.width() as i32),
            y1: ((w.y1 as f64 * inv).ceil() as i32).min(fine.height() as i32),
        };
        let mut out = combine(fine, layouts, window);
        // P(free) of unknown cells outside every layout's predicted area stays as combine set it.
        out.p_free = ProbabilityGrid {
            data: fine
                .positions()
                .map(|q| match fine.at(q) {
                    Cell::Free => 1.0,
                    Cell::Occupied => 0.0,
                    Cell::Unknown => p.p_free.get(self.to_coarse(q)).unwrap_or(0.5),
                })
                .collect(),
            ..out.p_free
        };
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_cells_follow_the_rule_and_map_back() {
        // 8x8 fine cells at 0.1 m -> 2x2 coarse cells at 0.4 m.
        let mut fine = OccupancyGrid::filled(8, 8, 0.1, [1.0, 2.0], Cell::Unknown).unwrap();
        for y in 0..4 {
            for x in 0..4 {
                fine.set(Pos::new(x, y), Cell::Free); // top-left all free
            }
        }
        fine.set(Pos::new(6, 1), Cell::Occupied); // top-right has one wall cell
        for y in 4..8 {
            for x in 0..2 {
                fine.set(Pos::new(x, y), Cell::Free); // bottom-left half free
            }
        }
        let r = Resampled::new(&fine, 0.4);
        assert_eq!((r.coarse.width(), r.coarse.height()), (2, 2));
        assert_eq!(r.coarse.origin(), [1.0, 2.0]);
        assert_eq!(r.coarse.at(Pos::new(0, 0)), Cell::Free);
        assert_eq!(r.coarse.at(Pos::new(1, 0)), Cell::Occupied);
        assert_eq!(r.coarse.at(Pos::new(0, 1)), Cell::Free);
        assert_eq!(r.coarse.at(Pos::new(1, 1)), Cell::Unknown);
        assert_eq!(r.to_coarse(Pos::new(7, 7)), Pos::new(1, 1));
        // A coarse "prediction": the unknown coarse cell predicted free.
        let mut layout = r.coarse.clone();
        layout.set(Pos::new(1, 1), Cell::Free);
        let coarse_pred = combine(
            &r.coarse,
            vec![layout],
            Rect {
                x0: 0,
                y0: 0,
                x1: 2,
                y1: 2,
            },
        );
        let back = r.back(&fine, &coarse_pred);
        assert_eq!(back.layouts[0].width(), 8);
        for q in fine.positions() {
            let l = back.layouts[0].at(q);
            match fine.at(q) {
                Cell::Unknown => {}
                k => assert_eq!(l, k, "known cells are restored at {q:?}"),
            }
        }
        assert_eq!(back.layouts[0].at(Pos::new(6, 6)), Cell::Free);
        assert_eq!(back.p_free.get(Pos::new(6, 6)), Some(1.0));
        assert_eq!(back.p_free.get(Pos::new(6, 1)), Some(0.0));
        assert_eq!(
            back.window,
            Rect {
                x0: 0,
                y0: 0,
                x1: 8,
                y1: 8
            }
        );
    }
}
