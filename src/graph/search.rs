//! Shortest-path search as small generic functions over closures, in the style of the `pathfinding`
//! crate: `successors` yields `(node, cost)` pairs, `heuristic` is admissible, `success` ends the
//! search. Costs are integers (centimetres in the planners), so results are exact and deterministic;
//! ties are broken by the node's `Ord`.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};
use std::hash::Hash;

/// Reconstructs a path from a parent map.
fn rebuild<N: Copy + Eq + Hash>(parents: &HashMap<N, N>, mut n: N, start: N) -> Vec<N> {
    let mut path = vec![n];
    while n != start {
        n = parents[&n];
        path.push(n);
    }
    path.reverse();
    path
}

/// A* from `start` to the first node satisfying `success`; returns the path (start included) and
/// its cost. With `heuristic = |_| 0` this is Dijkstra.
pub fn astar<N, FS, I, FH, FG>(
    start: N,
    mut successors: FS,
    mut heuristic: FH,
    mut success: FG,
) -> Option<(Vec<N>, u64)>
where
    N: Copy + Eq + Hash + Ord,
    FS: FnMut(N) -> I,
    I: IntoIterator<Item = (N, u64)>,
    FH: FnMut(N) -> u64,
    FG: FnMut(N) -> bool,
{
    let mut g: HashMap<N, u64> = HashMap::new();
    let mut parents: HashMap<N, N> = HashMap::new();
    let mut open = BinaryHeap::new();
    g.insert(start, 0);
    open.push(Reverse((heuristic(start), 0u64, start)));
    while let Some(Reverse((_, gn, n))) = open.pop() {
        if g.get(&n).is_some_and(|&best| gn > best) {
            continue;
        }
        if success(n) {
            return Some((rebuild(&parents, n, start), gn));
        }
        for (m, c) in successors(n) {
            let gm = gn.saturating_add(c);
            if g.get(&m).is_none_or(|&old| gm < old) {
                g.insert(m, gm);
                parents.insert(m, n);
                open.push(Reverse((gm.saturating_add(heuristic(m)), gm, m)));
            }
        }
    }
    None
}

/// Dijkstra from `start` to the first node satisfying `success`.
pub fn dijkstra<N, FS, I, FG>(start: N, successors: FS, success: FG) -> Option<(Vec<N>, u64)>
where
    N: Copy + Eq + Hash + Ord,
    FS: FnMut(N) -> I,
    I: IntoIterator<Item = (N, u64)>,
    FG: FnMut(N) -> bool,
{
    astar(start, successors, |_| 0, success)
}

/// Dijkstra over dense node ids `0..n`: distances and parents from `start` to every node
/// (`u64::MAX` / `u32::MAX` where unreachable).
pub fn dijkstra_all<FS, I>(n: usize, start: u32, mut successors: FS) -> (Vec<u64>, Vec<u32>)
where
    FS: FnMut(u32) -> I,
    I: IntoIterator<Item = (u32, u64)>,
{
    let mut dist = vec![u64::MAX; n];
    let mut parent = vec![u32::MAX; n];
    if (start as usize) >= n {
        return (dist, parent);
    }
    let mut open = BinaryHeap::new();
    dist[start as usize] = 0;
    open.push(Reverse((0u64, start)));
    while let Some(Reverse((d, u))) = open.pop() {
        if d > dist[u as usize] {
            continue;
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
    (dist, parent)
}

/// The path from the search root to `target` in a parent array of [`dijkstra_all`].
pub fn path_to(parent: &[u32], start: u32, target: u32) -> Vec<u32> {
    let mut path = vec![target];
    let mut n = target;
    while n != start {
        n = parent[n as usize];
        if n == u32::MAX {
            return Vec::new();
        }
        path.push(n);
    }
    path.reverse();
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-checked weighted graph: 0 -1- 1 -1- 2, 0 -5- 2, 2 -1- 3.
    fn succ(n: u32) -> Vec<(u32, u64)> {
        match n {
            0 => vec![(1, 1), (2, 5)],
            1 => vec![(0, 1), (2, 1)],
            2 => vec![(0, 5), (1, 1), (3, 1)],
            3 => vec![(2, 1)],
            _ => vec![],
        }
    }

    #[test]
    fn dijkstra_finds_the_cheap_detour() {
        let (p, c) = dijkstra(0u32, succ, |n| n == 3).unwrap();
        assert_eq!(p, vec![0, 1, 2, 3]);
        assert_eq!(c, 3);
        assert!(dijkstra(0u32, succ, |n| n == 9).is_none());
        let (d, par) = dijkstra_all(5, 0, succ);
        assert_eq!(d, vec![0, 1, 2, 3, u64::MAX]);
        assert_eq!(path_to(&par, 0, 3), vec![0, 1, 2, 3]);
        assert!(path_to(&par, 0, 4).is_empty());
    }

    #[test]
    fn astar_on_a_grid_matches_manhattan_distance() {
        let succ = |(x, y): (i32, i32)| {
            [(1, 0), (-1, 0), (0, 1), (0, -1)]
                .into_iter()
                .map(move |(dx, dy)| ((x + dx, y + dy), 1u64))
                .filter(|&((x, y), _)| {
                    (0..10).contains(&x) && (0..10).contains(&y) && !(x == 5 && y < 8)
                })
        };
        let goal = (9, 0);
        let h = |(x, y): (i32, i32)| ((goal.0 - x).abs() + (goal.1 - y).abs()) as u64;
        let (p, c) = astar((0, 0), succ, h, |n| n == goal).unwrap();
        // Around the wall x = 5, y < 8: down to y = 8 and back up.
        assert_eq!(c, 9 + 16);
        assert_eq!(p.len() as u64, c + 1);
    }
}
