//! Online calibration of P(free) (navigation, beyond the paper): how far this episode's layout
//! predictions have earned trust.
//!
//! Every decision predicts P(free) for the unknown cells. By the next decision the robot has
//! observed some of them: each such cell is an outcome (free or occupied) for the P(free) it was
//! given. [`Calibration`] counts outcomes per P(free) bin over the episode and returns, for each
//! unknown cell, the posterior mean of a Beta prior centred on the cell's own P(free) with
//! strength [`PRIOR_CELLS`] updated by its bin's outcomes:
//! `(free_b + s * p) / (n_b + s)`. With no outcomes yet it is the prediction itself; where the
//! predictions have been right it stays there, and where a bin's cells have turned out free (or
//! occupied) more often than its P(free) said, it moves towards what was observed. Known cells
//! keep their value. Calling [`Calibration::update`] twice on the same belief counts nothing twice.

use crate::map::{Cell, OccupancyGrid};
use crate::predict::post::ProbabilityGrid;

/// The prior's strength in cells: how many observed outcomes weigh as much as the prediction.
pub const PRIOR_CELLS: f64 = 100.0;

/// P(free) bins: `round(p * (BINS - 1))`.
const BINS: usize = 21;

/// No prediction recorded for the cell (it was known at the last update).
const NONE: u8 = u8::MAX;

/// Outcome counts per P(free) bin over one episode (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct Calibration {
    /// The bin of each cell that was unknown at the last update ([`NONE`] otherwise).
    last: Vec<u8>,
    /// Grid size at the last update (a change starts the counts again).
    dims: (usize, usize),
    free: [f64; BINS],
    seen: [f64; BINS],
}

fn bin(p: f32) -> u8 {
    (f64::from(p.clamp(0.0, 1.0)) * (BINS - 1) as f64).round() as u8
}

impl Calibration {
    /// Forget the episode.
    pub fn reset(&mut self) {
        *self = Calibration::default();
    }

    /// Outcomes counted so far (cells observed after a prediction), per bin.
    pub fn outcomes(&self) -> usize {
        self.seen.iter().sum::<f64>() as usize
    }

    /// The calibrated P(free) of a cell predicted `p`, on outcome counts `free` of `seen`.
    fn calibrated(free: &[f64; BINS], seen: &[f64; BINS], p: f32) -> f32 {
        let b = bin(p) as usize;
        let s = PRIOR_CELLS;
        ((free[b] + s * f64::from(p)) / (seen[b] + s)) as f32
    }

    /// Counts the outcomes of the cells observed since the last update, records this prediction
    /// `p` of `belief`'s unknown cells, and returns `p` calibrated (see the module docs). A `p`
    /// whose size differs from the belief's comes back unchanged and starts the counts again.
    pub fn update(&mut self, belief: &OccupancyGrid, p: &ProbabilityGrid) -> ProbabilityGrid {
        let dims = (belief.width(), belief.height());
        let cells = belief.cells();
        if (p.width, p.height) != dims || p.data.len() != cells.len() {
            self.reset();
            return p.clone();
        }
        if self.dims != dims || self.last.len() != cells.len() {
            self.reset();
            self.dims = dims;
            self.last = vec![NONE; cells.len()];
        }
        for (was, &c) in self.last.iter().zip(cells) {
            if *was != NONE && c != Cell::Unknown {
                let b = *was as usize;
                self.seen[b] += 1.0;
                if c == Cell::Free {
                    self.free[b] += 1.0;
                }
            }
        }
        let mut out = p.clone();
        let (free, seen) = (self.free, self.seen);
        for ((was, &c), v) in self.last.iter_mut().zip(cells).zip(out.data.iter_mut()) {
            if c == Cell::Unknown {
                *was = bin(*v);
                *v = Calibration::calibrated(&free, &seen, *v);
            } else {
                *was = NONE;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Pos;

    fn grid(w: usize, h: usize, cell: Cell) -> OccupancyGrid {
        OccupancyGrid::from_cells(w, h, 0.4, [0.0, 0.0], vec![cell; w * h]).unwrap()
    }

    fn probabilities(w: usize, h: usize, v: f32) -> ProbabilityGrid {
        ProbabilityGrid {
            width: w,
            height: h,
            resolution: 0.4,
            origin: [0.0, 0.0],
            data: vec![v; w * h],
        }
    }

    #[test]
    fn without_outcomes_the_prediction_stands_and_wrong_walls_lose_weight() {
        let mut cal = Calibration::default();
        let belief = grid(20, 20, Cell::Unknown);
        let p = probabilities(20, 20, 0.25);
        let first = cal.update(&belief, &p);
        assert!(first.data.iter().all(|&v| (v - 0.25).abs() < 1e-6));
        // The same belief again: nothing was observed, nothing is counted.
        let again = cal.update(&belief, &p);
        assert_eq!(cal.outcomes(), 0);
        assert!(again.data.iter().all(|&v| (v - 0.25).abs() < 1e-6));
        // The left half turns out free although it was called 75% occupied.
        let mut seen = belief.clone();
        for y in 0..20 {
            for x in 0..10 {
                seen.set(Pos::new(x, y), Cell::Free);
            }
        }
        let next = cal.update(&seen, &p);
        assert_eq!(cal.outcomes(), 200);
        let expect = ((200.0 + PRIOR_CELLS * 0.25) / (200.0 + PRIOR_CELLS)) as f32;
        assert!((next.get(Pos::new(15, 3)).unwrap() - expect).abs() < 1e-6);
        // Known cells keep their value; other bins are untouched.
        assert!((next.get(Pos::new(3, 3)).unwrap() - 0.25).abs() < 1e-6);
        let other = cal.update(&seen, &probabilities(20, 20, 0.75));
        assert!((other.get(Pos::new(15, 3)).unwrap() - 0.75).abs() < 1e-6);
    }

    #[test]
    fn predicted_free_cells_that_turn_out_occupied_lower_their_bin() {
        let mut cal = Calibration::default();
        let belief = grid(10, 10, Cell::Unknown);
        let p = probabilities(10, 10, 1.0);
        cal.update(&belief, &p);
        let mut seen = belief.clone();
        for x in 0..10 {
            seen.set(Pos::new(x, 0), Cell::Occupied);
        }
        let next = cal.update(&seen, &p);
        let expect = (PRIOR_CELLS / (10.0 + PRIOR_CELLS)) as f32;
        assert!((next.get(Pos::new(5, 5)).unwrap() - expect).abs() < 1e-6);
        // A grid of another size starts again.
        let small = cal.update(&grid(5, 5, Cell::Unknown), &probabilities(5, 5, 1.0));
        assert_eq!(cal.outcomes(), 0);
        assert!(small.data.iter().all(|&v| v == 1.0));
    }
}
