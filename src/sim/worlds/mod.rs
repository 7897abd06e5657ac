//! Seeded procedural ground-truth worlds of three layout families (the CogniPlan map families):
//! indoor floor plans ([`LayoutKind::Room`]), tunnel networks ([`LayoutKind::Tunnel`]) and outdoor
//! scenes with scattered obstacles ([`LayoutKind::Outdoor`]).
//!
//! Every world has resolution 0.4 m, origin [0, 0], only Free/Occupied cells and an occupied
//! outermost ring. Its free space is exactly one 4-connected region (unreachable pockets are filled),
//! the start has clearance >= 3 cells, and the goal (if asked for) has clearance >= 2 and a BFS
//! distance from the start of at least 40% of the farthest reachable cell's. Output depends only on
//! the [`WorldSpec`] (ChaCha8 streams, no platform-dependent maths), so a spec always yields
//! byte-identical cells and the same start and goal.
//!
//! Feature sizes are metric (cells), so larger maps hold more rooms, tunnels and obstacles rather
//! than bigger ones.

mod common;
mod outdoor;
mod room;
mod tunnel;

use crate::map::{Cell, DEFAULT_RESOLUTION, MapError, OccupancyGrid, Pos};
use crate::sim::world::{LayoutKind, World};
use common::{Raster, WorldRng, bfs4, edt_sq, label4, pick};
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

/// Smallest accepted width and height (cells).
pub const MIN_SIZE: usize = 40;
/// Largest accepted number of cells (width x height).
pub const MAX_CELLS: usize = 1 << 26;
/// Side of the square opening kernel that removes slits narrower than this many cells.
const SLIT_KERNEL: usize = 5;
/// Generation attempts (with derived seeds) before giving up.
pub const MAX_ATTEMPTS: u64 = 20;
/// Minimum clearance of the start: squared distance (cells) to the nearest occupied cell.
const START_CLEARANCE2: f64 = 9.0;
/// Minimum clearance of the goal: squared distance (cells) to the nearest occupied cell.
const GOAL_CLEARANCE2: f64 = 4.0;
/// The goal's BFS distance from the start, as a fraction of the largest one.
const GOAL_MIN_FRACTION: f64 = 0.4;

/// What to generate: layout family, size in cells, seed, and whether to pick a goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct WorldSpec {
    /// Layout family.
    pub kind: LayoutKind,
    /// Width in cells (>= [`MIN_SIZE`]).
    pub width: usize,
    /// Height in cells (>= [`MIN_SIZE`]).
    pub height: usize,
    /// Seed of the world; equal specs give identical worlds.
    pub seed: u64,
    /// Whether to choose a navigation goal.
    pub with_goal: bool,
}

impl WorldSpec {
    /// A 250 x 250 world of `kind` with a goal.
    pub fn new(kind: LayoutKind, seed: u64) -> Self {
        WorldSpec {
            kind,
            width: 250,
            height: 250,
            seed,
            with_goal: true,
        }
    }

    /// The same spec with another size (cells).
    pub fn with_size(self, width: usize, height: usize) -> Self {
        WorldSpec {
            width,
            height,
            ..self
        }
    }

    /// The same spec without a goal (start and cells are unchanged unless goal placement was the
    /// reason for a retry, which is rare).
    pub fn without_goal(self) -> Self {
        WorldSpec {
            with_goal: false,
            ..self
        }
    }

    /// The minimum fraction of the map's cells that the start's free region must cover.
    pub fn min_free_fraction(&self) -> f64 {
        match self.kind {
            LayoutKind::Room => 0.25,
            LayoutKind::Tunnel => 0.08,
            LayoutKind::Outdoor => 0.40,
        }
    }
}

/// Why a world could not be generated.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// A side is shorter than [`MIN_SIZE`].
    #[error("world size {width}x{height} is too small: both sides must be at least {min} cells")]
    TooSmall {
        /// Requested width (cells).
        width: usize,
        /// Requested height (cells).
        height: usize,
        /// The smallest accepted side.
        min: usize,
    },
    /// The map has more than [`MAX_CELLS`] cells.
    #[error("world size {width}x{height} is too large: at most {max} cells")]
    TooLarge {
        /// Requested width (cells).
        width: usize,
        /// Requested height (cells).
        height: usize,
        /// The largest accepted cell count.
        max: usize,
    },
    /// No attempt produced enough connected free space with a valid start (and goal).
    #[error(
        "could not generate a usable {kind} world {width}x{height} from seed {seed} in {attempts} \
         attempts (need a connected free region of >= {min_fraction} of the cells with a start of \
         clearance >= 3 and, if asked, a far goal)"
    )]
    NoUsableLayout {
        /// Layout family.
        kind: LayoutKind,
        /// Width (cells).
        width: usize,
        /// Height (cells).
        height: usize,
        /// The spec's seed.
        seed: u64,
        /// Attempts made.
        attempts: u64,
        /// Required free fraction of the start's region.
        min_fraction: f64,
    },
    /// The occupancy grid could not be built.
    #[error(transparent)]
    Grid(#[from] MapError),
}

/// Generates the world described by `spec`.
pub fn generate(spec: &WorldSpec) -> Result<World, WorldError> {
    generate_counted(spec).map(|(world, _)| world)
}

/// [`generate`], also returning the index of the attempt that succeeded (0 = the spec's own seed).
fn generate_counted(spec: &WorldSpec) -> Result<(World, u64), WorldError> {
    let (width, height) = (spec.width, spec.height);
    if width < MIN_SIZE || height < MIN_SIZE {
        return Err(WorldError::TooSmall {
            width,
            height,
            min: MIN_SIZE,
        });
    }
    if width.checked_mul(height).is_none_or(|n| n > MAX_CELLS) {
        return Err(WorldError::TooLarge {
            width,
            height,
            max: MAX_CELLS,
        });
    }
    let (w, h) = (width as i32, height as i32);
    for attempt in 0..MAX_ATTEMPTS {
        let mut rng = WorldRng::seed_from_u64(attempt_seed(spec.seed, attempt));
        let mut layout = match spec.kind {
            LayoutKind::Room => room::generate(w, h, &mut rng),
            LayoutKind::Tunnel => tunnel::generate(w, h, &mut rng),
            LayoutKind::Outdoor => outdoor::generate(w, h, &mut rng),
        };
        layout.border(1, false);
        // Close slits: free space narrower than 5 cells (2 m) becomes wall. Such slits (wall ends
        // that almost meet) connect regions for a flood fill, but no straight lattice edge passes
        // through them, so a robot on the 3.6 m graph could see through them and never get there.
        let free = crate::map::morph::Mask {
            width: layout.w as usize,
            height: layout.h as usize,
            data: std::mem::take(&mut layout.v),
        };
        layout.v = crate::map::morph::open(&free, SLIT_KERNEL).data;
        let Some((start, goal)) = finish(&mut layout, spec, &mut rng) else {
            continue;
        };
        let cells = layout
            .v
            .iter()
            .map(|&f| if f { Cell::Free } else { Cell::Occupied })
            .collect();
        let grid = OccupancyGrid::from_cells(width, height, DEFAULT_RESOLUTION, [0.0, 0.0], cells)?;
        let world = World {
            name: format!("{}_{}", spec.kind, spec.seed),
            kind: spec.kind.name().to_string(),
            grid,
            start,
            goal,
        };
        return Ok((world, attempt));
    }
    Err(WorldError::NoUsableLayout {
        kind: spec.kind,
        width,
        height,
        seed: spec.seed,
        attempts: MAX_ATTEMPTS,
        min_fraction: spec.min_free_fraction(),
    })
}

/// The RNG seed of one attempt: the spec's seed first, then derived ones.
fn attempt_seed(seed: u64, attempt: u64) -> u64 {
    if attempt == 0 {
        seed
    } else {
        splitmix64(seed ^ splitmix64(attempt))
    }
}

/// The SplitMix64 finaliser (a bijective 64-bit mix).
fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Keeps only the largest 4-connected free region, then picks the start (and goal). `None` when the
/// region is too small or no valid start/goal exists.
fn finish(layout: &mut Raster, spec: &WorldSpec, rng: &mut WorldRng) -> Option<(Pos, Option<Pos>)> {
    let (labels, sizes) = label4(layout);
    let (best, &size) = sizes
        .iter()
        .enumerate()
        .skip(1)
        .max_by_key(|&(l, &s)| (s, std::cmp::Reverse(l)))?;
    if (size as f64) < spec.min_free_fraction() * layout.v.len() as f64 {
        return None;
    }
    for (v, &l) in layout.v.iter_mut().zip(&labels) {
        *v = l as usize == best;
    }
    let clear = edt_sq(layout);
    let starts: Vec<usize> = (0..clear.len())
        .filter(|&i| clear[i] >= START_CLEARANCE2)
        .collect();
    if starts.is_empty() {
        return None;
    }
    let s = starts[pick(rng, starts.len())];
    let to_pos = |i: usize| {
        Pos::new(
            (i % layout.w as usize) as i32,
            (i / layout.w as usize) as i32,
        )
    };
    if !spec.with_goal {
        return Some((to_pos(s), None));
    }
    let dist = bfs4(layout, s);
    let far = dist.iter().copied().max().unwrap_or(0);
    let min_d = ((GOAL_MIN_FRACTION * far as f64).ceil() as i32).max(1);
    let goals: Vec<usize> = (0..dist.len())
        .filter(|&i| dist[i] >= min_d && clear[i] >= GOAL_CLEARANCE2)
        .collect();
    if goals.is_empty() {
        return None;
    }
    let g = goals[pick(rng, goals.len())];
    Some((to_pos(s), Some(to_pos(g))))
}

#[cfg(test)]
mod tests;
