//! Generator inputs from a belief (spec §4.2), per axis: an axis shorter than the model window is
//! edge-replicate padded, centred, to the window; a longer axis is cut to a window around the robot
//! (never resized). Values are normalised `v/255·2 − 1` (free 1.0, unknown −0.0039, occupied
//! −0.992); the mask is 1 on unknown cells.

use super::PredictError;
use crate::map::{Cell, OccupancyGrid, Pos};

/// How one axis of the map maps onto the model input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Axis {
    /// Model input length.
    pub len: usize,
    /// Map index of model index 0 (negative: padding before the map).
    pub offset: i64,
    /// Map length.
    pub map_len: usize,
}

impl Axis {
    /// Plans an axis of `map_len` cells for a model window of `window`, around `robot`.
    pub fn plan(map_len: usize, window: usize, robot: i64) -> Axis {
        if map_len <= window {
            let pad = (window - map_len) as i64;
            Axis {
                len: window,
                offset: -(pad / 2),
                map_len,
            }
        } else {
            let half = (window / 2) as i64;
            let start = (robot - half).clamp(0, (map_len - window) as i64);
            Axis {
                len: window,
                offset: start,
                map_len,
            }
        }
    }

    /// The map index read for model index `i` (clamped: edge replication).
    #[inline]
    pub fn source(&self, i: usize) -> usize {
        (self.offset + i as i64).clamp(0, self.map_len as i64 - 1) as usize
    }

    /// The map range covered by real (not padded) model cells.
    pub fn covered(&self) -> (usize, usize) {
        let lo = self.offset.max(0) as usize;
        let hi = ((self.offset + self.len as i64).min(self.map_len as i64)) as usize;
        (lo, hi)
    }
}

/// Normalised pixel value of a cell.
pub fn normalise(c: Cell) -> f32 {
    c.to_ref_byte() as f32 / 255.0 * 2.0 - 1.0
}

/// The model input for one belief.
#[derive(Debug, Clone)]
pub struct ModelInput {
    pub x: Axis,
    pub y: Axis,
    pub width: usize,
    pub height: usize,
    pub belief: Vec<f32>,
    pub mask: Vec<f32>,
}

/// The largest model window accepted (cells per side). The generator was trained at 256; its
/// memory grows with the square of the window.
pub const MAX_WINDOW: usize = 1024;

impl ModelInput {
    /// Builds the input for `belief` around `robot`; `window` must be a positive multiple of 4.
    pub fn build(
        belief: &OccupancyGrid,
        robot: Pos,
        window: usize,
    ) -> Result<ModelInput, PredictError> {
        if window == 0 || !window.is_multiple_of(4) || window > MAX_WINDOW {
            return Err(PredictError::Invalid(format!(
                "model window must be a positive multiple of 4 up to {MAX_WINDOW}, got {window}"
            )));
        }
        let x = Axis::plan(belief.width(), window, robot.x as i64);
        let y = Axis::plan(belief.height(), window, robot.y as i64);
        let (w, h) = (x.len, y.len);
        let mut b = Vec::with_capacity(w * h);
        let mut m = Vec::with_capacity(w * h);
        for r in 0..h {
            let sy = y.source(r);
            for c in 0..w {
                let cell = belief.at(Pos::new(x.source(c) as i32, sy as i32));
                b.push(normalise(cell));
                m.push(if cell == Cell::Unknown { 1.0 } else { 0.0 });
            }
        }
        Ok(ModelInput {
            x,
            y,
            width: w,
            height: h,
            belief: b,
            mask: m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_pad_small_maps_and_window_large_ones() {
        let a = Axis::plan(100, 256, 40);
        assert_eq!((a.len, a.offset), (256, -78));
        assert_eq!(a.source(0), 0);
        assert_eq!(a.source(78), 0);
        assert_eq!(a.source(177), 99);
        assert_eq!(a.source(255), 99);
        assert_eq!(a.covered(), (0, 100));
        // Larger than the window: a window around the robot, clamped to the map.
        let b = Axis::plan(640, 256, 600);
        assert_eq!((b.len, b.offset), (256, 384));
        assert_eq!(b.covered(), (384, 640));
        assert_eq!(Axis::plan(640, 256, 10).offset, 0);
        assert_eq!(Axis::plan(640, 256, 300).offset, 172);
    }

    #[test]
    fn non_square_input_is_built_per_axis() {
        let mut g = OccupancyGrid::filled(300, 120, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        g.set(Pos::new(250, 60), Cell::Free);
        g.set(Pos::new(251, 60), Cell::Occupied);
        let inp = ModelInput::build(&g, Pos::new(250, 60), 256).unwrap();
        assert_eq!((inp.width, inp.height), (256, 256));
        assert_eq!(inp.x.offset, 44); // window 44..300 around x = 250
        assert_eq!(inp.y.offset, -68); // 120 rows padded by 68 above, 68 below
        let at = |c: usize, r: usize| inp.belief[r * 256 + c];
        assert_eq!(at(250 - 44, 60 + 68), 1.0);
        assert!((at(251 - 44, 60 + 68) + 0.992).abs() < 1e-3);
        assert_eq!(inp.mask[(60 + 68) * 256 + 250 - 44], 0.0);
        assert_eq!(inp.mask[0], 1.0);
        assert!(ModelInput::build(&g, Pos::new(0, 0), 30).is_err());
    }
}
