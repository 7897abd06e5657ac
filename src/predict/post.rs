//! Post-processing of generator outputs (spec §4.4 and §4.5): composite with the known cells,
//! threshold at −0.3, 5x5 closing then opening of the free mask, known cells restored exactly;
//! then the per-cell mean over samples (P(free)) and the max (free if any sample says free).
//!
//! Differences from the reference: P(free) is the plain fraction of samples that say free (0 for a
//! known occupied cell, where the reference's byte encoding gives 1/255); unknown cells outside the
//! model window of a large map are not predicted: they stay Unknown in every layout and get
//! P(free) = 0.5.

use super::input::ModelInput;
use crate::map::frontier::Rect;
use crate::map::morph::{Mask, close, open};
use crate::map::{Cell, OccupancyGrid, Pos};

/// Threshold on the composited output (≈ pixel value 89).
pub const FREE_THRESHOLD: f32 = -0.3;
/// Morphology kernel side.
pub const KERNEL: usize = 5;

/// A per-cell probability map with the placement of the grid it belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbabilityGrid {
    pub width: usize,
    pub height: usize,
    pub resolution: f64,
    pub origin: [f64; 2],
    /// Row-major values in [0, 1].
    pub data: Vec<f32>,
}

impl ProbabilityGrid {
    /// The value at a cell, `None` outside the grid.
    pub fn get(&self, p: Pos) -> Option<f32> {
        (p.x >= 0 && p.y >= 0 && (p.x as usize) < self.width && (p.y as usize) < self.height)
            .then(|| self.data[p.y as usize * self.width + p.x as usize])
    }

    /// Row-major values.
    pub fn values(&self) -> &[f32] {
        &self.data
    }
}

/// The result of one prediction.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// One layout per conditioning vector: Free/Occupied inside the predicted window, the belief
    /// elsewhere.
    pub layouts: Vec<OccupancyGrid>,
    /// P(free) per cell, in [0, 1].
    pub p_free: ProbabilityGrid,
    /// Free where any layout is free.
    pub max: OccupancyGrid,
    /// The map rectangle the model covered.
    pub window: Rect,
}

/// Post-processes `n` raw outputs (n, h, w) of `inp` into layouts over `belief`.
pub fn postprocess(belief: &OccupancyGrid, inp: &ModelInput, out: &[f32], n: usize) -> Prediction {
    let (x0, x1) = inp.x.covered();
    let (y0, y1) = inp.y.covered();
    let window = Rect {
        x0: x0 as i32,
        y0: y0 as i32,
        x1: x1 as i32,
        y1: y1 as i32,
    };
    let (ww, wh) = (x1 - x0, y1 - y0);
    let plane = inp.width * inp.height;
    let mut layouts = Vec::with_capacity(n);
    for k in 0..n {
        let o = &out[k * plane..(k + 1) * plane];
        // Model index of map cell (x, y).
        let mi = |x: usize, y: usize| {
            let r = (y as i64 - inp.y.offset) as usize;
            let c = (x as i64 - inp.x.offset) as usize;
            r * inp.width + c
        };
        let free = Mask::from_fn(ww, wh, |p| {
            let (x, y) = (x0 + p.x as usize, y0 + p.y as usize);
            match belief.at(Pos::new(x as i32, y as i32)) {
                Cell::Free => true,
                Cell::Occupied => false,
                Cell::Unknown => o[mi(x, y)] > FREE_THRESHOLD,
            }
        });
        let cleaned = open(&close(&free, KERNEL), KERNEL);
        let mut g = belief.clone();
        for y in y0..y1 {
            for x in x0..x1 {
                let p = Pos::new(x as i32, y as i32);
                if belief.at(p) == Cell::Unknown {
                    let f = cleaned.data[(y - y0) * ww + (x - x0)];
                    g.set(p, if f { Cell::Free } else { Cell::Occupied });
                }
            }
        }
        layouts.push(g);
    }
    combine(belief, layouts, window)
}

/// Mean and max over layouts.
pub fn combine(belief: &OccupancyGrid, layouts: Vec<OccupancyGrid>, window: Rect) -> Prediction {
    let cells = belief.cells().len();
    let mut p_free = vec![0f32; cells];
    let mut max = belief.clone();
    let n = layouts.len().max(1) as f32;
    for (i, b) in belief.cells().iter().enumerate() {
        p_free[i] = match b {
            Cell::Free => 1.0,
            Cell::Occupied => 0.0,
            Cell::Unknown => {
                let k = layouts
                    .iter()
                    .filter(|l| l.cells()[i] == Cell::Free)
                    .count();
                let u = layouts
                    .iter()
                    .filter(|l| l.cells()[i] == Cell::Unknown)
                    .count();
                if u == layouts.len() {
                    0.5
                } else {
                    k as f32 / n
                }
            }
        };
        if *b == Cell::Unknown {
            let any_free = layouts.iter().any(|l| l.cells()[i] == Cell::Free);
            let all_unknown = layouts.iter().all(|l| l.cells()[i] == Cell::Unknown);
            max.cells_mut()[i] = if all_unknown {
                Cell::Unknown
            } else if any_free {
                Cell::Free
            } else {
                Cell::Occupied
            };
        }
    }
    Prediction {
        layouts,
        p_free: ProbabilityGrid {
            width: belief.width(),
            height: belief.height(),
            resolution: belief.resolution(),
            origin: belief.origin(),
            data: p_free,
        },
        max,
        window,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn belief() -> OccupancyGrid {
        // Left half known (free with an occupied column), right half unknown.
        let mut g = OccupancyGrid::filled(40, 24, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        for y in 0..24 {
            for x in 0..20 {
                g.set(
                    Pos::new(x, y),
                    if x == 5 { Cell::Occupied } else { Cell::Free },
                );
            }
        }
        g
    }

    #[test]
    fn known_cells_are_restored_and_speckles_removed() {
        let b = belief();
        let inp = ModelInput::build(&b, Pos::new(10, 10), 64).unwrap();
        let plane = 64 * 64;
        // Sample 0 says "all free" except a one-cell occupied speck; sample 1 says all occupied.
        let mut out = vec![1.0f32; 2 * plane];
        let speck = ((10 - inp.y.offset) as usize) * 64 + (30 - inp.x.offset) as usize;
        out[speck] = -1.0;
        for v in &mut out[plane..] {
            *v = -1.0;
        }
        let p = postprocess(&b, &inp, &out, 2);
        assert_eq!(p.layouts.len(), 2);
        for l in &p.layouts {
            for (a, k) in l.cells().iter().zip(b.cells()) {
                if *k != Cell::Unknown {
                    assert_eq!(a, k, "known cells never change");
                }
                assert_ne!(*a, Cell::Unknown);
            }
        }
        // Closing removed the speck in sample 0.
        assert_eq!(p.layouts[0].at(Pos::new(30, 10)), Cell::Free);
        assert_eq!(p.layouts[1].at(Pos::new(30, 10)), Cell::Occupied);
        // P(free): 1/2 on unknown cells, exact on known ones; max = any free.
        let i = b.index(Pos::new(30, 10));
        assert_eq!(p.p_free.data[i], 0.5);
        assert_eq!(p.p_free.data[b.index(Pos::new(5, 3))], 0.0);
        assert_eq!(p.p_free.data[b.index(Pos::new(6, 3))], 1.0);
        assert!(p.p_free.values().iter().all(|v| (0.0..=1.0).contains(v)));
        assert_eq!(p.max.at(Pos::new(30, 10)), Cell::Free);
        assert_eq!(p.max.at(Pos::new(5, 3)), Cell::Occupied);
    }

    #[test]
    fn cells_outside_a_large_maps_window_stay_unknown() {
        let b = OccupancyGrid::filled(100, 20, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        let inp = ModelInput::build(&b, Pos::new(90, 10), 40).unwrap();
        let out = vec![1.0f32; 40 * 40];
        let p = postprocess(&b, &inp, &out, 1);
        assert_eq!(
            p.window,
            Rect {
                x0: 60,
                y0: 0,
                x1: 100,
                y1: 20
            }
        );
        assert_eq!(p.layouts[0].at(Pos::new(10, 10)), Cell::Unknown);
        assert_eq!(p.layouts[0].at(Pos::new(80, 10)), Cell::Free);
        assert_eq!(p.p_free.get(Pos::new(10, 10)).unwrap(), 0.5);
        assert_eq!(p.max.at(Pos::new(10, 10)), Cell::Unknown);
    }
}
