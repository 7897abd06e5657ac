//! The simulated 2-D LiDAR of spec §2: 720 rays at 0.5°, 16 m range, 4-connected ray walk,
//! up to 9 wall cells revealed per ray, ray endpoint never written.

use crate::map::los::walk_line;
use crate::map::{Cell, OccupancyGrid, Pos};

/// Sensor parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lidar {
    /// Range in cells (16 m / 0.4 m = 40).
    pub range_cells: f64,
    /// Angular step in radians (π/360 = 0.5°).
    pub angle_step: f64,
    /// A ray stops at this many occupied cells, without writing the last one (10: 9 revealed).
    pub wall_stop: u32,
}

impl Default for Lidar {
    fn default() -> Self {
        Lidar {
            range_cells: 40.0,
            angle_step: std::f64::consts::PI / 360.0,
            wall_stop: 10,
        }
    }
}

impl Lidar {
    /// A sensor of `range_m` metres on a grid of `resolution` m/cell, 0.5° rays.
    pub fn with_range(range_m: f64, resolution: f64) -> Self {
        Lidar {
            range_cells: range_m / resolution,
            ..Lidar::default()
        }
    }

    /// Ray endpoints (in cells) from `origin`, in ray order. Angles start at 0 and accumulate by
    /// `angle_step` while < 2π (the reference's float accumulation, giving 720 rays at 0.5°).
    pub fn endpoints(&self, origin: Pos) -> Vec<Pos> {
        let mut out = Vec::with_capacity(720);
        let mut a = 0.0f64;
        while a < 2.0 * std::f64::consts::PI {
            let ex = (origin.x as f64 + a.cos() * self.range_cells).round_ties_even() as i32;
            let ey = (origin.y as f64 + a.sin() * self.range_cells).round_ties_even() as i32;
            out.push(Pos::new(ex, ey));
            a += self.angle_step;
        }
        out
    }

    /// Scans the ground truth from `origin` into `belief`; returns the positions of cells that were
    /// unknown in the belief and are now known. Known cells are only ever rewritten with the same
    /// ground-truth value.
    pub fn scan(&self, truth: &OccupancyGrid, belief: &mut OccupancyGrid, origin: Pos) -> Vec<Pos> {
        let mut revealed = Vec::new();
        let w = truth.width();
        for end in self.endpoints(origin) {
            let mut walls = 0u32;
            walk_line(origin, end, |p| {
                if !truth.contains(p) {
                    return false;
                }
                let i = p.y as usize * w + p.x as usize;
                let k = truth.cells()[i];
                if k == Cell::Occupied {
                    walls += 1;
                    if walls >= self.wall_stop {
                        return false;
                    }
                } else if walls > 0 {
                    return false;
                }
                if p == end {
                    return false;
                }
                let b = &mut belief.cells_mut()[i];
                if *b == Cell::Unknown {
                    *b = k;
                    revealed.push(p);
                }
                true
            });
        }
        revealed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn has_720_rays() {
        assert_eq!(Lidar::default().endpoints(Pos::new(0, 0)).len(), 720);
    }

    #[test]
    fn reveals_free_space_and_at_most_nine_wall_cells() {
        // Free column 0..20, then a 15-cell thick wall, then free space.
        let mut t = OccupancyGrid::filled(100, 5, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        for x in 20..35 {
            for y in 0..5 {
                t.set(Pos::new(x, y), Cell::Occupied);
            }
        }
        let mut b = t.like(Cell::Unknown);
        Lidar::default().scan(&t, &mut b, Pos::new(2, 2));
        assert_eq!(b.get(Pos::new(19, 2)), Some(Cell::Free));
        assert_eq!(b.get(Pos::new(28, 2)), Some(Cell::Occupied));
        assert_eq!(b.get(Pos::new(29, 2)), Some(Cell::Unknown));
        // Range: the endpoint (42, 2) is never written; (41, 2) would be behind the wall anyway.
        let open = OccupancyGrid::filled(100, 5, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        let mut b2 = open.like(Cell::Unknown);
        Lidar::default().scan(&open, &mut b2, Pos::new(2, 2));
        assert_eq!(b2.get(Pos::new(41, 2)), Some(Cell::Free));
        assert_eq!(b2.get(Pos::new(42, 2)), Some(Cell::Unknown));
    }

    #[test]
    fn thin_wall_hides_free_space_behind_it() {
        let mut t = OccupancyGrid::filled(60, 3, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        for y in 0..3 {
            t.set(Pos::new(10, y), Cell::Occupied);
        }
        let mut b = t.like(Cell::Unknown);
        Lidar::default().scan(&t, &mut b, Pos::new(1, 1));
        assert_eq!(b.get(Pos::new(10, 1)), Some(Cell::Occupied));
        assert_eq!(b.get(Pos::new(11, 1)), Some(Cell::Unknown));
    }
}
