//! Indoor floor plans: a recursive binary space partition of the building footprint into rooms
//! (16–44 cells a side) and corridors (10–12 cells wide), separated by 1–2-cell walls and joined by
//! doors (9–12 cells) along a random spanning tree of the room adjacency graph, plus extra doors and
//! a few fully opened walls that make loops and merged spaces. Some rooms at the footprint's edge
//! (and a few inside) are left solid, so the building outline is not always a rectangle.

#[cfg(test)]
use super::common::Shape;
use super::common::{Raster, WorldRng, chance, pick, rf, ri};

/// Smallest room side (cells).
const MIN_SIDE: i32 = 16;
/// Largest room side (cells); larger regions are always split.
const MAX_SIDE: i32 = 44;
/// A region needs at least this long a side to get a corridor.
const CORRIDOR_MIN_SPAN: i32 = 56;
/// The longest corridor (cells).
const CORRIDOR_MAX_LEN: i32 = 200;

/// A half-open cell rectangle [x0, x1) x [y0, y1).
#[derive(Clone, Copy, Debug)]
struct Rect {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl Rect {
    fn w(&self) -> i32 {
        self.x1 - self.x0
    }
    fn h(&self) -> i32 {
        self.y1 - self.y0
    }
}

/// A leaf of the partition: a room, a corridor, or a solid block (`void`).
struct Leaf {
    r: Rect,
    corridor: bool,
    void: bool,
}

/// Two leaves separated by one wall: the wall spans [w0, w1) across and [lo, hi) along it.
struct Edge {
    a: usize,
    b: usize,
    /// The wall is vertical (the leaves are side by side in x).
    vertical: bool,
    w0: i32,
    w1: i32,
    lo: i32,
    hi: i32,
}

/// Per-map style parameters (drawn once per map, so maps differ in character).
struct Style {
    p_corridor: f64,
    corridor_budget: usize,
    p_optional_split: f64,
    p_void_edge: f64,
    p_extra_door: f64,
    p_extra_corridor_door: f64,
    p_merge: f64,
}

impl Style {
    fn random(w: i32, h: i32, rng: &mut WorldRng) -> Style {
        Style {
            p_corridor: rf(rng, 0.25, 0.7),
            corridor_budget: 1 + (w as usize * h as usize) / 25_000,
            p_optional_split: rf(rng, 0.1, 0.4),
            p_void_edge: rf(rng, 0.0, 0.3),
            p_extra_door: rf(rng, 0.03, 0.12),
            p_extra_corridor_door: rf(rng, 0.1, 0.4),
            p_merge: rf(rng, 0.0, 0.08),
        }
    }
}

/// Draws an indoor floor plan on a `w` x `h` grid (`true` = free).
pub(super) fn generate(w: i32, h: i32, rng: &mut WorldRng) -> Raster {
    let mut c = Raster::new(w, h, false);
    let style = Style::random(w, h, rng);
    let inner = Rect {
        x0: ri(rng, 2, 2 + w / 16),
        y0: ri(rng, 2, 2 + h / 16),
        x1: w - ri(rng, 2, 2 + w / 16),
        y1: h - ri(rng, 2, 2 + h / 16),
    };
    if inner.w() < MIN_SIDE || inner.h() < MIN_SIDE {
        c.fill_rect(inner.x0, inner.y0, inner.x1, inner.y1, true);
        return c;
    }
    let mut leaves = partition(inner, &style, rng);

    // Solid blocks: some rooms at the footprint's edge (irregular outline) and a few inside
    // (shafts, storage).
    for leaf in leaves.iter_mut().filter(|l| !l.corridor) {
        let r = leaf.r;
        let edge = r.x0 == inner.x0 || r.y0 == inner.y0 || r.x1 == inner.x1 || r.y1 == inner.y1;
        let p = if edge { style.p_void_edge } else { 0.03 };
        leaf.void = chance(rng, p);
    }

    let mut edges = Vec::new();
    for a in 0..leaves.len() {
        for b in a + 1..leaves.len() {
            if leaves[a].void || leaves[b].void {
                continue;
            }
            if let Some(e) = shared_wall(a, b, &leaves[a].r, &leaves[b].r) {
                edges.push(e);
            }
        }
    }

    // Keep the largest connected group of leaves; the rest become solid.
    let mut dsu = Dsu::new(leaves.len());
    for e in &edges {
        dsu.union(e.a, e.b);
    }
    let mut group_size = vec![0usize; leaves.len()];
    for (i, l) in leaves.iter().enumerate() {
        if !l.void {
            group_size[dsu.find(i)] += (l.r.w() * l.r.h()) as usize;
        }
    }
    let best = (0..leaves.len()).max_by_key(|&i| (group_size[i], std::cmp::Reverse(i)));
    let Some(best) = best else { return c };
    for (i, leaf) in leaves.iter_mut().enumerate() {
        if dsu.find(i) != best {
            leaf.void = true;
        }
    }
    edges.retain(|e| !leaves[e.a].void && !leaves[e.b].void);

    for l in leaves.iter().filter(|l| !l.void) {
        c.fill_rect(l.r.x0, l.r.y0, l.r.x1, l.r.y1, true);
    }

    // Doors: a random spanning tree that prefers corridor connections, plus extra doors (loops).
    let corridor_edge = |e: &Edge| leaves[e.a].corridor || leaves[e.b].corridor;
    let mut order: Vec<(f64, usize)> = edges
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let wgt = if corridor_edge(e) {
                rf(rng, 0.0, 0.6)
            } else {
                rf(rng, 0.3, 1.0)
            };
            (wgt, i)
        })
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut tree = Dsu::new(leaves.len());
    let (mut extras, mut skipped) = (0usize, Vec::new());
    for &(_, i) in &order {
        let e = &edges[i];
        let both_corridors = leaves[e.a].corridor && leaves[e.b].corridor;
        let in_tree = tree.union(e.a, e.b);
        let p_extra = if both_corridors {
            1.0
        } else if corridor_edge(e) {
            style.p_extra_corridor_door
        } else {
            style.p_extra_door
        };
        if !in_tree {
            if !chance(rng, p_extra) {
                skipped.push(i);
                continue;
            }
            extras += 1;
        }
        let merge = !corridor_edge(e) && e.hi - e.lo <= MAX_SIDE && chance(rng, style.p_merge);
        if both_corridors || merge {
            open_wall(&mut c, e);
        } else {
            door(&mut c, e, rng);
        }
    }
    // At least a few loops, however the dice fell.
    let min_extras = 1 + (w as usize * h as usize) / 40_000;
    while extras < min_extras && !skipped.is_empty() {
        let i = skipped.swap_remove(pick(rng, skipped.len()));
        door(&mut c, &edges[i], rng);
        extras += 1;
    }
    c
}

/// Recursively splits `inner` into leaves.
fn partition(inner: Rect, style: &Style, rng: &mut WorldRng) -> Vec<Leaf> {
    let mut out = Vec::new();
    // Breadth first, so the corridor budget goes to the top levels (spines across the building).
    let mut queue = std::collections::VecDeque::from([inner]);
    let mut corridors = 0;
    let leaf = |r: Rect| Leaf {
        r,
        corridor: false,
        void: false,
    };
    while let Some(r) = queue.pop_front() {
        let (rw, rh) = (r.w(), r.h());
        if corridors < style.corridor_budget
            && rw.max(rh) >= CORRIDOR_MIN_SPAN
            && chance(rng, style.p_corridor)
            && let Some((a, corr, b)) = corridor_split(r, rng)
        {
            corridors += 1;
            queue.push_back(a);
            queue.push_back(b);
            out.push(Leaf {
                r: corr,
                corridor: true,
                void: false,
            });
            continue;
        }
        let t = ri(rng, 1, 2);
        let can_x = rw >= 2 * MIN_SIDE + t;
        let can_y = rh >= 2 * MIN_SIDE + t;
        let must_x = rw > MAX_SIDE && can_x;
        let must_y = rh > MAX_SIDE && can_y;
        let vertical = if must_x && must_y {
            if rw == rh { chance(rng, 0.5) } else { rw > rh }
        } else if must_x {
            true
        } else if must_y {
            false
        } else if (can_x || can_y) && chance(rng, style.p_optional_split) {
            if can_x && can_y {
                rw > rh || (rw == rh && chance(rng, 0.5))
            } else {
                can_x
            }
        } else {
            out.push(leaf(r));
            continue;
        };
        if vertical {
            let s = ri(rng, r.x0 + MIN_SIDE, r.x1 - MIN_SIDE - t);
            queue.push_back(Rect { x1: s, ..r });
            queue.push_back(Rect { x0: s + t, ..r });
        } else {
            let s = ri(rng, r.y0 + MIN_SIDE, r.y1 - MIN_SIDE - t);
            queue.push_back(Rect { y1: s, ..r });
            queue.push_back(Rect { y0: s + t, ..r });
        }
    }
    out
}

/// Splits `r` into side A, a corridor, and side B (walls between), or `None` when it does not fit.
fn corridor_split(r: Rect, rng: &mut WorldRng) -> Option<(Rect, Rect, Rect)> {
    let t = ri(rng, 1, 2);
    let cw = ri(rng, 10, 12);
    let need = 2 * MIN_SIDE + cw + 2 * t;
    // Usually the corridor runs along the region's long side.
    let along_long = chance(rng, 0.7);
    let mut vertical = (r.h() >= r.w()) == along_long;
    if vertical && r.w() < need {
        vertical = false;
    } else if !vertical && r.h() < need {
        vertical = true;
    }
    let (span, length) = if vertical {
        (r.w(), r.h())
    } else {
        (r.h(), r.w())
    };
    if span < need || length > CORRIDOR_MAX_LEN {
        return None;
    }
    if vertical {
        let s = ri(rng, r.x0 + MIN_SIDE, r.x1 - MIN_SIDE - cw - 2 * t);
        Some((
            Rect { x1: s, ..r },
            Rect {
                x0: s + t,
                x1: s + t + cw,
                ..r
            },
            Rect {
                x0: s + 2 * t + cw,
                ..r
            },
        ))
    } else {
        let s = ri(rng, r.y0 + MIN_SIDE, r.y1 - MIN_SIDE - cw - 2 * t);
        Some((
            Rect { y1: s, ..r },
            Rect {
                y0: s + t,
                y1: s + t + cw,
                ..r
            },
            Rect {
                y0: s + 2 * t + cw,
                ..r
            },
        ))
    }
}

/// The wall between two leaves, when they are separated by exactly one wall (1–2 cells) and share
/// enough length for a door.
fn shared_wall(a: usize, b: usize, ra: &Rect, rb: &Rect) -> Option<Edge> {
    for (p, q) in [(ra, rb), (rb, ra)] {
        let gap = q.x0 - p.x1;
        let (lo, hi) = (p.y0.max(q.y0), p.y1.min(q.y1));
        if (1..=2).contains(&gap) && hi - lo >= 5 {
            return Some(Edge {
                a,
                b,
                vertical: true,
                w0: p.x1,
                w1: q.x0,
                lo,
                hi,
            });
        }
        let gap = q.y0 - p.y1;
        let (lo, hi) = (p.x0.max(q.x0), p.x1.min(q.x1));
        if (1..=2).contains(&gap) && hi - lo >= 5 {
            return Some(Edge {
                a,
                b,
                vertical: false,
                w0: p.y1,
                w1: q.y0,
                lo,
                hi,
            });
        }
    }
    None
}

/// Cuts a door (9–12 cells, 3.6–4.8 m: at least one lattice spacing, so that a straight lattice
/// edge always passes through it; at least one cell from the wall's ends) through the wall `e`.
fn door(c: &mut Raster, e: &Edge, rng: &mut WorldRng) {
    let dw = ri(rng, 9, 12).min(e.hi - e.lo - 2);
    let p = ri(rng, e.lo + 1, e.hi - 1 - dw);
    if e.vertical {
        c.fill_rect(e.w0, p, e.w1, p + dw, true);
    } else {
        c.fill_rect(p, e.w0, p + dw, e.w1, true);
    }
}

/// Removes the whole shared part of the wall `e` (merged rooms, corridor junctions).
fn open_wall(c: &mut Raster, e: &Edge) {
    if e.vertical {
        c.fill_rect(e.w0, e.lo, e.w1, e.hi, true);
    } else {
        c.fill_rect(e.lo, e.w0, e.hi, e.w1, true);
    }
}

/// Union-find over leaf indices.
struct Dsu {
    parent: Vec<usize>,
}

impl Dsu {
    fn new(n: usize) -> Dsu {
        Dsu {
            parent: (0..n).collect(),
        }
    }
    fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }
    /// Joins the sets of `a` and `b`; false when they were already joined.
    fn union(&mut self, a: usize, b: usize) -> bool {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra == rb {
            return false;
        }
        self.parent[ra.max(rb)] = ra.min(rb);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::super::common::label4;
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn partition_respects_room_and_corridor_sizes() {
        let mut corridors = 0;
        for seed in 0..30 {
            let mut rng = WorldRng::seed_from_u64(seed);
            let style = Style::random(300, 200, &mut rng);
            let inner = Rect {
                x0: 2,
                y0: 3,
                x1: 297,
                y1: 196,
            };
            let leaves = partition(inner, &style, &mut rng);
            let mut area = 0;
            let mut cover = Raster::new(300, 200, false);
            for l in &leaves {
                let r = l.r;
                assert!(
                    r.x0 >= inner.x0 && r.y0 >= inner.y0 && r.x1 <= inner.x1 && r.y1 <= inner.y1
                );
                if l.corridor {
                    corridors += 1;
                    assert!((10..=12).contains(&r.w().min(r.h())), "corridor {r:?}");
                    assert!(r.w().max(r.h()) <= CORRIDOR_MAX_LEN);
                } else {
                    assert!((MIN_SIDE..=MAX_SIDE).contains(&r.w()), "room {r:?}");
                    assert!((MIN_SIDE..=MAX_SIDE).contains(&r.h()), "room {r:?}");
                }
                let s = Shape::Rect {
                    x0: r.x0,
                    y0: r.y0,
                    x1: r.x1,
                    y1: r.y1,
                };
                assert!(!cover.any(&s), "leaves overlap");
                cover.draw(&s, true);
                area += r.w() * r.h();
            }
            // Walls (1-2 cells) take the rest.
            let inner_area = inner.w() * inner.h();
            assert!(area < inner_area && area as f64 > 0.8 * inner_area as f64);
        }
        assert!(
            corridors >= 20,
            "corridors are common ({corridors} in 30 plans)"
        );
    }

    #[test]
    fn doors_have_door_widths() {
        let mut rng = WorldRng::seed_from_u64(4);
        for t in 1..=2 {
            for _ in 0..50 {
                let mut c = Raster::new(60, 60, false);
                let e = Edge {
                    a: 0,
                    b: 1,
                    vertical: true,
                    w0: 20,
                    w1: 20 + t,
                    lo: 10,
                    hi: 40,
                };
                door(&mut c, &e, &mut rng);
                let n = c.count(true) as i32;
                assert!(n % t == 0 && (9..=12).contains(&(n / t)));
                assert!(
                    !c.get(20, 10) && !c.get(20, 39),
                    "a door keeps off the wall's ends"
                );
            }
        }
    }

    #[test]
    fn plans_are_connected_and_have_loops() {
        for seed in 0..20 {
            let mut rng = WorldRng::seed_from_u64(seed);
            let c = generate(200, 160, &mut rng);
            let (_, sizes) = label4(&c);
            assert_eq!(sizes.len(), 2, "seed {seed}: all rooms reachable by doors");
            let inverse = Raster {
                w: c.w,
                h: c.h,
                v: c.v.iter().map(|&f| !f).collect(),
            };
            let (_, rock) = label4(&inverse);
            assert!(
                rock.len() >= 3,
                "seed {seed}: some wall is ringed by free space (a loop)"
            );
        }
    }
}
