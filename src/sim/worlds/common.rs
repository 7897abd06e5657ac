//! Raster helpers shared by the layout generators: a boolean raster with shape drawing (rectangles,
//! discs, thick lines, oriented rectangles), 4-connected component labelling, BFS distances, an exact
//! Euclidean distance transform, and platform-independent random helpers.
//!
//! Determinism: only IEEE-exact float operations (+, -, *, /, sqrt, floor, ceil) are used, never
//! `sin`/`cos`/`powf` (whose last bits depend on the platform's libm), and random integers are drawn
//! as `i32`/`u64`, never `usize` (whose sampling depends on the pointer width).

use crate::map::distance::dt1;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;

/// The generators' random source.
pub(crate) type WorldRng = ChaCha8Rng;

/// A point or vector in cell units: cell (x, y) covers [x, x+1) x [y, y+1), its centre is
/// (x + 0.5, y + 0.5).
pub(crate) type P2 = [f64; 2];

/// a + b.
pub(crate) fn add(a: P2, b: P2) -> P2 {
    [a[0] + b[0], a[1] + b[1]]
}

/// a - b.
pub(crate) fn sub(a: P2, b: P2) -> P2 {
    [a[0] - b[0], a[1] - b[1]]
}

/// a * s.
pub(crate) fn scale(a: P2, s: f64) -> P2 {
    [a[0] * s, a[1] * s]
}

/// Dot product.
pub(crate) fn dot(a: P2, b: P2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// Euclidean length.
pub(crate) fn len(a: P2) -> f64 {
    dot(a, a).sqrt()
}

/// `a` scaled to unit length (or [1, 0] for a zero vector).
pub(crate) fn normalize(a: P2) -> P2 {
    let l = len(a);
    if l > 1e-12 {
        scale(a, 1.0 / l)
    } else {
        [1.0, 0.0]
    }
}

/// `a` turned by +90 degrees.
pub(crate) fn perp(a: P2) -> P2 {
    [-a[1], a[0]]
}

/// A uniform integer in `lo..=hi` (`lo` when the range is empty).
pub(crate) fn ri(rng: &mut WorldRng, lo: i32, hi: i32) -> i32 {
    if hi <= lo { lo } else { rng.gen_range(lo..=hi) }
}

/// A uniform float in `[lo, hi)`.
pub(crate) fn rf(rng: &mut WorldRng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.r#gen::<f64>()
}

/// True with probability `p`.
pub(crate) fn chance(rng: &mut WorldRng, p: f64) -> bool {
    rng.r#gen::<f64>() < p
}

/// A uniform index in `0..n` (`n` > 0).
pub(crate) fn pick(rng: &mut WorldRng, n: usize) -> usize {
    debug_assert!(n > 0);
    rng.gen_range(0..n as u64) as usize
}

/// A uniformly random unit vector (rejection sampling in the unit disc; no trigonometry).
pub(crate) fn unit_vec(rng: &mut WorldRng) -> P2 {
    loop {
        let v = [rf(rng, -1.0, 1.0), rf(rng, -1.0, 1.0)];
        let l2 = dot(v, v);
        if l2 > 1e-4 && l2 <= 1.0 {
            return scale(v, 1.0 / l2.sqrt());
        }
    }
}

/// A shape in cell units; a cell belongs to it when the cell's centre does.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Shape {
    /// The half-open cell rectangle [x0, x1) x [y0, y1).
    Rect { x0: i32, y0: i32, x1: i32, y1: i32 },
    /// Points within `r` of `c`.
    Disc { c: P2, r: f64 },
    /// Points within `r` of the segment `a`-`b` (a thick line with round caps).
    Capsule { a: P2, b: P2, r: f64 },
    /// The rectangle centred at `c` with unit axis `e`, half-length `hl` along `e`, half-width `hw`
    /// across it.
    Oriented { c: P2, e: P2, hl: f64, hw: f64 },
}

impl Shape {
    /// The shape grown by `g` cells on every side.
    pub(crate) fn dilated(&self, g: f64) -> Shape {
        match *self {
            Shape::Rect { x0, y0, x1, y1 } => {
                let k = g.ceil() as i32;
                Shape::Rect {
                    x0: x0 - k,
                    y0: y0 - k,
                    x1: x1 + k,
                    y1: y1 + k,
                }
            }
            Shape::Disc { c, r } => Shape::Disc { c, r: r + g },
            Shape::Capsule { a, b, r } => Shape::Capsule { a, b, r: r + g },
            Shape::Oriented { c, e, hl, hw } => Shape::Oriented {
                c,
                e,
                hl: hl + g,
                hw: hw + g,
            },
        }
    }

    /// Cell bounding box [x0, x1) x [y0, y1), not clipped to any grid.
    pub(crate) fn bbox(&self) -> (i32, i32, i32, i32) {
        // A cell x is in when its centre x + 0.5 lies in [lo, hi]: x in [ceil(lo - 0.5), floor(hi - 0.5)].
        let span = |lo: f64, hi: f64| ((lo - 0.5).ceil() as i32, (hi - 0.5).floor() as i32 + 1);
        match *self {
            Shape::Rect { x0, y0, x1, y1 } => (x0, y0, x1, y1),
            Shape::Disc { c, r } => {
                let (x0, x1) = span(c[0] - r, c[0] + r);
                let (y0, y1) = span(c[1] - r, c[1] + r);
                (x0, y0, x1, y1)
            }
            Shape::Capsule { a, b, r } => {
                let (x0, x1) = span(a[0].min(b[0]) - r, a[0].max(b[0]) + r);
                let (y0, y1) = span(a[1].min(b[1]) - r, a[1].max(b[1]) + r);
                (x0, y0, x1, y1)
            }
            Shape::Oriented { c, e, hl, hw } => {
                let ex = e[0].abs() * hl + e[1].abs() * hw;
                let ey = e[1].abs() * hl + e[0].abs() * hw;
                let (x0, x1) = span(c[0] - ex, c[0] + ex);
                let (y0, y1) = span(c[1] - ey, c[1] + ey);
                (x0, y0, x1, y1)
            }
        }
    }

    /// Whether the point `q` lies in the shape.
    fn contains(&self, q: P2) -> bool {
        match *self {
            Shape::Rect { x0, y0, x1, y1 } => {
                q[0] >= x0 as f64 && q[0] < x1 as f64 && q[1] >= y0 as f64 && q[1] < y1 as f64
            }
            Shape::Disc { c, r } => {
                let d = sub(q, c);
                dot(d, d) <= r * r
            }
            Shape::Capsule { a, b, r } => {
                let ab = sub(b, a);
                let aq = sub(q, a);
                let l2 = dot(ab, ab);
                let t = if l2 > 1e-12 {
                    (dot(aq, ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let d = sub(aq, scale(ab, t));
                dot(d, d) <= r * r
            }
            Shape::Oriented { c, e, hl, hw } => {
                let d = sub(q, c);
                dot(d, e).abs() <= hl && dot(d, perp(e)).abs() <= hw
            }
        }
    }

    /// Calls `f(x, y)` for every cell of the shape inside a `w` x `h` grid.
    pub(crate) fn for_each_cell(&self, w: i32, h: i32, mut f: impl FnMut(i32, i32)) {
        let (x0, y0, x1, y1) = self.bbox();
        let (x0, y0, x1, y1) = (x0.max(0), y0.max(0), x1.min(w), y1.min(h));
        let is_rect = matches!(self, Shape::Rect { .. });
        for y in y0..y1 {
            for x in x0..x1 {
                if is_rect || self.contains([x as f64 + 0.5, y as f64 + 0.5]) {
                    f(x, y);
                }
            }
        }
    }

    /// Whether the shape's bounding box lies inside [m, w - m) x [m, h - m).
    pub(crate) fn within(&self, w: i32, h: i32, m: i32) -> bool {
        let (x0, y0, x1, y1) = self.bbox();
        x0 >= m && y0 >= m && x1 <= w - m && y1 <= h - m
    }
}

/// A row-major boolean raster; for layouts `true` means free.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct Raster {
    /// Width in cells.
    pub w: i32,
    /// Height in cells.
    pub h: i32,
    /// Row-major cell values.
    pub v: Vec<bool>,
}

impl Raster {
    /// A raster filled with `val`.
    pub(crate) fn new(w: i32, h: i32, val: bool) -> Raster {
        Raster {
            w,
            h,
            v: vec![val; (w.max(0) as usize) * (h.max(0) as usize)],
        }
    }

    /// Row-major index of an in-bounds cell.
    #[inline]
    pub(crate) fn idx(&self, x: i32, y: i32) -> usize {
        y as usize * self.w as usize + x as usize
    }

    /// The value at (x, y); `false` outside.
    #[cfg(test)]
    #[inline]
    pub(crate) fn get(&self, x: i32, y: i32) -> bool {
        x >= 0 && y >= 0 && x < self.w && y < self.h && self.v[self.idx(x, y)]
    }

    /// Sets (x, y) when it is inside.
    #[cfg(test)]
    #[inline]
    pub(crate) fn set(&mut self, x: i32, y: i32, val: bool) {
        if x >= 0 && y >= 0 && x < self.w && y < self.h {
            let i = self.idx(x, y);
            self.v[i] = val;
        }
    }

    /// Sets every cell of `s` (clipped) to `val`.
    pub(crate) fn draw(&mut self, s: &Shape, val: bool) {
        let w = self.w as usize;
        let v = &mut self.v;
        s.for_each_cell(self.w, self.h, |x, y| v[y as usize * w + x as usize] = val);
    }

    /// Whether any cell of `s` (clipped) is `true`.
    pub(crate) fn any(&self, s: &Shape) -> bool {
        let mut hit = false;
        s.for_each_cell(self.w, self.h, |x, y| hit |= self.v[self.idx(x, y)]);
        hit
    }

    /// Sets the half-open rectangle [x0, x1) x [y0, y1) (clipped) to `val`.
    pub(crate) fn fill_rect(&mut self, x0: i32, y0: i32, x1: i32, y1: i32, val: bool) {
        self.draw(&Shape::Rect { x0, y0, x1, y1 }, val);
    }

    /// Sets the outermost `t` rings of cells to `val`.
    pub(crate) fn border(&mut self, t: i32, val: bool) {
        let (w, h) = (self.w, self.h);
        self.fill_rect(0, 0, w, t, val);
        self.fill_rect(0, h - t, w, h, val);
        self.fill_rect(0, 0, t, h, val);
        self.fill_rect(w - t, 0, w, h, val);
    }

    /// Number of cells equal to `val`.
    #[cfg(test)]
    pub(crate) fn count(&self, val: bool) -> usize {
        self.v.iter().filter(|&&b| b == val).count()
    }
}

/// Labels the 4-connected components of the `true` cells: `labels[i]` is 0 for `false` cells and
/// 1.. otherwise (in row-major order of first cell); `sizes[l]` is the size of component `l`.
pub(crate) fn label4(r: &Raster) -> (Vec<u32>, Vec<usize>) {
    let (w, h) = (r.w as usize, r.h as usize);
    let mut labels = vec![0u32; r.v.len()];
    let mut sizes = vec![0usize];
    let mut stack = Vec::new();
    for s in 0..r.v.len() {
        if !r.v[s] || labels[s] != 0 {
            continue;
        }
        let l = sizes.len() as u32;
        let mut n = 0usize;
        labels[s] = l;
        stack.push(s);
        while let Some(i) = stack.pop() {
            n += 1;
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if r.v[j] && labels[j] == 0 {
                    labels[j] = l;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        sizes.push(n);
    }
    (labels, sizes)
}

/// 4-connected BFS distances over `true` cells from index `start`; -1 where unreachable.
pub(crate) fn bfs4(r: &Raster, start: usize) -> Vec<i32> {
    let (w, h) = (r.w as usize, r.h as usize);
    let mut d = vec![-1i32; r.v.len()];
    if !r.v[start] {
        return d;
    }
    let mut q = VecDeque::new();
    d[start] = 0;
    q.push_back(start);
    while let Some(i) = q.pop_front() {
        let (x, y) = (i % w, i / w);
        let nd = d[i] + 1;
        let mut visit = |j: usize| {
            if r.v[j] && d[j] < 0 {
                d[j] = nd;
                q.push_back(j);
            }
        };
        if x > 0 {
            visit(i - 1);
        }
        if x + 1 < w {
            visit(i + 1);
        }
        if y > 0 {
            visit(i - w);
        }
        if y + 1 < h {
            visit(i + w);
        }
    }
    d
}

/// A squared distance larger than any in a grid (used for "no obstacle on this line").
const FAR: f64 = 1e18;

/// Exact squared Euclidean distance (in cells, centre to centre) from every cell to the nearest
/// `false` cell; 0 on `false` cells. Felzenszwalb-Huttenlocher, linear in the number of cells.
pub(crate) fn edt_sq(r: &Raster) -> Vec<f64> {
    let (w, h) = (r.w as usize, r.h as usize);
    let n = w.max(h);
    let mut f = vec![0.0; n];
    let mut d = vec![0.0; n];
    let mut v = vec![0usize; n];
    let mut z = vec![0.0; n + 1];
    let mut out: Vec<f64> = r.v.iter().map(|&b| if b { FAR } else { 0.0 }).collect();
    for x in 0..w {
        for y in 0..h {
            f[y] = out[y * w + x];
        }
        dt1(&f[..h], &mut d[..h], &mut v, &mut z);
        for y in 0..h {
            out[y * w + x] = d[y];
        }
    }
    for y in 0..h {
        f[..w].copy_from_slice(&out[y * w..(y + 1) * w]);
        dt1(&f[..w], &mut d[..w], &mut v, &mut z);
        out[y * w..(y + 1) * w].copy_from_slice(&d[..w]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn random_raster(seed: u64, w: i32, h: i32, p: f64) -> Raster {
        let mut rng = WorldRng::seed_from_u64(seed);
        let mut r = Raster::new(w, h, true);
        for i in 0..r.v.len() {
            r.v[i] = !chance(&mut rng, p);
        }
        r
    }

    #[test]
    fn edt_matches_brute_force() {
        for (seed, p) in [(1u64, 0.02), (2, 0.1), (3, 0.5), (4, 0.001)] {
            let mut r = random_raster(seed, 37, 23, p);
            r.v[5] = false;
            let d = edt_sq(&r);
            let occ: Vec<(i32, i32)> = (0..r.h)
                .flat_map(|y| (0..r.w).map(move |x| (x, y)))
                .filter(|&(x, y)| !r.get(x, y))
                .collect();
            for y in 0..r.h {
                for x in 0..r.w {
                    let best = occ
                        .iter()
                        .map(|&(ox, oy)| ((ox - x) * (ox - x) + (oy - y) * (oy - y)) as f64)
                        .fold(f64::INFINITY, f64::min);
                    assert_eq!(d[r.idx(x, y)], best, "seed {seed} at ({x},{y})");
                }
            }
        }
    }

    #[test]
    fn components_and_bfs() {
        let mut r = Raster::new(10, 6, false);
        r.fill_rect(1, 1, 4, 5, true);
        r.fill_rect(6, 1, 9, 5, true);
        r.set(5, 2, true); // joins the right box
        r.set(4, 5, true); // touches the left box only diagonally: its own component
        let (labels, sizes) = label4(&r);
        assert_eq!(sizes.len(), 4);
        assert_eq!(sizes[labels[r.idx(4, 5)] as usize], 1);
        let a = labels[r.idx(1, 1)];
        let b = labels[r.idx(6, 1)];
        assert_ne!(a, b);
        assert_eq!(labels[r.idx(5, 2)], b);
        assert_eq!(sizes[a as usize], 12);
        assert_eq!(sizes[b as usize], 13);
        let d = bfs4(&r, r.idx(1, 1));
        assert_eq!(d[r.idx(3, 4)], 5);
        assert_eq!(d[r.idx(6, 1)], -1);
        assert_eq!(d[r.idx(0, 0)], -1);
    }

    #[test]
    fn shapes_cover_expected_cells() {
        let mut r = Raster::new(20, 20, false);
        r.draw(
            &Shape::Disc {
                c: [10.5, 10.5],
                r: 1.0,
            },
            true,
        );
        assert_eq!(r.count(true), 5);
        let mut r = Raster::new(20, 20, false);
        r.draw(
            &Shape::Capsule {
                a: [2.5, 5.5],
                b: [12.5, 5.5],
                r: 0.75,
            },
            true,
        );
        // 11 centre cells; the round caps add nothing at 0.75.
        assert_eq!(r.count(true), 11);
        // A 45-degree thin wall is 4-connected (no diagonal leaks).
        let mut r = Raster::new(30, 30, true);
        r.draw(
            &Shape::Capsule {
                a: [1.0, 1.0],
                b: [29.0, 29.0],
                r: 0.75,
            },
            false,
        );
        r.border(1, false);
        let (_, sizes) = label4(&r);
        assert_eq!(sizes.len(), 3, "the wall splits the square into two parts");
        let mut r = Raster::new(40, 40, false);
        r.draw(
            &Shape::Oriented {
                c: [20.0, 20.0],
                e: [1.0, 0.0],
                hl: 5.0,
                hw: 2.0,
            },
            true,
        );
        assert_eq!(r.count(true), 40);
        let s = Shape::Oriented {
            c: [20.0, 20.0],
            e: normalize([1.0, 1.0]),
            hl: 8.0,
            hw: 2.0,
        };
        let (x0, y0, x1, y1) = s.bbox();
        let mut r = Raster::new(40, 40, false);
        r.draw(&s, true);
        for y in 0..40 {
            for x in 0..40 {
                if r.get(x, y) {
                    assert!(x >= x0 && x < x1 && y >= y0 && y < y1);
                }
            }
        }
        assert!(r.count(true) > 50 && r.count(true) < 80);
        assert!(r.any(&Shape::Disc {
            c: [20.0, 20.0],
            r: 1.0
        }));
        assert!(!r.any(&Shape::Disc {
            c: [3.0, 3.0],
            r: 1.0
        }));
    }
}
