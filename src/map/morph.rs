//! Morphology and connectivity on boolean masks: square-kernel dilation / erosion, closing, opening,
//! connected components and a BFS distance transform.

use super::{NEIGHBORS4, NEIGHBORS8, Pos};
use std::collections::VecDeque;

/// A row-major boolean mask.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Mask {
    pub width: usize,
    pub height: usize,
    pub data: Vec<bool>,
}

impl Mask {
    /// An all-`v` mask.
    pub fn new(width: usize, height: usize, v: bool) -> Self {
        Mask {
            width,
            height,
            data: vec![v; width * height],
        }
    }
    /// A mask from a predicate on positions.
    pub fn from_fn(width: usize, height: usize, f: impl Fn(Pos) -> bool) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for y in 0..height as i32 {
            for x in 0..width as i32 {
                data.push(f(Pos::new(x, y)));
            }
        }
        Mask {
            width,
            height,
            data,
        }
    }
    /// The value at `p`; `false` outside.
    #[inline]
    pub fn get(&self, p: Pos) -> bool {
        p.x >= 0
            && p.y >= 0
            && (p.x as usize) < self.width
            && (p.y as usize) < self.height
            && self.data[p.y as usize * self.width + p.x as usize]
    }
    /// Number of set cells.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }
}

/// One separable pass of a square min/max filter of half-size `r`; out-of-image cells are neutral.
fn filter(m: &Mask, r: usize, dilate: bool) -> Mask {
    let (w, h) = (m.width, m.height);
    let agg = |acc: bool, v: bool| if dilate { acc || v } else { acc && v };
    let mut tmp = vec![false; w * h];
    for y in 0..h {
        for x in 0..w {
            let lo = x.saturating_sub(r);
            let hi = (x + r).min(w - 1);
            let mut acc = !dilate;
            for xx in lo..=hi {
                acc = agg(acc, m.data[y * w + xx]);
            }
            tmp[y * w + x] = acc;
        }
    }
    let mut out = vec![false; w * h];
    for y in 0..h {
        let lo = y.saturating_sub(r);
        let hi = (y + r).min(h - 1);
        for x in 0..w {
            let mut acc = !dilate;
            for yy in lo..=hi {
                acc = agg(acc, tmp[yy * w + x]);
            }
            out[y * w + x] = acc;
        }
    }
    Mask {
        width: w,
        height: h,
        data: out,
    }
}

/// Dilation with a `k`x`k` all-ones kernel (`k` odd); the border never acts as set.
pub fn dilate(m: &Mask, k: usize) -> Mask {
    filter(m, k / 2, true)
}

/// Erosion with a `k`x`k` all-ones kernel (`k` odd); the border never acts as unset.
pub fn erode(m: &Mask, k: usize) -> Mask {
    filter(m, k / 2, false)
}

/// Closing (dilate then erode).
pub fn close(m: &Mask, k: usize) -> Mask {
    erode(&dilate(m, k), k)
}

/// Opening (erode then dilate).
pub fn open(m: &Mask, k: usize) -> Mask {
    dilate(&erode(m, k), k)
}

/// Connectivity of a flood fill.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Connectivity {
    Four,
    Eight,
}

/// The connected component of set cells containing `seed` (empty if `seed` is unset), as a mask.
pub fn component(m: &Mask, seed: Pos, conn: Connectivity) -> Mask {
    let mut out = Mask::new(m.width, m.height, false);
    if !m.get(seed) {
        return out;
    }
    let nbrs: &[Pos] = match conn {
        Connectivity::Four => &NEIGHBORS4,
        Connectivity::Eight => &NEIGHBORS8,
    };
    let w = m.width;
    let mut q = VecDeque::new();
    out.data[seed.y as usize * w + seed.x as usize] = true;
    q.push_back(seed);
    while let Some(p) = q.pop_front() {
        for &d in nbrs {
            let n = p + d;
            if m.get(n) && !out.data[n.y as usize * w + n.x as usize] {
                out.data[n.y as usize * w + n.x as usize] = true;
                q.push_back(n);
            }
        }
    }
    out
}

/// 4-connected BFS distance (in steps) from `seed` through set cells; `u32::MAX` where unreachable.
pub fn bfs_distance(m: &Mask, seed: Pos) -> Vec<u32> {
    let w = m.width;
    let mut dist = vec![u32::MAX; m.width * m.height];
    if !m.get(seed) {
        return dist;
    }
    let mut q = VecDeque::new();
    dist[seed.y as usize * w + seed.x as usize] = 0;
    q.push_back(seed);
    while let Some(p) = q.pop_front() {
        let d = dist[p.y as usize * w + p.x as usize];
        for &o in &NEIGHBORS4 {
            let n = p + o;
            if m.get(n) && dist[n.y as usize * w + n.x as usize] == u32::MAX {
                dist[n.y as usize * w + n.x as usize] = d + 1;
                q.push_back(n);
            }
        }
    }
    dist
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(rows: &[&str]) -> Mask {
        let h = rows.len();
        let w = rows[0].len();
        Mask::from_fn(w, h, |p| {
            rows[p.y as usize].as_bytes()[p.x as usize] == b'#'
        })
    }

    #[test]
    fn closing_fills_a_gap_and_opening_removes_a_speck() {
        let m = mask(&[
            ".......", ".......", "..#.#..", "..###..", "..###..", ".......", ".......",
        ]);
        let c = close(&m, 3);
        assert!(c.get(Pos::new(3, 2)));
        let s = mask(&[".....", ".....", "..#..", ".....", "....."]);
        assert_eq!(open(&s, 3).count(), 0);
        // Border is neutral: a full mask stays full under erosion.
        let f = Mask::new(4, 4, true);
        assert_eq!(erode(&f, 5).count(), 16);
        assert_eq!(dilate(&Mask::new(4, 4, false), 5).count(), 0);
    }

    #[test]
    fn components_respect_connectivity() {
        let m = mask(&["#..", ".#.", "..#"]);
        assert_eq!(component(&m, Pos::new(0, 0), Connectivity::Four).count(), 1);
        assert_eq!(
            component(&m, Pos::new(0, 0), Connectivity::Eight).count(),
            3
        );
        let d = bfs_distance(&mask(&["###", "..#", "###"]), Pos::new(0, 0));
        assert_eq!(d[2 * 3], 6);
        assert_eq!(d[3], u32::MAX);
    }
}
