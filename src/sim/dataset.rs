//! Training data for the layout predictor: exploration episodes (nearest and utility planners,
//! seeded random starts) on many maps, saving the belief each time the explored rate has grown by
//! at least 10 points since the last save, next to the ground truth and the layout class.

use super::load::{LoadError, LoadOptions, MapRef, pick_start, world_from_ref};
use super::{Episode, EpisodeConfig, LayoutKind, SimError};
use crate::map::OccupancyGrid;
use crate::plan::{PlanError, Task, make_planner};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Dataset errors.
#[derive(Debug, Error)]
pub enum DatasetError {
    #[error("map {map}: {source}")]
    Load {
        map: String,
        #[source]
        source: LoadError,
    },
    #[error("map {map}: {source}")]
    Episode {
        map: String,
        #[source]
        source: SimError,
    },
    #[error(transparent)]
    Plan(#[from] PlanError),
}

/// Conditioning class of a layout label: room 0, tunnel 1, outdoor 2; other labels (such as
/// "dungeon", indoor floor plans) are rooms.
pub fn class_of(kind: &str) -> usize {
    match LayoutKind::parse(kind) {
        Some(LayoutKind::Tunnel) => 1,
        Some(LayoutKind::Outdoor) => 2,
        _ => 0,
    }
}

/// One saved belief.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub map: String,
    pub kind: String,
    pub class: usize,
    pub episode: usize,
    pub planner: String,
    pub start: crate::map::Pos,
    pub step: usize,
    pub explored_rate: f64,
    #[serde(skip)]
    pub belief: Option<OccupancyGrid>,
}

/// The planners used in turn: episode `e` of a map uses `PLANNERS[e % 2]`.
pub const PLANNERS: [&str; 2] = ["nearest", "utility"];

/// Derived seed of episode `e` on map `m` (SplitMix64 of the pair, so episodes differ).
pub fn episode_seed(seed: u64, map_index: usize, episode: usize) -> u64 {
    let mut z = seed
        ^ (map_index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (episode as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Runs `episodes` exploration episodes on one map and returns the ground truth and the saved
/// beliefs. Deterministic in (`map`, `map_index`, `seed`).
pub fn snapshots(
    map: &MapRef,
    map_index: usize,
    episodes: usize,
    growth: f64,
    seed: u64,
) -> Result<(OccupancyGrid, Vec<Snapshot>), DatasetError> {
    let world =
        world_from_ref(map, &LoadOptions::default()).map_err(|source| DatasetError::Load {
            map: map.name(),
            source,
        })?;
    let truth = world.grid.clone();
    let mut out = Vec::new();
    for e in 0..episodes {
        let es = episode_seed(seed, map_index, e);
        let mut w = world.clone();
        if let Some(s) = pick_start(&w.grid, es) {
            w.start = s;
        }
        let start = w.start;
        let planner_name = PLANNERS[e % PLANNERS.len()];
        let mut planner = make_planner(planner_name, Task::Explore)?;
        let err = |source| DatasetError::Episode {
            map: map.name(),
            source,
        };
        let mut ep = Episode::new(w, EpisodeConfig::new(Task::Explore)).map_err(err)?;
        let mut last = 0.0;
        loop {
            let rate = ep.explored_rate();
            if rate - last >= growth {
                out.push(Snapshot {
                    map: map.name(),
                    kind: map.kind(),
                    class: class_of(&map.kind()),
                    episode: e,
                    planner: planner_name.to_string(),
                    start,
                    step: ep.steps(),
                    explored_rate: rate,
                    belief: Some(ep.belief().clone()),
                });
                last = rate;
            }
            if ep.is_done() {
                break;
            }
            let d = planner.plan(&ep.context())?;
            ep.apply(&d).map_err(err)?;
        }
    }
    Ok((truth, out))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Cell;
    use crate::sim::worlds::WorldSpec;

    #[test]
    fn snapshots_grow_by_ten_points_and_are_deterministic() {
        let m = MapRef::Generated(WorldSpec::new(LayoutKind::Tunnel, 5).with_size(120, 120));
        let (truth, a) = snapshots(&m, 0, 2, 0.1, 9).unwrap();
        let (_, b) = snapshots(&m, 0, 2, 0.1, 9).unwrap();
        assert_eq!(a, b);
        assert!(a.len() >= 4);
        assert!(a.iter().any(|s| s.episode == 1 && s.planner == "utility"));
        for w in a.windows(2) {
            if w[0].episode == w[1].episode {
                assert!(w[1].explored_rate - w[0].explored_rate >= 0.1);
            }
        }
        // Beliefs agree with the truth wherever they are known.
        for s in &a {
            let bel = s.belief.as_ref().unwrap();
            for (k, t) in bel.cells().iter().zip(truth.cells()) {
                assert!(*k == Cell::Unknown || k == t);
            }
        }
        assert_eq!(class_of("dungeon"), 0);
        assert_eq!(class_of("outdoor"), 2);
    }
}
