//! Prediction on grids of another cell size: the generator was trained on 0.4 m cells, robots
//! publish maps at 0.05-0.1 m. The belief is resampled to the model's cell size (a coarse cell is
//! occupied if any of its fine cells is, else free if at least half of them are free, else
//! unknown), predicted there, and the layouts and P(free) are mapped back cell by cell (each fine
//! cell takes the value of the coarse cell holding its centre); known fine cells are restored
//! exactly. A grid coarser than the model's cells is resampled the other way: each model cell
//! takes the value of the grid cell holding its centre. The 0.4 m copy may hold at most
//! [`MAX_RESAMPLED_CELLS`] cells; a larger one is refused ([`PredictError::Invalid`]), not
//! allocated.

use super::PredictError;
use super::post::{Prediction, ProbabilityGrid};
use crate::map::frontier::Rect;
use crate::map::{Cell, OccupancyGrid, Pos};

/// A coarse copy of a fine grid and the map between them.
#[derive(Debug, Clone)]
pub struct Resampled {
    pub coarse: OccupancyGrid,
    /// Fine cell size / coarse cell size.
    scale: f64,
}

/// The most cells a resampled copy may have (4096 x 4096, the service's default grid limit).
pub const MAX_RESAMPLED_CELLS: usize = 1 << 24;

/// The coarse index of fine index `i` along one axis, clamped to `coarse_len` cells (as
/// [`Resampled::to_coarse`] per axis).
fn axis_at(i: i64, coarse_len: usize, scale: f64) -> usize {
    let c = ((i as f64 + 0.5) * scale).floor() as i64;
    c.clamp(0, coarse_len as i64 - 1) as usize
}

/// [`axis_at`] of every fine index, so that a pass over the cells looks up two tables.
fn axis(fine_len: usize, coarse_len: usize, scale: f64) -> Vec<usize> {
    (0..fine_len as i64)
        .map(|i| axis_at(i, coarse_len, scale))
        .collect()
}

/// The slot of a cell in the (occupied, free, unknown) counts.
fn kind_index(c: Cell) -> usize {
    match c {
        Cell::Occupied => 0,
        Cell::Free => 1,
        Cell::Unknown => 2,
    }
}

impl Resampled {
    /// `fine` at cell size `resolution` (metres). `Err` when the copy would have more than
    /// [`MAX_RESAMPLED_CELLS`] cells (a grid far coarser than `resolution`).
    pub fn new(fine: &OccupancyGrid, resolution: f64) -> Result<Resampled, PredictError> {
        let scale = fine.resolution() / resolution;
        let (wf, hf) = (
            (fine.width() as f64 * scale).ceil().max(1.0),
            (fine.height() as f64 * scale).ceil().max(1.0),
        );
        let n = wf * hf;
        if n.is_nan() || n > MAX_RESAMPLED_CELLS as f64 {
            return Err(PredictError::Invalid(format!(
                "a {}x{} grid at {} m per cell would be {wf:.0}x{hf:.0} cells at the model's {resolution} m; \
                 prediction takes at most {MAX_RESAMPLED_CELLS} cells there",
                fine.width(),
                fine.height(),
                fine.resolution()
            )));
        }
        let (w, h) = (wf as usize, hf as usize);
        // Per coarse cell: (occupied, free, unknown) counts of the fine cells whose centres it holds.
        let mut counts = vec![[0u32; 3]; w * h];
        let xs = axis(fine.width(), w, scale);
        for (y, row) in fine.cells().chunks(fine.width()).enumerate() {
            let base = axis_at(y as i64, h, scale) * w;
            for (x, &c) in row.iter().enumerate() {
                counts[base + xs[x]][kind_index(c)] += 1;
            }
        }
        // A coarse cell that holds no fine centre (the copy is finer than the grid) takes the
        // fine cell under its own centre.
        let inv = 1.0 / scale;
        let under = |k: usize, n: usize| {
            (((k as f64 + 0.5) * inv).floor() as i64).clamp(0, n as i64 - 1) as i32
        };
        let cells = counts
            .iter()
            .enumerate()
            .map(|(i, &[o, f, u])| {
                if o + f + u == 0 {
                    fine.at(Pos::new(
                        under(i % w, fine.width()),
                        under(i / w, fine.height()),
                    ))
                } else if o > 0 {
                    Cell::Occupied
                } else if f > 0 && f >= u {
                    Cell::Free
                } else {
                    Cell::Unknown
                }
            })
            .collect();
        let coarse = OccupancyGrid::from_cells(w, h, resolution, fine.origin(), cells)
            .map_err(|e| PredictError::Invalid(format!("the resampled grid: {e}")))?;
        Ok(Resampled { coarse, scale })
    }

    /// The coarse cell of a fine cell.
    pub fn to_coarse(&self, p: Pos) -> Pos {
        let on = |i: i32, n: usize| axis_at(i64::from(i), n, self.scale) as i32;
        Pos::new(on(p.x, self.coarse.width()), on(p.y, self.coarse.height()))
    }

    /// A coarse prediction mapped back onto the fine belief: each unknown fine cell takes the
    /// layouts', P(free)'s and the max layout's values at the coarse cell holding its centre;
    /// known fine cells keep their value (P(free) 1 or 0). The same as combining the mapped
    /// layouts at the fine cell size (the test keeps that form), without its passes over every
    /// layout (a 4000x4000 grid at 0.05 m took 1.6 s to map back that way).
    pub fn back(&self, fine: &OccupancyGrid, p: &Prediction) -> Prediction {
        let (wf, hf) = (fine.width(), fine.height());
        let wc = self.coarse.width();
        let xs = axis(wf, wc, self.scale);
        let ys = axis(hf, self.coarse.height(), self.scale);
        let map_cells = |coarse: &OccupancyGrid| {
            let mut g = fine.clone();
            let src = coarse.cells();
            for (y, row) in g.cells_mut().chunks_mut(wf).enumerate() {
                let base = ys[y] * wc;
                for (x, c) in row.iter_mut().enumerate() {
                    if *c == Cell::Unknown {
                        *c = src[base + xs[x]];
                    }
                }
            }
            g
        };
        let layouts = p.layouts.iter().map(map_cells).collect();
        let max = map_cells(&p.max);
        let mut data = Vec::with_capacity(wf * hf);
        for (y, row) in fine.cells().chunks(wf).enumerate() {
            let base = ys[y] * wc;
            data.extend(row.iter().enumerate().map(|(x, c)| match c {
                Cell::Free => 1.0,
                Cell::Occupied => 0.0,
                Cell::Unknown => p.p_free.data[base + xs[x]],
            }));
        }
        let w = &p.window;
        let inv = 1.0 / self.scale;
        let window = Rect {
            x0: (w.x0 as f64 * inv).floor() as i32,
            y0: (w.y0 as f64 * inv).floor() as i32,
            x1: ((w.x1 as f64 * inv).ceil() as i32).min(wf as i32),
            y1: ((w.y1 as f64 * inv).ceil() as i32).min(hf as i32),
        };
        Prediction {
            layouts,
            p_free: ProbabilityGrid {
                width: wf,
                height: hf,
                resolution: fine.resolution(),
                origin: fine.origin(),
                data,
            },
            max,
            window,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::post::combine;
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Mapping back as it was first written: every layout mapped cell by cell, then combined at
    /// the fine cell size, P(free) from the coarse one.
    fn back_by_combining(r: &Resampled, fine: &OccupancyGrid, p: &Prediction) -> Prediction {
        let layouts: Vec<OccupancyGrid> = p
            .layouts
            .iter()
            .map(|l| {
                let mut g = fine.clone();
                for q in fine.positions() {
                    if fine.at(q) == Cell::Unknown {
                        g.set(q, l.at(r.to_coarse(q)));
                    }
                }
                g
            })
            .collect();
        let inv = 1.0 / r.scale;
        let w = &p.window;
        let window = Rect {
            x0: (w.x0 as f64 * inv).floor() as i32,
            y0: (w.y0 as f64 * inv).floor() as i32,
            x1: ((w.x1 as f64 * inv).ceil() as i32).min(fine.width() as i32),
            y1: ((w.y1 as f64 * inv).ceil() as i32).min(fine.height() as i32),
        };
        let mut out = combine(fine, layouts, window);
        out.p_free.data = fine
            .positions()
            .map(|q| match fine.at(q) {
                Cell::Free => 1.0,
                Cell::Occupied => 0.0,
                Cell::Unknown => p.p_free.get(r.to_coarse(q)).unwrap_or(0.5),
            })
            .collect();
        out
    }

    #[test]
    fn the_copy_follows_its_rule_and_mapping_back_equals_combining_the_mapped_layouts() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let kinds = [Cell::Free, Cell::Occupied, Cell::Unknown];
        for (w, h, res) in [
            (37, 23, 0.05),
            (64, 64, 0.1),
            (9, 30, 0.13),
            (5, 5, 0.4 / 3.0),
            (11, 7, 0.8),
        ] {
            let cells = (0..w * h).map(|_| kinds[rng.gen_range(0..3)]).collect();
            let fine = OccupancyGrid::from_cells(w, h, res, [-1.5, 2.0], cells).unwrap();
            let r = Resampled::new(&fine, 0.4).unwrap();
            // The coarse copy by its rule, cell by cell through to_coarse.
            if res < 0.4 {
                let (wc, hc) = (r.coarse.width(), r.coarse.height());
                let mut counts = vec![[0u32; 3]; wc * hc];
                for q in fine.positions() {
                    let c = r.to_coarse(q);
                    counts[c.y as usize * wc + c.x as usize][kind_index(fine.at(q))] += 1;
                }
                for (i, [o, f, u]) in counts.into_iter().enumerate() {
                    let want = if o > 0 {
                        Cell::Occupied
                    } else if f > 0 && f >= u {
                        Cell::Free
                    } else {
                        Cell::Unknown
                    };
                    assert_eq!(r.coarse.cells()[i], want, "{w}x{h} at {res}, cell {i}");
                }
            }
            let layouts: Vec<OccupancyGrid> = (0..3)
                .map(|_| {
                    let mut l = r.coarse.clone();
                    for c in l.cells_mut() {
                        if *c == Cell::Unknown && rng.gen_bool(0.8) {
                            *c = if rng.gen_bool(0.6) {
                                Cell::Free
                            } else {
                                Cell::Occupied
                            };
                        }
                    }
                    l
                })
                .collect();
            let (wc, hc) = (r.coarse.width() as i32, r.coarse.height() as i32);
            let window = Rect {
                x0: wc / 3,
                y0: hc / 4,
                x1: wc,
                y1: (hc / 2).max(1),
            };
            let coarse = combine(&r.coarse, layouts, window);
            let (a, b) = (
                r.back(&fine, &coarse),
                back_by_combining(&r, &fine, &coarse),
            );
            assert_eq!(a.layouts, b.layouts, "{w}x{h} at {res}");
            assert_eq!(a.max, b.max, "{w}x{h} at {res}");
            assert_eq!(a.p_free.data, b.p_free.data, "{w}x{h} at {res}");
            assert_eq!(a.window, b.window, "{w}x{h} at {res}");
            assert_eq!((a.p_free.width, a.p_free.height), (w, h));
        }
    }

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
        let r = Resampled::new(&fine, 0.4).unwrap();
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

    #[test]
    fn a_grid_coarser_than_the_model_is_copied_cell_under_centre() {
        // 10x6 cells at 1.0 m -> 25x15 at 0.4 m: every copy cell is the grid cell under its centre.
        let mut fine = OccupancyGrid::filled(10, 6, 1.0, [0.0, 0.0], Cell::Free).unwrap();
        for y in 0..6 {
            fine.set(Pos::new(5, y), Cell::Occupied);
        }
        for x in 7..10 {
            fine.set(Pos::new(x, 2), Cell::Unknown);
        }
        let r = Resampled::new(&fine, 0.4).unwrap();
        assert_eq!((r.coarse.width(), r.coarse.height()), (25, 15));
        for q in r.coarse.positions() {
            let under = Pos::new(
                ((q.x as f64 + 0.5) * 0.4).floor() as i32,
                ((q.y as f64 + 0.5) * 0.4).floor() as i32,
            );
            assert_eq!(r.coarse.at(q), fine.at(under), "copy cell {q:?}");
        }
        // Mapped back, each grid cell reads the copy cell holding its centre: itself.
        for p in fine.positions() {
            assert_eq!(r.coarse.at(r.to_coarse(p)), fine.at(p), "{p:?}");
        }
    }

    #[test]
    fn a_copy_beyond_the_cell_limit_is_refused_without_allocating() {
        // 4096 x 4096 cells of 10 m (the coarsest a grid may be): 102 400 x 102 400 at 0.4 m.
        let fine = OccupancyGrid::filled(4096, 4096, 10.0, [0.0, 0.0], Cell::Free).unwrap();
        match Resampled::new(&fine, 0.4) {
            Err(PredictError::Invalid(m)) => assert!(m.contains("at most"), "{m}"),
            other => panic!("expected a refusal, got {other:?}"),
        }
        // Just inside the limit is fine: 4096 x 4096 at 0.4 m from 2048 x 2048 at 0.8 m.
        let fine = OccupancyGrid::filled(2048, 2048, 0.8, [0.0, 0.0], Cell::Unknown).unwrap();
        let r = Resampled::new(&fine, 0.4).unwrap();
        assert_eq!(r.coarse.width() * r.coarse.height(), MAX_RESAMPLED_CELLS);
    }
}
