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

    /// Ray offsets `(cos a, sin a) * range` in ray order. Angles start at 0 and accumulate by
    /// `angle_step` while < 2π (the reference's float accumulation, giving 720 rays at 0.5°).
    pub fn rays(&self) -> Vec<[f64; 2]> {
        let mut out = Vec::with_capacity(720);
        let mut a = 0.0f64;
        while a < 2.0 * std::f64::consts::PI {
            out.push([a.cos() * self.range_cells, a.sin() * self.range_cells]);
            a += self.angle_step;
        }
        out
    }

    /// Ray endpoints (in cells) from `origin`: each coordinate of origin + offset rounded (ties to
    /// even, as NumPy does).
    pub fn endpoints(&self, origin: Pos) -> Vec<Pos> {
        endpoints_of(&self.rays(), origin).collect()
    }

    /// Scans the ground truth from `origin` into `belief`; returns the positions of cells that were
    /// unknown in the belief and are now known. Known cells are only ever rewritten with the same
    /// ground-truth value.
    pub fn scan(&self, truth: &OccupancyGrid, belief: &mut OccupancyGrid, origin: Pos) -> Vec<Pos> {
        self.scan_rays(&self.rays(), truth, belief, origin)
    }

    /// [`Self::scan`] with a precomputed [`RayTable`] (same result; a grid of another width is
    /// scanned with [`Self::scan`]).
    pub fn scan_table(
        &self,
        table: &RayTable,
        truth: &OccupancyGrid,
        belief: &mut OccupancyGrid,
        origin: Pos,
    ) -> Vec<Pos> {
        let mut revealed = Vec::new();
        if table.width != truth.width() {
            return self.scan(truth, belief, origin);
        }
        if !truth.contains(origin)
            || truth.width() != belief.width()
            || truth.height() != belief.height()
        {
            return revealed;
        }
        let o = truth.index(origin) as isize;
        let tcells = truth.cells();
        let bcells = belief.cells_mut();
        for ray in &table.rays {
            let Some(&(ex, ey, _)) = ray.last() else {
                continue;
            };
            let inside = truth.contains(Pos::new(origin.x + ex, origin.y + ey));
            let last = ray.len() - 1;
            let mut walls = 0u32;
            for (n, &(dx, dy, lin)) in ray.iter().enumerate() {
                let p = Pos::new(origin.x + dx, origin.y + dy);
                if !inside && !truth.contains(p) {
                    break;
                }
                let i = (o + lin) as usize;
                let k = tcells[i];
                if k == Cell::Occupied {
                    walls += 1;
                    if walls >= self.wall_stop {
                        break;
                    }
                } else if walls > 0 {
                    break;
                }
                if n == last {
                    break;
                }
                if bcells[i] == Cell::Unknown {
                    bcells[i] = k;
                    revealed.push(p);
                }
            }
        }
        revealed
    }

    /// [`Self::scan`] with precomputed [`Self::rays`] (saves the trigonometry per scan).
    pub fn scan_rays(
        &self,
        rays: &[[f64; 2]],
        truth: &OccupancyGrid,
        belief: &mut OccupancyGrid,
        origin: Pos,
    ) -> Vec<Pos> {
        let mut revealed = Vec::new();
        let w = truth.width();
        if !truth.contains(origin)
            || truth.width() != belief.width()
            || truth.height() != belief.height()
        {
            return revealed;
        }
        let tcells = truth.cells();
        let bcells = belief.cells_mut();
        for end in endpoints_of(rays, origin) {
            // The walk stays in the bounding box of its ends: if the end is inside the map, no
            // cell of the ray needs a bounds check.
            let inside = truth.contains(end);
            let mut walls = 0u32;
            walk_line(origin, end, |p| {
                if !inside && !truth.contains(p) {
                    return false;
                }
                let i = p.y as usize * w + p.x as usize;
                let k = tcells[i];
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
                let b = &mut bcells[i];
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

/// The cell walks of all rays as offsets from the robot, precomputed for one grid width: a scan
/// then only adds offsets (the walk of spec §2 depends only on the endpoint's offset).
#[derive(Debug, Clone)]
pub struct RayTable {
    width: usize,
    /// Per ray: (dx, dy, row-major offset) of every cell of its walk, endpoint last.
    rays: Vec<Vec<(i32, i32, isize)>>,
}

impl RayTable {
    /// The table for `lidar` on grids `width` cells wide; `None` if some ray offset has a
    /// fractional part of exactly 0.5, where rounding would depend on the robot's cell.
    pub fn new(lidar: &Lidar, width: usize) -> Option<RayTable> {
        let mut rays = Vec::with_capacity(720);
        for r in lidar.rays() {
            if r.iter().any(|v| (v - v.trunc()).abs() == 0.5) {
                return None;
            }
            let end = Pos::new(r[0].round_ties_even() as i32, r[1].round_ties_even() as i32);
            let mut cells = Vec::new();
            walk_line(Pos::new(0, 0), end, |p| {
                cells.push((p.x, p.y, p.y as isize * width as isize + p.x as isize));
                true
            });
            rays.push(cells);
        }
        Some(RayTable { width, rays })
    }

    /// The grid width this table is for.
    pub fn width(&self) -> usize {
        self.width
    }
}

/// Endpoints of ray offsets from `origin`.
fn endpoints_of(rays: &[[f64; 2]], origin: Pos) -> impl Iterator<Item = Pos> + '_ {
    rays.iter().map(move |r| {
        Pos::new(
            (origin.x as f64 + r[0]).round_ties_even() as i32,
            (origin.y as f64 + r[1]).round_ties_even() as i32,
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table scan reveals exactly what the plain scan reveals, in the same order.
    #[test]
    fn table_scan_equals_plain_scan() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let lidar = Lidar::default();
        for _ in 0..40 {
            let (w, h) = (rng.gen_range(5..120usize), rng.gen_range(5..120usize));
            let cells = (0..w * h)
                .map(|_| {
                    if rng.gen_bool(0.1) {
                        Cell::Occupied
                    } else {
                        Cell::Free
                    }
                })
                .collect();
            let t = OccupancyGrid::from_cells(w, h, 0.4, [0.0, 0.0], cells).unwrap();
            let table = RayTable::new(&lidar, w).unwrap();
            let o = Pos::new(rng.gen_range(0..w as i32), rng.gen_range(0..h as i32));
            let (mut a, mut b) = (t.like(Cell::Unknown), t.like(Cell::Unknown));
            let ra = lidar.scan(&t, &mut a, o);
            let rb = lidar.scan_table(&table, &t, &mut b, o);
            assert_eq!(ra, rb);
            assert_eq!(a, b);
        }
    }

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
