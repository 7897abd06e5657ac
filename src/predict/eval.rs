//! Quality of layout predictions against the ground truth (for the model card): MAE, IoU and F1 of
//! free space over the unknown cells within sensor range of the known area, for the model and for
//! the trivial predictors "unknown = free", "unknown = occupied" and "nearest known cell", plus the
//! diversity of the layouts across conditioning vectors (mean pairwise F1; lower = more diverse).

use super::post::Prediction;
use crate::map::{Cell, OccupancyGrid, Pos};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Confusion counts of free-space prediction plus the absolute error sum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    pub tp: u64,
    pub fp: u64,
    pub fn_: u64,
    pub tn: u64,
    pub abs_err: f64,
}

impl Counts {
    /// Adds one cell: predicted P(free) `p` (free if > 0.5) against the truth.
    pub fn add(&mut self, p: f32, truth_free: bool) {
        let pf = p > 0.5;
        match (pf, truth_free) {
            (true, true) => self.tp += 1,
            (true, false) => self.fp += 1,
            (false, true) => self.fn_ += 1,
            (false, false) => self.tn += 1,
        }
        self.abs_err += (p as f64 - if truth_free { 1.0 } else { 0.0 }).abs();
    }
    pub fn merge(&mut self, o: &Counts) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.tn += o.tn;
        self.abs_err += o.abs_err;
    }
    pub fn n(&self) -> u64 {
        self.tp + self.fp + self.fn_ + self.tn
    }
    pub fn mae(&self) -> f64 {
        self.abs_err / self.n().max(1) as f64
    }
    pub fn iou(&self) -> f64 {
        self.tp as f64 / (self.tp + self.fp + self.fn_).max(1) as f64
    }
    pub fn f1(&self) -> f64 {
        2.0 * self.tp as f64 / (2 * self.tp + self.fp + self.fn_).max(1) as f64
    }
}

/// The distance of every cell of `belief` from known free space, in 4-connected steps through any
/// cell (0 on known free cells; `u32::MAX` where no known free cell is reachable).
pub fn steps_from_free(belief: &OccupancyGrid) -> Vec<u32> {
    let n = belief.cells().len();
    let mut d = vec![u32::MAX; n];
    let mut q = VecDeque::new();
    for (i, c) in belief.cells().iter().enumerate() {
        if *c == Cell::Free {
            d[i] = 0;
            q.push_back(belief.pos_of(i));
        }
    }
    while let Some(p) = q.pop_front() {
        let dp = d[belief.index(p)];
        for o in crate::map::NEIGHBORS4 {
            let m = p + o;
            if belief.contains(m) {
                let i = belief.index(m);
                if d[i] == u32::MAX {
                    d[i] = dp + 1;
                    q.push_back(m);
                }
            }
        }
    }
    d
}

/// Unknown cells of `belief` within `range` cells (4-connected steps through any cell) of a known
/// cell: the cells a planner's next moves depend on.
pub fn cells_in_range(belief: &OccupancyGrid, range: u32) -> Vec<bool> {
    belief
        .cells()
        .iter()
        .zip(steps_from_free(belief))
        .map(|(c, x)| *c == Cell::Unknown && x <= range)
        .collect()
}

/// The "nearest known cell" predictor: each cell takes the state of the nearest known cell
/// (4-connected BFS; ties by BFS order).
pub fn nearest_known(belief: &OccupancyGrid) -> Vec<f32> {
    let n = belief.cells().len();
    let mut v = vec![-1f32; n];
    let mut q = VecDeque::new();
    for (i, c) in belief.cells().iter().enumerate() {
        if *c != Cell::Unknown {
            v[i] = if *c == Cell::Free { 1.0 } else { 0.0 };
            q.push_back(belief.pos_of(i));
        }
    }
    while let Some(p) = q.pop_front() {
        let vp = v[belief.index(p)];
        for o in crate::map::NEIGHBORS4 {
            let m = p + o;
            if belief.contains(m) && v[belief.index(m)] < 0.0 {
                let i = belief.index(m);
                v[i] = vp;
                q.push_back(m);
            }
        }
    }
    v.iter().map(|&x| x.max(0.0)).collect()
}

/// Scores of one sample.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SampleScores {
    /// The layout for the sample's own class (one-hot z), as P = 0/1.
    pub model_class: Counts,
    /// P(free) over the conditioning set.
    pub model_mean: Counts,
    pub all_free: Counts,
    pub all_occupied: Counts,
    pub nearest: Counts,
    /// Mean pairwise F1 between layouts over the evaluated cells (None with one layout).
    pub pairwise_f1: Option<f64>,
}

/// Scores a prediction; `class_layout` is the index in `pred.layouts` of the one-hot vector of
/// the sample's class.
pub fn score(
    belief: &OccupancyGrid,
    truth: &OccupancyGrid,
    pred: &Prediction,
    class_layout: usize,
    range: u32,
) -> SampleScores {
    score_banded(belief, truth, pred, class_layout, range, &[]).0
}

/// [`score`] over `range`, and the same scores by distance from known free space: entry `j` of
/// the second covers the unknown cells more than `bands[j - 1]` (0 for the first) and at most
/// `bands[j]` steps away (as [`cells_in_range`]), without a diversity score. The distances and
/// the "nearest known cell" predictor are computed once for both.
pub fn score_banded(
    belief: &OccupancyGrid,
    truth: &OccupancyGrid,
    pred: &Prediction,
    class_layout: usize,
    range: u32,
    bands: &[u32],
) -> (SampleScores, Vec<SampleScores>) {
    let d = steps_from_free(belief);
    let near = nearest_known(belief);
    let within = |lo: u32, hi: u32| {
        let d = &d;
        move |i: usize| belief.cells()[i] == Cell::Unknown && d[i] > lo && d[i] <= hi
    };
    let sel: Vec<bool> = (0..d.len()).map(within(0, range)).collect();
    // Known free cells sit at distance 0, so "more than 0" keeps every unknown cell in range.
    let mut s = score_cells(truth, pred, class_layout, |i| sel[i], &near);
    let k = pred.layouts.len();
    if k > 1 {
        let mut sum = 0.0;
        let mut pairs = 0;
        for a in 0..k {
            for b in a + 1..k {
                let mut c = Counts::default();
                for i in (0..sel.len()).filter(|&i| sel[i]) {
                    let pa = pred.layouts[a].cells()[i] == Cell::Free;
                    c.add(
                        if pa { 1.0 } else { 0.0 },
                        pred.layouts[b].cells()[i] == Cell::Free,
                    );
                }
                sum += c.f1();
                pairs += 1;
            }
        }
        s.pairwise_f1 = Some(sum / pairs as f64);
    }
    let lows = std::iter::once(0).chain(bands.iter().copied());
    let by_band = lows
        .zip(bands)
        .map(|(lo, &hi)| score_cells(truth, pred, class_layout, within(lo, hi), &near))
        .collect();
    (s, by_band)
}

/// The scores over the cells `sel` selects, `near` the "nearest known cell" predictor.
fn score_cells(
    truth: &OccupancyGrid,
    pred: &Prediction,
    class_layout: usize,
    sel: impl Fn(usize) -> bool,
    near: &[f32],
) -> SampleScores {
    let mut s = SampleScores::default();
    for i in (0..near.len()).filter(|&i| sel(i)) {
        let t = truth.cells()[i] == Cell::Free;
        let own = pred
            .layouts
            .get(class_layout)
            .map(|l| l.cells()[i] == Cell::Free);
        s.model_class
            .add(if own.unwrap_or(false) { 1.0 } else { 0.0 }, t);
        s.model_mean.add(pred.p_free.data[i], t);
        s.all_free.add(1.0, t);
        s.all_occupied.add(0.0, t);
        s.nearest.add(near[i], t);
    }
    s
}

/// The known free cell closest to the centroid of the known free cells (a robot position for
/// beliefs saved without one).
pub fn central_free_cell(belief: &OccupancyGrid) -> Option<Pos> {
    let free: Vec<Pos> = belief
        .positions()
        .filter(|&p| belief.at(p) == Cell::Free)
        .collect();
    if free.is_empty() {
        return None;
    }
    let (sx, sy) = free
        .iter()
        .fold((0i64, 0i64), |(a, b), p| (a + p.x as i64, b + p.y as i64));
    let c = Pos::new(
        (sx / free.len() as i64) as i32,
        (sy / free.len() as i64) as i32,
    );
    free.into_iter().min_by_key(|p| (p.dist2(c), p.y, p.x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::post::combine;

    #[test]
    fn counts_and_baselines() {
        let mut c = Counts::default();
        c.add(1.0, true);
        c.add(1.0, false);
        c.add(0.0, true);
        c.add(0.0, false);
        assert_eq!((c.tp, c.fp, c.fn_, c.tn), (1, 1, 1, 1));
        assert!((c.f1() - 0.5).abs() < 1e-12);
        assert!((c.iou() - 1.0 / 3.0).abs() < 1e-12);
        assert!((c.mae() - 0.5).abs() < 1e-12);
        let mut b = OccupancyGrid::filled(6, 1, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        b.set(Pos::new(0, 0), Cell::Free);
        b.set(Pos::new(5, 0), Cell::Occupied);
        assert_eq!(nearest_known(&b), vec![1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);
        let r = cells_in_range(&b, 2);
        assert_eq!(r, vec![false, true, true, false, false, false]);
        assert_eq!(central_free_cell(&b), Some(Pos::new(0, 0)));
    }

    #[test]
    fn bands_partition_the_range() {
        // Known free at x = 0, unknown beyond; the truth is free up to x = 3, then a wall.
        let mut b = OccupancyGrid::filled(8, 1, 0.4, [0.0, 0.0], Cell::Unknown).unwrap();
        b.set(Pos::new(0, 0), Cell::Free);
        let mut truth = OccupancyGrid::filled(8, 1, 0.4, [0.0, 0.0], Cell::Occupied).unwrap();
        for x in 0..4 {
            truth.set(Pos::new(x, 0), Cell::Free);
        }
        // One layout that is right up to x = 5 and calls x = 6, 7 free (wrong).
        let mut layout = truth.clone();
        layout.set(Pos::new(6, 0), Cell::Free);
        layout.set(Pos::new(7, 0), Cell::Free);
        let pred = combine(&b, vec![layout], crate::map::frontier::Rect::of_grid(&b));
        assert_eq!(steps_from_free(&b), vec![0, 1, 2, 3, 4, 5, 6, 7]);
        let bands = score_banded(&b, &truth, &pred, 0, 7, &[3, 5, 7]).1;
        let n: Vec<u64> = bands.iter().map(|s| s.model_mean.n()).collect();
        assert_eq!(n, vec![3, 2, 2]);
        // Near: all three free cells right; middle: two walls right; far: two walls called free.
        assert_eq!(bands[0].model_mean.tp, 3);
        assert_eq!(bands[1].model_mean.tn, 2);
        assert_eq!(bands[2].model_mean.fp, 2);
        assert!((bands[2].model_mean.mae() - 1.0).abs() < 1e-12);
        // The bands add up to the whole range.
        let whole = score(&b, &truth, &pred, 0, 7);
        let mut sum = Counts::default();
        for s in &bands {
            sum.merge(&s.model_mean);
        }
        assert_eq!(sum, whole.model_mean);
        assert!(bands.iter().all(|s| s.pairwise_f1.is_none()));
    }
}
