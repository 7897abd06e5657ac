//! Tunnel networks (mines, caves, utility tunnels): junctions scattered with a minimum spacing, joined
//! along a random spanning tree of their Gabriel graph plus a few extra links (loops), each link a
//! steered random walk drawn with a disc brush whose width (10–16 cells, 4–6.4 m) drifts along the way. Some
//! junctions and dead ends get small chambers, and short dead-end spurs branch off.

use super::common::{
    P2, Raster, Shape, WorldRng, add, chance, dot, len, normalize, perp, pick, rf, ri, scale, sub,
    unit_vec,
};

/// Smallest brush radius: corridors at least 10 cells (4 m) wide, so that the 3.6 m planning
/// lattice always has nodes inside a corridor.
const R_MIN: f64 = 5.0;
/// Largest brush radius: corridors at most 16–17 cells wide.
const R_MAX: f64 = 8.0;
/// Corridor centres keep this far from the map's edge (cells).
const MARGIN: f64 = 10.0;
/// Extra links (loops) join junctions at least this many links apart.
const LOOP_HOPS: usize = 3;

/// How one link is drawn.
#[derive(Clone, Copy)]
struct Brush {
    /// Starting radius.
    r: f64,
    /// Lateral noise of the random walk (0 = straight).
    wiggle: f64,
    /// Pull toward the target per step.
    gain: f64,
}

/// Draws a tunnel network on a `w` x `h` grid (`true` = free).
pub(super) fn generate(w: i32, h: i32, rng: &mut WorldRng) -> Raster {
    let mut c = Raster::new(w, h, false);
    let (fw, fh) = (w as f64, h as f64);
    let (iw, ih) = ((fw - 2.0 * MARGIN).max(1.0), (fh - 2.0 * MARGIN).max(1.0));

    // Per-map style.
    let mut spacing = rf(rng, 45.0, 65.0);
    let sparsity = rf(rng, 1.2, 1.8);
    let base_r = rf(rng, 5.5, 7.0);
    let curviness = rf(rng, 0.15, 0.7);
    let p_loop = rf(rng, 0.3, 0.6);
    let p_spur = rf(rng, 0.05, 0.25);
    let p_chamber = rf(rng, 0.15, 0.5);

    // Junctions: dart throwing with a minimum spacing (relaxed on tiny maps).
    let target = ((iw * ih / (spacing * spacing * sparsity)) as usize).max(3);
    let mut nodes: Vec<P2> = Vec::new();
    for _ in 0..4 {
        let mut tries = 0;
        while nodes.len() < target && tries < 40 * target {
            tries += 1;
            let p = [MARGIN + rf(rng, 0.0, iw), MARGIN + rf(rng, 0.0, ih)];
            let s2 = spacing * spacing;
            if nodes.iter().all(|&q| dot(sub(p, q), sub(p, q)) >= s2) {
                nodes.push(p);
            }
        }
        if nodes.len() >= 3 {
            break;
        }
        spacing *= 0.7;
    }
    if nodes.len() < 2 {
        nodes = vec![[MARGIN, MARGIN], [fw - MARGIN, fh - MARGIN]];
    }
    let n = nodes.len();

    // Candidate links: Gabriel edges among each node's nearest neighbours (planar, so links rarely
    // cross).
    let mut cand: Vec<(usize, usize)> = Vec::new();
    for i in 0..n {
        let mut near: Vec<(f64, usize)> = (0..n)
            .filter(|&j| j != i)
            .map(|j| (dist2(nodes[i], nodes[j]), j))
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for &(_, j) in near.iter().take(6) {
            let (a, b) = (i.min(j), i.max(j));
            let m = scale(add(nodes[a], nodes[b]), 0.5);
            let r2 = dist2(nodes[a], nodes[b]) / 4.0;
            if (0..n).all(|k| k == a || k == b || dist2(nodes[k], m) >= r2) {
                cand.push((a, b));
            }
        }
    }
    cand.sort_unstable();
    cand.dedup();

    // Random spanning tree (Kruskal on jittered lengths), plus extra links that close loops.
    let mut order: Vec<(f64, usize)> = cand
        .iter()
        .enumerate()
        .map(|(k, &(a, b))| (dist2(nodes[a], nodes[b]).sqrt() * rf(rng, 0.6, 1.4), k))
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut parent: Vec<usize> = (0..n).collect();
    let mut links = Vec::new();
    let mut rest = Vec::new();
    for &(_, k) in &order {
        let (a, b) = cand[k];
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
            links.push((a, b));
        } else {
            rest.push((a, b));
        }
    }
    // Loops only between junctions at least LOOP_HOPS links apart (no little triangles).
    let mut adj = vec![Vec::new(); n];
    for &(a, b) in &links {
        adj[a].push(b);
        adj[b].push(a);
    }
    for (a, b) in rest {
        if chance(rng, p_loop) && hops(&adj, a, b) >= LOOP_HOPS {
            links.push((a, b));
            adj[a].push(b);
            adj[b].push(a);
        }
    }
    if links.is_empty() && n >= 2 {
        links.push((0, 1));
    }
    let mut degree = vec![0usize; n];
    for &(a, b) in &links {
        degree[a] += 1;
        degree[b] += 1;
    }

    for &(a, b) in &links {
        let brush = Brush {
            r: (base_r + rf(rng, -0.5, 0.6)).clamp(R_MIN, R_MAX),
            wiggle: curviness * rf(rng, 0.3, 1.3),
            gain: rf(rng, 0.02, 0.05),
        };
        let r_end = walk(&mut c, nodes[a], nodes[b], brush, rng);
        // Round the junctions so links meet cleanly.
        c.draw(
            &Shape::Disc {
                c: nodes[b],
                r: r_end,
            },
            true,
        );
        c.draw(
            &Shape::Disc {
                c: nodes[a],
                r: brush.r,
            },
            true,
        );
    }

    // Chambers at junctions and dead ends.
    for (i, &p) in nodes.iter().enumerate() {
        let p_here = match degree[i] {
            0 => 0.0,
            1 => 0.5 * p_chamber,
            2 => 0.25 * p_chamber,
            _ => p_chamber,
        };
        if chance(rng, p_here) {
            chamber(&mut c, p, rng);
        }
    }

    // Short dead-end spurs off the junctions.
    for &p in &nodes {
        if chance(rng, p_spur) {
            let d = unit_vec(rng);
            let to = clamp_in(add(p, scale(d, rf(rng, 10.0, 36.0))), fw, fh);
            let brush = Brush {
                r: (base_r + rf(rng, -0.6, 0.2)).clamp(R_MIN, R_MAX),
                wiggle: curviness * rf(rng, 0.2, 1.2),
                gain: rf(rng, 0.03, 0.06),
            };
            walk(&mut c, p, to, brush, rng);
        }
    }
    c
}

/// Squared distance.
fn dist2(a: P2, b: P2) -> f64 {
    let d = sub(a, b);
    dot(d, d)
}

/// Number of links on the shortest path from `a` to `b` (usize::MAX when unconnected).
fn hops(adj: &[Vec<usize>], a: usize, b: usize) -> usize {
    let mut d = vec![usize::MAX; adj.len()];
    let mut q = std::collections::VecDeque::from([a]);
    d[a] = 0;
    while let Some(i) = q.pop_front() {
        if i == b {
            return d[i];
        }
        for &j in &adj[i] {
            if d[j] == usize::MAX {
                d[j] = d[i] + 1;
                q.push_back(j);
            }
        }
    }
    usize::MAX
}

/// Union-find root with path halving.
fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// `p` moved inside the corridor margin.
fn clamp_in(p: P2, w: f64, h: f64) -> P2 {
    [
        p[0].clamp(MARGIN, (w - MARGIN).max(MARGIN)),
        p[1].clamp(MARGIN, (h - MARGIN).max(MARGIN)),
    ]
}

/// Carves a steered random walk from `a` to `b`; returns the brush radius at the end. The heading
/// turns at a rate that itself drifts randomly (smooth bends) and is pulled toward the target.
fn walk(c: &mut Raster, a: P2, b: P2, brush: Brush, rng: &mut WorldRng) -> f64 {
    let (w, h) = (c.w as f64, c.h as f64);
    let mut p = a;
    let mut r = brush.r;
    let (r_lo, r_hi) = ((brush.r - 0.7).max(R_MIN), (brush.r + 0.7).min(R_MAX));
    let d0 = len(sub(b, a));
    let mut heading = normalize(sub(b, a));
    heading = normalize(add(
        heading,
        scale(perp(heading), rf(rng, -1.0, 1.0) * brush.wiggle),
    ));
    let mut omega = 0.0;
    let max_steps = (3.0 * d0) as usize + 20;
    for _ in 0..max_steps {
        let to = sub(b, p);
        let d = len(to);
        // Close enough: the last straight piece is shorter than the corridor is wide.
        if d < r + 3.0 {
            break;
        }
        let want = scale(to, 1.0 / d);
        // sin of the angle from heading to target (+ toward perp(heading)); full turn when behind.
        let cross = heading[0] * want[1] - heading[1] * want[0];
        let steer = if dot(heading, want) < 0.0 {
            if cross < 0.0 { -1.0 } else { 1.0 }
        } else {
            cross
        };
        // Pull harder near the target so the walk always arrives.
        let gain = brush.gain * if d < 15.0 { 4.0 } else { 1.0 };
        let noise = brush.wiggle * (d / 20.0).min(1.0);
        // Never stray more than ~70 degrees from the target for long: no doubling back.
        let correct = if dot(heading, want) < 0.35 {
            0.08 * steer.signum()
        } else {
            0.0
        };
        omega = 0.9 * omega + 0.08 * noise * rf(rng, -1.0, 1.0) + gain * steer + correct;
        omega = omega.clamp(-0.3, 0.3);
        heading = normalize(add(heading, scale(perp(heading), omega)));
        let q = clamp_in(add(p, heading), w, h);
        r = (r + rf(rng, -0.1, 0.1)).clamp(r_lo, r_hi);
        c.draw(&Shape::Capsule { a: p, b: q, r }, true);
        p = q;
    }
    c.draw(&Shape::Capsule { a: p, b, r }, true);
    r
}

/// Carves a small chamber around `p`: a disc, a rectangle, or a blob of overlapping discs.
fn chamber(c: &mut Raster, p: P2, rng: &mut WorldRng) {
    match pick(rng, 3) {
        0 => c.draw(
            &Shape::Disc {
                c: p,
                r: rf(rng, 8.0, 12.0),
            },
            true,
        ),
        1 => {
            let (hw, hh) = (ri(rng, 8, 12), ri(rng, 8, 12));
            let (x, y) = (p[0] as i32, p[1] as i32);
            c.fill_rect(x - hw, y - hh, x + hw, y + hh, true);
        }
        _ => {
            for _ in 0..ri(rng, 2, 4) {
                let q = add(p, scale(unit_vec(rng), rf(rng, 2.0, 7.0)));
                c.draw(
                    &Shape::Disc {
                        c: q,
                        r: rf(rng, 6.0, 9.0),
                    },
                    true,
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::common::{edt_sq, label4};
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn walks_arrive_with_corridor_widths() {
        let mut rng = WorldRng::seed_from_u64(8);
        for k in 0..40 {
            let mut c = Raster::new(120, 120, false);
            let a = [
                10.0 + rf(&mut rng, 0.0, 20.0),
                10.0 + rf(&mut rng, 0.0, 100.0),
            ];
            let b = [
                90.0 + rf(&mut rng, 0.0, 20.0),
                10.0 + rf(&mut rng, 0.0, 100.0),
            ];
            let brush = Brush {
                r: rf(&mut rng, R_MIN, R_MAX),
                wiggle: rf(&mut rng, 0.0, 1.0),
                gain: rf(&mut rng, 0.02, 0.05),
            };
            walk(&mut c, a, b, brush, &mut rng);
            c.border(1, false);
            let (labels, sizes) = label4(&c);
            assert_eq!(sizes.len(), 2, "walk {k} is one corridor");
            let (ia, ib) = (
                c.idx(a[0] as i32, a[1] as i32),
                c.idx(b[0] as i32, b[1] as i32),
            );
            assert!(
                labels[ia] == 1 && labels[ib] == 1,
                "walk {k} joins its ends"
            );
            let d = edt_sq(&c);
            let widest = d.iter().copied().fold(0.0, f64::max).sqrt();
            // Half-width at most R_MAX (+2.5 for bends, where brush discs overlap, and the distance
            // to the first wall cell).
            assert!(widest <= R_MAX + 2.5, "walk {k}: half-width {widest}");
            let length = len(sub(b, a));
            assert!(
                c.count(true) as f64 >= 4.0 * length,
                "walk {k} is at least 4 cells wide"
            );
        }
    }

    #[test]
    fn networks_are_connected_with_loops_and_dead_ends() {
        let mut with_loops = 0;
        for seed in 0..12 {
            let mut rng = WorldRng::seed_from_u64(seed);
            let mut c = generate(250, 250, &mut rng);
            c.border(1, false);
            let (_, sizes) = label4(&c);
            let total: usize = sizes.iter().sum();
            let biggest = sizes.iter().copied().max().unwrap();
            assert!(
                biggest as f64 > 0.97 * total as f64,
                "seed {seed}: one network"
            );
            let inverse = Raster {
                w: c.w,
                h: c.h,
                v: c.v.iter().map(|&f| !f).collect(),
            };
            let (_, rock) = label4(&inverse);
            if rock.len() >= 3 {
                with_loops += 1;
            }
            // Dead ends: corridor-centre cells around which a circle of radius 15 meets free space in
            // a single arc (the way back).
            let d = edt_sq(&c);
            let circle: Vec<(i32, i32)> = (0..48)
                .map(|k| {
                    let t = k as f64 * std::f64::consts::TAU / 48.0;
                    (
                        (15.0 * t.cos()).round() as i32,
                        (15.0 * t.sin()).round() as i32,
                    )
                })
                .collect();
            let tips = (0..c.h)
                .flat_map(|y| (0..c.w).map(move |x| (x, y)))
                .filter(|&(x, y)| d[c.idx(x, y)] >= 16.0)
                .filter(|&(x, y)| {
                    let free: Vec<bool> = circle
                        .iter()
                        .map(|&(dx, dy)| c.get(x + dx, y + dy))
                        .collect();
                    let arcs = (0..free.len())
                        .filter(|&k| free[k] && !free[(k + 47) % 48])
                        .count();
                    arcs == 1
                })
                .count();
            assert!(tips > 0, "seed {seed}: some corridor ends blind");
        }
        assert!(
            with_loops >= 8,
            "only {with_loops} of 12 networks have a loop"
        );
    }
}
