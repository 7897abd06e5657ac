//! The guidepost (spec §6.1): the shortest graph path from the robot's node to the nearest node
//! (by graph distance) with utility > 0, the robot's own node excluded. Ties are broken by the
//! smaller node id, so the result is deterministic.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Dijkstra from `start` over dense ids `0..n` until the first node (other than `start`) for which
/// `is_target` holds; returns the path from `start` (included) to it and its cost.
pub fn nearest_target<FS, I>(
    n: usize,
    start: u32,
    mut successors: FS,
    is_target: impl Fn(u32) -> bool,
) -> Option<(Vec<u32>, u64)>
where
    FS: FnMut(u32) -> I,
    I: IntoIterator<Item = (u32, u64)>,
{
    if start as usize >= n {
        return None;
    }
    let mut dist = vec![u64::MAX; n];
    let mut parent = vec![u32::MAX; n];
    let mut open = BinaryHeap::new();
    dist[start as usize] = 0;
    open.push(Reverse((0u64, start)));
    while let Some(Reverse((d, u))) = open.pop() {
        if d > dist[u as usize] {
            continue;
        }
        if u != start && is_target(u) {
            return Some((super::search::path_to(&parent, start, u), d));
        }
        for (v, c) in successors(u) {
            let nd = d.saturating_add(c);
            if nd < dist[v as usize] {
                dist[v as usize] = nd;
                parent[v as usize] = u;
                open.push(Reverse((nd, v)));
            }
        }
    }
    None
}

/// Guidepost flags per node: 1 for every node on the guidepost path except its start.
pub fn guidepost_flags<FS, I>(
    n: usize,
    start: u32,
    successors: FS,
    has_utility: impl Fn(u32) -> bool,
) -> Vec<bool>
where
    FS: FnMut(u32) -> I,
    I: IntoIterator<Item = (u32, u64)>,
{
    let mut flags = vec![false; n];
    if let Some((path, _)) = nearest_target(n, start, successors, has_utility) {
        for &v in path.iter().skip(1) {
            flags[v as usize] = true;
        }
    }
    flags
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_nearest_by_graph_distance_with_id_tiebreak() {
        // Chain 0-1-2-3 (cost 1 each) plus 0-4 (cost 2); targets 3 and 4 and 2.
        let succ = |u: u32| -> Vec<(u32, u64)> {
            match u {
                0 => vec![(1, 1), (4, 2)],
                1 => vec![(0, 1), (2, 1)],
                2 => vec![(1, 1), (3, 1)],
                3 => vec![(2, 1)],
                4 => vec![(0, 2)],
                _ => vec![],
            }
        };
        let (p, c) = nearest_target(5, 0, succ, |v| v == 2 || v == 4).unwrap();
        assert_eq!((p, c), (vec![0, 1, 2], 2));
        let g = guidepost_flags(5, 0, succ, |v| v == 3);
        assert_eq!(g, vec![false, true, true, true, false]);
        // The start itself never counts as a target.
        assert!(nearest_target(5, 0, succ, |v| v == 0).is_none());
    }
}
