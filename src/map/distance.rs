//! Distances to obstacles: the one-dimensional squared distance transform (Felzenszwalb and
//! Huttenlocher's lower envelope of parabolas) that the world generator's clearance map and
//! [`inflate`] share, and obstacle growth for a robot of some radius.

use super::{Cell, OccupancyGrid, Pos};

/// One-dimensional squared distance transform of the sampled function `f` (lower envelope of
/// parabolas).
pub(crate) fn dt1(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f64;
        let mut s;
        loop {
            let p = v[k];
            s = (fq - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            // z[0] is -inf, so this never steps below k = 0.
            if s <= z[k] {
                k -= 1;
            } else {
                break;
            }
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f64::INFINITY;
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

/// `grid` with known obstacles grown by `radius` cells: every cell whose centre lies within
/// `radius` of an occupied cell's centre (Euclidean, centre to centre) becomes occupied, except
/// those within `radius` of a cell in `keep` (the robot, the goal), which keep their state, so that
/// a robot against a wall can drive away from it and a goal beside one stays reachable. Cells
/// beyond the grid's edge are not obstacles. Linear in the number of cells whatever the radius
/// (a capped column pass, then [`dt1`] along each row).
pub fn inflate(grid: &OccupancyGrid, radius: f64, keep: &[Pos]) -> OccupancyGrid {
    let mut out = grid.clone();
    if radius.is_nan() || radius < 1.0 {
        // No other cell's centre is that close (NaN grows nothing either).
        return out;
    }
    let (w, h) = (grid.width(), grid.height());
    let r2 = radius * radius;
    // Column distances are capped at one past the radius: a capped value can only give a
    // squared distance beyond r2, so the test below is unchanged.
    let cap = (radius.floor() as u64 + 1).min(u32::MAX as u64) as u32;
    let cells = grid.cells();
    let occ = |i: usize| cells[i] == Cell::Occupied;
    // Downward pass: rows to the nearest occupied cell at or above, per column.
    let mut col = vec![0u32; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            col[i] = if occ(i) {
                0
            } else if y == 0 {
                cap
            } else {
                col[i - w].saturating_add(1).min(cap)
            };
        }
    }
    // Upward pass, each row finished as it is reached: the nearest occupied cell below too, then
    // the row's squared distance transform.
    let mut up = vec![cap; w];
    let (mut f, mut d) = (vec![0.0f64; w], vec![0.0f64; w]);
    let (mut v, mut z) = (vec![0usize; w], vec![0.0f64; w + 1]);
    let grown = out.cells_mut();
    for y in (0..h).rev() {
        for x in 0..w {
            let i = y * w + x;
            up[x] = if occ(i) {
                0
            } else {
                up[x].saturating_add(1).min(cap)
            };
            let c = col[i].min(up[x]) as f64;
            f[x] = c * c;
        }
        dt1(&f, &mut d, &mut v, &mut z);
        for x in 0..w {
            if d[x] <= r2 {
                grown[y * w + x] = Cell::Occupied;
            }
        }
    }
    let reach = radius.floor().min((w + h) as f64) as i64;
    for &k in keep {
        let (kx, ky) = (k.x as i64, k.y as i64);
        for y in (ky - reach).max(0)..=(ky + reach).min(h as i64 - 1) {
            for x in (kx - reach).max(0)..=(kx + reach).min(w as i64 - 1) {
                let (dx, dy) = (x - kx, y - ky);
                if ((dx * dx + dy * dy) as f64) <= r2 {
                    let i = y as usize * w + x as usize;
                    grown[i] = cells[i];
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// By definition: occupied within the radius of an occupied cell, unless within the radius of
    /// a kept cell.
    fn brute(grid: &OccupancyGrid, radius: f64, keep: &[Pos]) -> OccupancyGrid {
        let occ: Vec<Pos> = grid
            .positions()
            .filter(|&p| grid.at(p) == Cell::Occupied)
            .collect();
        let within = |p: Pos, q: Pos| (p.dist2(q) as f64) <= radius * radius;
        let mut out = grid.clone();
        for p in grid.positions() {
            if occ.iter().any(|&o| within(p, o)) && !keep.iter().any(|&k| within(p, k)) {
                out.set(p, Cell::Occupied);
            }
        }
        out
    }

    #[test]
    fn inflation_equals_its_definition() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        for (w, h, p_occ) in [
            (31, 17, 0.02),
            (8, 40, 0.1),
            (25, 25, 0.0),
            (40, 9, 0.3),
            (1, 1, 1.0),
        ] {
            for radius in [0.0, 0.5, 1.0, 1.5, 2.0, 3.7, 6.0, 100.0] {
                let cells = (0..w * h)
                    .map(|_| match rng.gen_range(0.0..1.0) {
                        u if u < p_occ => Cell::Occupied,
                        u if u < p_occ + 0.2 => Cell::Unknown,
                        _ => Cell::Free,
                    })
                    .collect();
                let g = OccupancyGrid::from_cells(w, h, 0.05, [0.0, 0.0], cells).unwrap();
                let keep = [Pos::new(
                    rng.gen_range(0..w as i32),
                    rng.gen_range(0..h as i32),
                )];
                for keep in [&keep[..], &[]] {
                    assert_eq!(
                        inflate(&g, radius, keep).cells(),
                        brute(&g, radius, keep).cells(),
                        "{w}x{h}, p {p_occ}, radius {radius}, keep {keep:?}"
                    );
                }
            }
        }
        let g = OccupancyGrid::filled(4, 3, 0.05, [0.0, 0.0], Cell::Free).unwrap();
        assert_eq!(inflate(&g, f64::NAN, &[]).cells(), g.cells());
    }
}
