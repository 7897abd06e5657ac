//! Occupancy grids: the cell store every other module reads, plus codecs (images, ROS map_server YAML,
//! ROS int8 arrays), frontier detection, line of sight and morphology.
//!
//! Conventions (DESIGN.md): cells are row-major, row = y index, col = x index; `origin` is the world
//! position (metres) of cell (0, 0)'s corner; `resolution` is metres per cell.

pub mod distance;
pub mod frontier;
pub mod image_codec;
pub mod los;
pub mod map_server;
pub mod morph;
pub mod ros;
pub mod runs;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Errors of map construction and map codecs. Each names the value or file at fault.
#[derive(Debug, Error)]
pub enum MapError {
    #[error("invalid map dimensions {width}x{height}: both must be at least 1")]
    BadDimensions { width: usize, height: usize },
    #[error("cell count {got} does not equal width x height = {width} x {height} = {}", width * height)]
    CellCount {
        got: usize,
        width: usize,
        height: usize,
    },
    #[error(
        "resolution must be a number of metres per cell in {MIN_RESOLUTION}..={MAX_RESOLUTION} (got {0})"
    )]
    BadResolution(f64),
    #[error("origin must be finite (got {0:?})")]
    BadOrigin([f64; 2]),
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot decode image {path}: {reason}")]
    Image { path: String, reason: String },
    #[error("malformed map_server YAML {path}: {reason}")]
    Yaml { path: String, reason: String },
    #[error("invalid threshold: {0}")]
    Threshold(String),
    #[error("{0}")]
    Invalid(String),
}

/// State of one cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, bytemuck::NoUninit)]
#[repr(u8)]
pub enum Cell {
    Free = 0,
    Occupied = 1,
    Unknown = 2,
}

impl Cell {
    /// The reference implementation's byte encoding: free 255, occupied 1, unknown 127.
    pub fn to_ref_byte(self) -> u8 {
        match self {
            Cell::Free => 255,
            Cell::Occupied => 1,
            Cell::Unknown => 127,
        }
    }
}

/// An integer cell position (`x` = column, `y` = row). Signed so that offsets and out-of-map
/// positions are representable.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default,
)]
pub struct Pos {
    pub x: i32,
    pub y: i32,
}

impl Pos {
    pub const fn new(x: i32, y: i32) -> Self {
        Pos { x, y }
    }
    /// Squared Euclidean distance in cells.
    pub fn dist2(self, o: Pos) -> i64 {
        let dx = (self.x - o.x) as i64;
        let dy = (self.y - o.y) as i64;
        dx * dx + dy * dy
    }
    /// Euclidean distance in cells.
    pub fn dist(self, o: Pos) -> f64 {
        (self.dist2(o) as f64).sqrt()
    }
}

impl std::ops::Add for Pos {
    type Output = Pos;
    fn add(self, o: Pos) -> Pos {
        Pos::new(self.x + o.x, self.y + o.y)
    }
}

impl std::ops::Sub for Pos {
    type Output = Pos;
    fn sub(self, o: Pos) -> Pos {
        Pos::new(self.x - o.x, self.y - o.y)
    }
}

/// A 2-D occupancy grid with metric placement.
#[derive(Debug, Clone, PartialEq)]
pub struct OccupancyGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: [f64; 2],
    cells: Vec<Cell>,
}

/// The default cell size of the reference implementation (metres).
pub const DEFAULT_RESOLUTION: f64 = 0.4;
/// The finest cell size a grid may have (1 mm): planning radii of tens of metres stay far inside
/// `i32` cell coordinates.
pub const MIN_RESOLUTION: f64 = 1e-3;
/// The coarsest cell size a grid may have (10 m per cell).
pub const MAX_RESOLUTION: f64 = 10.0;

/// Checks that `resolution` (metres per cell) is one a grid may have: finite, in
/// [`MIN_RESOLUTION`]..=[`MAX_RESOLUTION`]; otherwise [`MapError::BadResolution`].
pub fn check_resolution(resolution: f64) -> Result<(), MapError> {
    if (MIN_RESOLUTION..=MAX_RESOLUTION).contains(&resolution) {
        Ok(())
    } else {
        Err(MapError::BadResolution(resolution))
    }
}

impl OccupancyGrid {
    /// A grid filled with one state.
    pub fn filled(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        fill: Cell,
    ) -> Result<Self, MapError> {
        Self::from_cells(
            width,
            height,
            resolution,
            origin,
            vec![fill; width.saturating_mul(height)],
        )
    }

    /// A grid whose cell at column `x`, row `y` is `f(x, y)`, asked row by row (row-major).
    pub fn from_fn(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        mut f: impl FnMut(usize, usize) -> Cell,
    ) -> Result<Self, MapError> {
        let mut g = Self::filled(width, height, resolution, origin, Cell::Unknown)?;
        for (i, c) in g.cells.iter_mut().enumerate() {
            *c = f(i % width, i / width);
        }
        Ok(g)
    }

    /// A grid from row-major cells; checks dimensions, cell count, resolution and origin.
    pub fn from_cells(
        width: usize,
        height: usize,
        resolution: f64,
        origin: [f64; 2],
        cells: Vec<Cell>,
    ) -> Result<Self, MapError> {
        if width == 0
            || height == 0
            || width > i32::MAX as usize / 4
            || height > i32::MAX as usize / 4
        {
            return Err(MapError::BadDimensions { width, height });
        }
        if Some(cells.len()) != width.checked_mul(height) {
            return Err(MapError::CellCount {
                got: cells.len(),
                width,
                height,
            });
        }
        check_resolution(resolution)?;
        if !(origin[0].is_finite() && origin[1].is_finite()) {
            return Err(MapError::BadOrigin(origin));
        }
        Ok(OccupancyGrid {
            width,
            height,
            resolution,
            origin,
            cells,
        })
    }

    pub fn width(&self) -> usize {
        self.width
    }
    pub fn height(&self) -> usize {
        self.height
    }
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }
    pub fn cells(&self) -> &[Cell] {
        &self.cells
    }
    pub fn cells_mut(&mut self) -> &mut [Cell] {
        &mut self.cells
    }
    pub fn set_origin(&mut self, origin: [f64; 2]) {
        self.origin = origin;
    }

    /// Whether `p` lies inside the grid.
    #[inline]
    pub fn contains(&self, p: Pos) -> bool {
        p.x >= 0 && p.y >= 0 && (p.x as usize) < self.width && (p.y as usize) < self.height
    }

    /// Row-major index of an in-bounds position.
    #[inline]
    pub fn index(&self, p: Pos) -> usize {
        p.y as usize * self.width + p.x as usize
    }

    /// Position of a row-major index.
    #[inline]
    pub fn pos_of(&self, i: usize) -> Pos {
        Pos::new((i % self.width) as i32, (i / self.width) as i32)
    }

    /// The cell at `p`, or `None` outside the grid.
    #[inline]
    pub fn get(&self, p: Pos) -> Option<Cell> {
        if self.contains(p) {
            Some(self.cells[self.index(p)])
        } else {
            None
        }
    }

    /// The cell at `p`; panics outside the grid (internal use on checked positions only).
    #[inline]
    pub fn at(&self, p: Pos) -> Cell {
        self.cells[self.index(p)]
    }

    /// Sets the cell at `p`; positions outside the grid are ignored.
    #[inline]
    pub fn set(&mut self, p: Pos, c: Cell) {
        if self.contains(p) {
            let i = self.index(p);
            self.cells[i] = c;
        }
    }

    #[inline]
    pub fn is_free(&self, p: Pos) -> bool {
        self.get(p) == Some(Cell::Free)
    }

    /// Number of cells in a state.
    pub fn count(&self, c: Cell) -> usize {
        self.cells.iter().filter(|&&x| x == c).count()
    }

    /// World coordinates (metres) of a cell's centre.
    pub fn cell_to_world(&self, p: Pos) -> [f64; 2] {
        [
            self.origin[0] + (p.x as f64 + 0.5) * self.resolution,
            self.origin[1] + (p.y as f64 + 0.5) * self.resolution,
        ]
    }

    /// The cell containing a world point (may lie outside the grid; check with [`Self::contains`]).
    /// Returns `None` for non-finite input.
    pub fn world_to_cell(&self, w: [f64; 2]) -> Option<Pos> {
        if !(w[0].is_finite() && w[1].is_finite()) {
            return None;
        }
        let fx = ((w[0] - self.origin[0]) / self.resolution).floor();
        let fy = ((w[1] - self.origin[1]) / self.resolution).floor();
        if fx.abs() > 1e9 || fy.abs() > 1e9 {
            return None;
        }
        Some(Pos::new(fx as i32, fy as i32))
    }

    /// A grid of the same placement whose cells are all `fill`.
    pub fn like(&self, fill: Cell) -> OccupancyGrid {
        OccupancyGrid {
            width: self.width,
            height: self.height,
            resolution: self.resolution,
            origin: self.origin,
            cells: vec![fill; self.cells.len()],
        }
    }

    /// The smallest rectangle holding every cell where `self` and `other` differ (`None` if they
    /// are equal; the whole grid if their shapes differ).
    pub fn changed_rect(&self, other: &OccupancyGrid) -> Option<frontier::Rect> {
        if self.width != other.width || self.height != other.height {
            return Some(frontier::Rect::of_grid(self));
        }
        let w = self.width;
        let mut r: Option<frontier::Rect> = None;
        // Byte views, so that equal rows are skipped with a memcmp.
        let (sa, sb): (&[u8], &[u8]) = (
            bytemuck::cast_slice(&self.cells),
            bytemuck::cast_slice(&other.cells),
        );
        for (y, (a, b)) in sa.chunks(w).zip(sb.chunks(w)).enumerate() {
            if a == b {
                continue;
            }
            let first = a.iter().zip(b).position(|(p, q)| p != q).unwrap_or(0) as i32;
            let last = (w
                - 1
                - a.iter()
                    .rev()
                    .zip(b.iter().rev())
                    .position(|(p, q)| p != q)
                    .unwrap_or(0)) as i32;
            let y = y as i32;
            let e = r.get_or_insert(frontier::Rect {
                x0: first,
                y0: y,
                x1: last + 1,
                y1: y + 1,
            });
            e.x0 = e.x0.min(first);
            e.x1 = e.x1.max(last + 1);
            e.y1 = y + 1;
        }
        r
    }

    /// Iterates over all positions in row-major order.
    pub fn positions(&self) -> impl Iterator<Item = Pos> + '_ {
        (0..self.height as i32)
            .flat_map(move |y| (0..self.width as i32).map(move |x| Pos::new(x, y)))
    }
}

/// Offsets of the 8-neighbourhood.
pub const NEIGHBORS8: [Pos; 8] = [
    Pos::new(-1, -1),
    Pos::new(0, -1),
    Pos::new(1, -1),
    Pos::new(-1, 0),
    Pos::new(1, 0),
    Pos::new(-1, 1),
    Pos::new(0, 1),
    Pos::new(1, 1),
];

/// Offsets of the 4-neighbourhood.
pub const NEIGHBORS4: [Pos; 4] = [
    Pos::new(0, -1),
    Pos::new(-1, 0),
    Pos::new(1, 0),
    Pos::new(0, 1),
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_construction() {
        assert!(matches!(
            OccupancyGrid::from_cells(2, 2, 0.4, [0.0, 0.0], vec![Cell::Free; 3]),
            Err(MapError::CellCount { got: 3, .. })
        ));
        assert!(matches!(
            OccupancyGrid::filled(0, 2, 0.4, [0.0, 0.0], Cell::Free),
            Err(MapError::BadDimensions { .. })
        ));
        assert!(matches!(
            OccupancyGrid::filled(2, 2, 0.0, [0.0, 0.0], Cell::Free),
            Err(MapError::BadResolution(_))
        ));
        assert!(matches!(
            OccupancyGrid::filled(2, 2, 0.4, [f64::NAN, 0.0], Cell::Free),
            Err(MapError::BadOrigin(_))
        ));
    }

    #[test]
    fn changed_rect_bounds_every_difference() {
        let a = OccupancyGrid::filled(10, 8, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        assert_eq!(a.changed_rect(&a), None);
        let mut b = a.clone();
        b.set(Pos::new(7, 2), Cell::Free);
        b.set(Pos::new(3, 5), Cell::Occupied);
        let r = a.changed_rect(&b).unwrap();
        assert_eq!((r.x0, r.y0, r.x1, r.y1), (3, 2, 8, 6));
    }

    #[test]
    fn world_cell_round_trip() {
        let g = OccupancyGrid::filled(10, 5, 0.4, [-1.0, 2.0], Cell::Free).unwrap();
        for p in g.positions() {
            assert_eq!(g.world_to_cell(g.cell_to_world(p)), Some(p));
        }
        assert_eq!(g.world_to_cell([f64::INFINITY, 0.0]), None);
    }
}
