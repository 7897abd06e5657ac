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
/// `radius` of an occupied cell's centre (Euclidean, centre to centre) becomes occupied. Cells
/// beyond the grid's edge are not obstacles. Around each cell in `keep` (the robot, the goal)
/// the cells a robot there leaves by keep their state: see [`escape`]. Linear in the number of
/// cells whatever the radius (a capped column pass, then [`dt1`] along each row).
pub fn inflate(grid: &OccupancyGrid, radius: f64, keep: &[Pos]) -> OccupancyGrid {
    let mut out = grid.clone();
    if radius.is_nan() || radius < 1.0 {
        // No other cell's centre is that close (NaN grows nothing either).
        return out;
    }
    let (w, h) = (grid.width(), grid.height());
    // No two cells of the grid are farther apart.
    let radius = radius.min((w + h) as f64);
    let r2 = radius * radius;
    // Column distances are capped at one past the radius: a capped value can only give a
    // squared distance beyond r2, so the test below is unchanged.
    let cap = radius.floor() as u32 + 1;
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
    // Each kept cell's way out is found on the grid as grown (the way out of one does not
    // open a way out of another), then given back.
    let back: Vec<usize> = keep
        .iter()
        .flat_map(|&k| escape(grid, grown, radius, k))
        .collect();
    for i in back {
        grown[i] = cells[i];
    }
    out
}

/// The cells (indices) that `grown` (an [`inflate`]d copy of `grid`, `radius` <= width +
/// height) gives back for a robot at `k` nearer a wall than `radius`: `k` and those within
/// `radius` of `k`,
/// 8-connected to it, where the robot would overlap no occupied cell it does not overlap at `k`.
/// So it can drive straight away from a wall (or out of a corner), but not along one, nor through
/// a gap narrower than itself, unless it overlaps the gap's edge already (it may pivot round a
/// wall cell it touches); a goal beside a wall stays reachable the same way, from the other end.
/// A `k` outside the grid, occupied, or farther than `radius` from every wall (not grown) gives
/// nothing back.
fn escape(grid: &OccupancyGrid, grown: &[Cell], radius: f64, k: Pos) -> Vec<usize> {
    let (w, h) = (grid.width() as i64, grid.height() as i64);
    let (kx, ky) = (k.x as i64, k.y as i64);
    let cells = grid.cells();
    let at = |x: i64, y: i64| (y * w + x) as usize;
    if kx < 0
        || ky < 0
        || kx >= w
        || ky >= h
        || cells[at(kx, ky)] == Cell::Occupied
        || grown[at(kx, ky)] != Cell::Occupied
    {
        return Vec::new();
    }
    let mut back = vec![at(kx, ky)];
    let r2 = radius * radius;
    let within = |x: i64, y: i64| (((x - kx).pow(2) + (y - ky).pow(2)) as f64) <= r2;
    // The occupied cells the robot does not overlap at `k`, within twice the radius of it (no
    // farther one is within the radius of a cell within the radius of `k`), and the exact
    // squared distance transform to them on that window.
    let reach = 2 * radius.ceil() as i64;
    let (x0, y0) = ((kx - reach).max(0), (ky - reach).max(0));
    let (x1, y1) = ((kx + reach).min(w - 1), (ky + reach).min(h - 1));
    let (ww, wh) = ((x1 - x0 + 1) as usize, (y1 - y0 + 1) as usize);
    // Far beyond any squared distance in the window, and finite for `dt1`.
    let far = 4.0 * ((ww + wh) as f64).powi(2) + 1.0;
    let n = ww.max(wh);
    let (mut f, mut d) = (vec![0.0f64; n], vec![0.0f64; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0f64; n + 1]);
    let mut dist = vec![0.0f64; ww * wh];
    for x in 0..ww {
        let gx = x0 + x as i64;
        for (y, fy) in f[..wh].iter_mut().enumerate() {
            let gy = y0 + y as i64;
            let new = cells[at(gx, gy)] == Cell::Occupied && !within(gx, gy);
            *fy = if new { 0.0 } else { far };
        }
        dt1(&f[..wh], &mut d[..wh], &mut v[..wh], &mut z[..wh + 1]);
        for y in 0..wh {
            dist[y * ww + x] = d[y];
        }
    }
    for y in 0..wh {
        f[..ww].copy_from_slice(&dist[y * ww..(y + 1) * ww]);
        dt1(&f[..ww], &mut d[..ww], &mut v[..ww], &mut z[..ww + 1]);
        dist[y * ww..(y + 1) * ww].copy_from_slice(&d[..ww]);
    }
    let local = |x: i64, y: i64| (y - y0) as usize * ww + (x - x0) as usize;
    let mut seen = vec![false; ww * wh];
    seen[local(kx, ky)] = true;
    let mut queue = std::collections::VecDeque::from([(kx, ky)]);
    while let Some((ax, ay)) = queue.pop_front() {
        for (dx, dy) in [
            (-1, -1),
            (0, -1),
            (1, -1),
            (-1, 0),
            (1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
        ] {
            let (bx, by) = (ax + dx, ay + dy);
            if bx < x0 || by < y0 || bx > x1 || by > y1 || !within(bx, by) {
                continue;
            }
            let b = local(bx, by);
            // Grown cells only (a free one is free already), clear of what `k` does not touch.
            if seen[b] || grown[at(bx, by)] != Cell::Occupied || dist[b] <= r2 {
                continue;
            }
            if cells[at(bx, by)] == Cell::Occupied {
                continue;
            }
            seen[b] = true;
            back.push(at(bx, by));
            queue.push_back((bx, by));
        }
    }
    back
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The 8-neighbours of `p` in the grid.
    fn around(g: &OccupancyGrid, p: Pos) -> Vec<Pos> {
        (-1..=1)
            .flat_map(|dy| (-1..=1).map(move |dx| Pos::new(p.x + dx, p.y + dy)))
            .filter(|&q| q != p && g.contains(q))
            .collect()
    }

    /// A `w` x `h` grid at 0.05 m, each cell occupied with probability `p_occ`, else unknown
    /// with probability `p_unknown`, else free.
    fn random_grid(
        rng: &mut impl Rng,
        (w, h): (usize, usize),
        p_occ: f64,
        p_unknown: f64,
    ) -> OccupancyGrid {
        OccupancyGrid::from_fn(w, h, 0.05, [0.0, 0.0], |_, _| {
            match rng.gen_range(0.0..1.0) {
                u if u < p_occ => Cell::Occupied,
                u if u < p_occ + p_unknown => Cell::Unknown,
                _ => Cell::Free,
            }
        })
        .unwrap()
    }

    /// By definition: occupied within the radius of an occupied cell (brute force), then for
    /// each kept cell `k` that is not occupied, the cells within the radius of it, 8-connected to
    /// it through such cells, within the radius of no occupied cell that is beyond the radius of
    /// `k` (brute force too), keep their state.
    fn brute(grid: &OccupancyGrid, radius: f64, keep: &[Pos]) -> OccupancyGrid {
        let occ: Vec<Pos> = grid
            .positions()
            .filter(|&p| grid.at(p) == Cell::Occupied)
            .collect();
        let within = |p: Pos, q: Pos| (p.dist2(q) as f64) <= radius * radius;
        let mut out = grid.clone();
        for p in grid.positions() {
            if occ.iter().any(|&o| within(p, o)) {
                out.set(p, Cell::Occupied);
            }
        }
        let grown = out.clone();
        for &k in keep.iter().filter(|&&k| grid.at(k) != Cell::Occupied) {
            out.set(k, grid.at(k));
            let ok = |c: Pos| {
                within(c, k)
                    && grid.at(c) != Cell::Occupied
                    && !occ.iter().any(|&o| within(o, c) && !within(o, k))
            };
            let mut stack = vec![k];
            let mut seen = vec![k];
            while let Some(a) = stack.pop() {
                for b in around(grid, a) {
                    if !seen.contains(&b) && grown.at(b) == Cell::Occupied && ok(b) {
                        seen.push(b);
                        out.set(b, grid.at(b));
                        stack.push(b);
                    }
                }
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
            (1, 1, 0.0),
        ] {
            for radius in [0.0, 0.5, 1.0, 1.5, 2.0, 3.7, 6.0, 100.0, 5e9, 1e30] {
                let g = random_grid(&mut rng, (w, h), p_occ, 0.2);
                // A random cell and a non-occupied one beside an occupied one (when there is
                // one): a robot against a wall.
                let beside = g.positions().find(|&p| {
                    g.at(p) != Cell::Occupied
                        && around(&g, p).into_iter().any(|q| g.at(q) == Cell::Occupied)
                });
                let mut keep = vec![Pos::new(
                    rng.gen_range(0..w as i32),
                    rng.gen_range(0..h as i32),
                )];
                keep.extend(beside);
                for keep in [&keep[..], &keep[..1], &[]] {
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

    /// A robot and a goal a few cells apart, both near walls: each keeps its way out as if the
    /// other were not there (the goal's is found on the grid as grown, not through the cells the
    /// robot's gave back).
    #[test]
    fn a_robot_and_a_goal_side_by_side_keep_their_ways_out() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(12);
        let mut near_walls = 0;
        for case in 0..1500 {
            let (w, h) = (rng.gen_range(6..16), rng.gen_range(6..16));
            let p_occ = rng.gen_range(0.05..0.3);
            let g = random_grid(&mut rng, (w, h), p_occ, 0.1);
            let radius = rng.gen_range(1.0..4.5);
            let robot = Pos::new(rng.gen_range(0..w as i32), rng.gen_range(0..h as i32));
            let goal = Pos::new(
                (robot.x + rng.gen_range(-3..=3)).clamp(0, w as i32 - 1),
                (robot.y + rng.gen_range(-3..=3)).clamp(0, h as i32 - 1),
            );
            let keep = [robot, goal];
            let grown = inflate(&g, radius, &[]);
            near_walls += usize::from(keep.iter().all(|&k| grown.at(k) == Cell::Occupied));
            assert_eq!(
                inflate(&g, radius, &keep).cells(),
                brute(&g, radius, &keep).cells(),
                "case {case}: {w}x{h}, radius {radius}, keep {keep:?}"
            );
        }
        assert!(near_walls > 300, "{near_walls} cases with both near a wall");
    }

    /// A robot 1 or 2 cells from a thin wall with a slot in it, radius 6: through a slot 1 to 11
    /// cells wide (narrower than the robot) it reaches no clear cell beyond the wall unless it
    /// overlaps the slot's edge already; through one 13 wide it does, and it can always drive
    /// away from the wall.
    #[test]
    fn a_robot_against_a_wall_leaves_through_gaps_it_fits_only() {
        let (w, h, wall) = (45, 41, 20);
        let (mut pivots, mut blocked) = (0, 0);
        for slot in (1..=13).step_by(2) {
            let g = OccupancyGrid::from_fn(w, h, 0.05, [0.0, 0.0], |x, y| {
                let gap = (y as i32 - 20).abs() <= (slot - 1) / 2;
                if x == wall && !gap {
                    Cell::Occupied
                } else {
                    Cell::Free
                }
            })
            .unwrap();
            let clear = inflate(&g, 6.0, &[]);
            for (gap_x, y) in [1, 2]
                .into_iter()
                .flat_map(|d| (8..=32).map(move |y| (d, y)))
            {
                let robot = Pos::new((wall - gap_x) as i32, y);
                let out = inflate(&g, 6.0, &[robot]);
                // Flood fill from the robot through cells the planner may cross.
                let mut seen = vec![robot];
                let mut stack = vec![robot];
                while let Some(a) = stack.pop() {
                    for b in around(&out, a) {
                        if out.at(b) != Cell::Occupied && !seen.contains(&b) {
                            seen.push(b);
                            stack.push(b);
                        }
                    }
                }
                let through = seen
                    .iter()
                    .any(|p| p.x > wall as i32 && clear.at(*p) == Cell::Free);
                // It may keep overlapping a wall cell it overlaps already, such as the slot's
                // edge: then it pivots round that edge through a slot narrower than itself.
                let half = (slot - 1) / 2;
                let edges = [
                    Pos::new(wall as i32, 20 - half - 1),
                    Pos::new(wall as i32, 20 + half + 1),
                ];
                let on_edge = edges.iter().any(|&e| robot.dist2(e) <= 36);
                if slot >= 13 {
                    assert!(through, "slot {slot}, robot {robot:?}");
                } else if !on_edge {
                    assert!(!through, "slot {slot}, robot {robot:?}");
                }
                pivots += usize::from(through && slot < 13);
                blocked += usize::from(!through && slot < 13);
                let away = seen
                    .iter()
                    .any(|p| p.x < wall as i32 && clear.at(*p) == Cell::Free);
                assert!(away, "slot {slot}, robot {robot:?}: stuck");
            }
        }
        // Most robots by a narrow slot stay on their side (268 of 300 when this was written).
        assert!(
            blocked > 4 * pivots,
            "{blocked} blocked, {pivots} pivot through"
        );
    }
}
