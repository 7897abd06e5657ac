//! Where worlds come from: map files (PNG/PGM in the dungeon, reference or belief convention; ROS
//! map_server YAML) and generated specs written `generated:KIND[:SEED]`; plus folder listing and
//! start/goal selection for maps that carry no markers.

use super::LayoutKind;
use super::World;
use super::worlds::{WorldError, WorldSpec, generate};
use crate::map::image_codec::{ImageConvention, load_image};
use crate::map::map_server::load_map_server;
use crate::map::morph::{Mask, bfs_distance};
use crate::map::{Cell, DEFAULT_RESOLUTION, MapError, OccupancyGrid, Pos};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors of world loading. Each names the file or spec at fault and what to do.
#[derive(Debug, Error)]
pub enum LoadError {
    #[error(transparent)]
    Map(#[from] MapError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error("{path}: unsupported map file extension (use .png, .pgm, .pbm or a map_server .yaml)")]
    Extension { path: String },
    #[error("{0}: the map has no free cell")]
    NoFreeCell(String),
    #[error("bad map spec '{spec}': {reason}")]
    Spec { spec: String, reason: String },
    #[error("cannot list map folder {path}: {reason}")]
    Folder { path: String, reason: String },
    #[error("map folder {0} holds no map files (.png, .pgm, .yaml)")]
    EmptyFolder(String),
    #[error("--limit must be at least 1 (map set {0})")]
    ZeroLimit(String),
    #[error("map set {set} has {count} maps, all left out by --skip {skip}")]
    AllSkipped {
        set: String,
        count: usize,
        skip: usize,
    },
}

/// One map to run: a generated spec or a file, with its table label.
#[derive(Debug, Clone, PartialEq)]
pub enum MapRef {
    Generated(WorldSpec),
    File { path: PathBuf, kind: String },
}

impl MapRef {
    /// The map's name as used in records (file stem or `kind_seed`).
    pub fn name(&self) -> String {
        match self {
            MapRef::Generated(s) => format!("{}_{}", s.kind, s.seed),
            MapRef::File { path, .. } => path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.display().to_string()),
        }
    }
    /// Whether the map is a generated one from the held-out evaluation range (seed >=
    /// [`EVAL_SEED_BASE`]); map files are never counted as held out.
    pub fn is_held_out(&self) -> bool {
        matches!(self, MapRef::Generated(w) if w.seed >= EVAL_SEED_BASE)
    }
    /// The layout label used to group results.
    pub fn kind(&self) -> String {
        match self {
            MapRef::Generated(s) => s.kind.name().to_string(),
            MapRef::File { kind, .. } => kind.clone(),
        }
    }
}

/// Seeds at or above this are reserved for evaluation maps; training data uses smaller seeds.
pub const EVAL_SEED_BASE: u64 = 1_000_000;

/// Parses `generated:KIND[:SEED]` (one map) into a spec; `KIND` is room, tunnel or outdoor.
pub fn parse_generated_one(s: &str) -> Result<Option<WorldSpec>, LoadError> {
    let Some(rest) = s.strip_prefix("generated:") else {
        return Ok(None);
    };
    let bad = |reason: &str| LoadError::Spec {
        spec: s.to_string(),
        reason: reason.to_string(),
    };
    let mut it = rest.split(':');
    let kind = it
        .next()
        .and_then(LayoutKind::parse)
        .ok_or_else(|| bad("KIND must be room, tunnel or outdoor"))?;
    let seed = match it.next() {
        Some(x) => x
            .parse()
            .map_err(|_| bad("SEED must be a non-negative integer"))?,
        None => EVAL_SEED_BASE,
    };
    if it.next().is_some() {
        return Err(bad("expected generated:KIND[:SEED]"));
    }
    Ok(Some(WorldSpec::new(kind, seed)))
}

/// Expands a bench map set: `generated:KIND:COUNT[:SEED]` (KIND may be `all` for COUNT of each
/// kind; map i gets seed SEED + i, default SEED = [`EVAL_SEED_BASE`]) or a folder of map files.
pub fn expand_map_set(s: &str) -> Result<Vec<MapRef>, LoadError> {
    if let Some(rest) = s.strip_prefix("generated:") {
        let bad = |reason: &str| LoadError::Spec {
            spec: s.to_string(),
            reason: reason.to_string(),
        };
        let parts: Vec<&str> = rest.split(':').collect();
        if !(2..=3).contains(&parts.len()) {
            return Err(bad("expected generated:KIND:COUNT[:SEED]"));
        }
        let kinds: Vec<LayoutKind> = if parts[0].eq_ignore_ascii_case("all") {
            LayoutKind::ALL.to_vec()
        } else {
            vec![
                LayoutKind::parse(parts[0])
                    .ok_or_else(|| bad("KIND must be room, tunnel, outdoor or all"))?,
            ]
        };
        let count: usize = parts[1]
            .parse()
            .map_err(|_| bad("COUNT must be a positive integer"))?;
        if count == 0 {
            return Err(bad("COUNT must be a positive integer"));
        }
        let seed: u64 = match parts.get(2) {
            Some(x) => x
                .parse()
                .map_err(|_| bad("SEED must be a non-negative integer"))?,
            None => EVAL_SEED_BASE,
        };
        if seed.checked_add(count as u64 - 1).is_none() {
            return Err(bad("SEED + COUNT - 1 must fit in 64 bits"));
        }
        let mut out = Vec::new();
        for k in kinds {
            for i in 0..count as u64 {
                out.push(MapRef::Generated(WorldSpec::new(k, seed + i)));
            }
        }
        return Ok(out);
    }
    let dir = Path::new(s);
    let files = list_map_files(dir)?;
    let label = folder_label(dir);
    Ok(files
        .into_iter()
        .map(|path| MapRef::File {
            kind: kind_of_file(&path, &label),
            path,
        })
        .collect())
}

/// The maps of one set that a run takes: the set's maps ([`expand_map_set`]) after its first
/// `skip` ones, at most `limit` of them (`skip 50, limit 50` gives maps 51-100). A skip that
/// leaves no map is an error, not an empty run. Every error names the set (its spec or folder).
pub fn select_maps(s: &str, skip: usize, limit: Option<usize>) -> Result<Vec<MapRef>, LoadError> {
    if limit == Some(0) {
        return Err(LoadError::ZeroLimit(s.to_string()));
    }
    let set = expand_map_set(s)?;
    if set.len() <= skip {
        return Err(LoadError::AllSkipped {
            set: s.to_string(),
            count: set.len(),
            skip,
        });
    }
    Ok(set
        .into_iter()
        .skip(skip)
        .take(limit.unwrap_or(usize::MAX))
        .collect())
}

/// The name of the first map that appears twice in `maps` (records and sample files are named
/// after their map, so a repeated one would be counted twice or overwrite itself).
pub fn repeated_map(maps: &[MapRef]) -> Option<String> {
    let mut seen = std::collections::HashSet::new();
    maps.iter()
        .map(MapRef::name)
        .find(|n| !seen.insert(n.clone()))
}

/// The layout label of a map file: a kind named in its file name, else `fallback`.
fn kind_of_file(path: &Path, fallback: &str) -> String {
    path.file_stem()
        .and_then(|n| LayoutKind::from_name(&n.to_string_lossy()))
        .map(|k| k.name().to_string())
        .unwrap_or_else(|| fallback.to_string())
}

/// Map files of a folder, sorted by name with numbers compared numerically (2.png before 10.png).
pub fn list_map_files(dir: &Path) -> Result<Vec<PathBuf>, LoadError> {
    let rd = std::fs::read_dir(dir).map_err(|e| LoadError::Folder {
        path: dir.display().to_string(),
        reason: e.to_string(),
    })?;
    let mut files: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension().is_some_and(|e| {
                    matches!(
                        e.to_string_lossy().to_ascii_lowercase().as_str(),
                        "png" | "pgm" | "pbm" | "yaml" | "yml"
                    )
                })
        })
        .collect();
    files.sort_by_key(|p| {
        natural_key(
            &p.file_name()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default(),
        )
    });
    if files.is_empty() {
        return Err(LoadError::EmptyFolder(dir.display().to_string()));
    }
    Ok(files)
}

fn natural_key(s: &str) -> Vec<(u8, u64, String)> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut digits = false;
    let flush = |cur: &mut String, digits: bool, out: &mut Vec<(u8, u64, String)>| {
        if !cur.is_empty() {
            if digits {
                out.push((0, cur.parse().unwrap_or(u64::MAX), String::new()));
            } else {
                out.push((1, 0, cur.clone()));
            }
            cur.clear();
        }
    };
    for c in s.chars() {
        let d = c.is_ascii_digit();
        if d != digits {
            flush(&mut cur, digits, &mut out);
            digits = d;
        }
        cur.push(c);
    }
    flush(&mut cur, digits, &mut out);
    out
}

/// The table label of a folder: its name, or its parent's for split folders (train/test/eval/val).
pub fn folder_label(dir: &Path) -> String {
    let canon = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    let name = |p: &Path| p.file_name().map(|s| s.to_string_lossy().into_owned());
    match name(&canon) {
        Some(n) if matches!(n.as_str(), "train" | "test" | "eval" | "val" | "valid") => {
            canon.parent().and_then(name).unwrap_or(n)
        }
        Some(n) => n,
        None => "maps".to_string(),
    }
}

/// Options for turning a map into a world.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Cell size for image files (default 0.4 m).
    pub resolution: Option<f64>,
    /// Start cell overriding the map's marker.
    pub start: Option<Pos>,
    /// Goal cell overriding the map's marker.
    pub goal: Option<Pos>,
    /// Seed for choosing a start / goal when the map has none.
    pub seed: u64,
    /// Choose a goal when the map has none (navigation).
    pub need_goal: bool,
}

/// Loads a map file or a `generated:KIND[:SEED]` spec as a world.
pub fn load_world(spec: &str, opts: &LoadOptions) -> Result<World, LoadError> {
    if let Some(ws) = parse_generated_one(spec)? {
        return world_from_ref(&MapRef::Generated(ws), opts);
    }
    if spec.trim().is_empty() {
        return Err(LoadError::Spec {
            spec: spec.to_string(),
            reason: "no map given: a map file or generated:KIND[:SEED]".into(),
        });
    }
    let path = PathBuf::from(spec);
    if path.is_dir() {
        return Err(LoadError::Spec {
            spec: spec.to_string(),
            reason: "is a folder; give one map file (bench takes folders)".into(),
        });
    }
    let folder = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => folder_label(p),
        _ => "map".to_string(),
    };
    let kind = kind_of_file(&path, &folder);
    world_from_ref(&MapRef::File { path, kind }, opts)
}

/// Builds the world of a map reference.
pub fn world_from_ref(r: &MapRef, opts: &LoadOptions) -> Result<World, LoadError> {
    let mut world = match r {
        MapRef::Generated(spec) => generate(spec)?,
        MapRef::File { path, kind } => {
            let label = path.display().to_string();
            let ext = path
                .extension()
                .map(|e| e.to_string_lossy().to_ascii_lowercase())
                .unwrap_or_default();
            let (grid, start, goal) = match ext.as_str() {
                "png" | "pgm" | "pbm" => {
                    let d = load_image(
                        path,
                        ImageConvention::Auto,
                        opts.resolution.unwrap_or(DEFAULT_RESOLUTION),
                    )?;
                    (d.grid, d.start, d.goal)
                }
                "yaml" | "yml" => (load_map_server(path)?, None, None),
                _ => return Err(LoadError::Extension { path: label }),
            };
            // A ground truth has no unknown cells: unknown counts as occupied.
            let mut grid = grid;
            for c in grid.cells_mut() {
                if *c == Cell::Unknown {
                    *c = Cell::Occupied;
                }
            }
            if grid.count(Cell::Free) == 0 {
                return Err(LoadError::NoFreeCell(label));
            }
            World {
                name: r.name(),
                kind: kind.clone(),
                start: start.unwrap_or(Pos::new(-1, -1)),
                goal,
                grid,
            }
        }
    };
    if let Some(s) = opts.start {
        world.start = s;
    }
    if let Some(g) = opts.goal {
        world.goal = Some(g);
    }
    if !world.grid.contains(world.start) {
        if opts.start.is_some() {
            return Ok(world); // the episode reports the bad start by position
        }
        world.start =
            pick_start(&world.grid, opts.seed).ok_or_else(|| LoadError::NoFreeCell(r.name()))?;
    }
    if opts.need_goal && opts.goal.is_none() && world.grid.is_free(world.start) {
        ensure_reachable_goal(&mut world, opts.seed);
    }
    Ok(world)
}

/// Squared distance from each cell to the nearest occupied cell is at least `r2` (brute force in
/// a small window).
fn has_clearance(g: &OccupancyGrid, p: Pos, r: i32) -> bool {
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r && g.get(Pos::new(p.x + dx, p.y + dy)) != Some(Cell::Free)
            {
                return false;
            }
        }
    }
    true
}

/// A seeded random free start with clearance (2 cells if possible), in the largest 4-connected
/// free region.
pub fn pick_start(g: &OccupancyGrid, seed: u64) -> Option<Pos> {
    let free = Mask::from_fn(g.width(), g.height(), |p| g.at(p) == Cell::Free);
    // Largest component.
    let mut seen = vec![false; free.data.len()];
    let mut best: Option<(usize, Pos)> = None;
    for i in 0..free.data.len() {
        if free.data[i] && !seen[i] {
            let p = g.pos_of(i);
            let comp =
                crate::map::morph::component(&free, p, crate::map::morph::Connectivity::Four);
            let n = comp.count();
            for (j, &b) in comp.data.iter().enumerate() {
                if b {
                    seen[j] = true;
                }
            }
            if best.is_none_or(|(bn, _)| n > bn) {
                best = Some((n, p));
            }
        }
    }
    let (_, seed_cell) = best?;
    let comp =
        crate::map::morph::component(&free, seed_cell, crate::map::morph::Connectivity::Four);
    let cands: Vec<Pos> = g
        .positions()
        .filter(|&p| comp.get(p) && has_clearance(g, p, 2))
        .collect();
    let cands = if cands.is_empty() {
        g.positions().filter(|&p| comp.get(p)).collect()
    } else {
        cands
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (!cands.is_empty()).then(|| cands[rng.gen_range(0..cands.len())])
}

/// Whether a goal can be reached from `start` on the navigation graph of the fully known map
/// (lattice nodes only sit every 3.6 m, so a goal in a small room behind a narrow door may not be).
pub fn goal_reachable(truth: &OccupancyGrid, start: Pos, goal: Pos) -> bool {
    crate::plan::astar::shortest_route_m(truth, start, goal).is_some()
}

/// Keeps the world's goal if it is reachable on the lattice, else picks a reachable one.
pub fn ensure_reachable_goal(world: &mut World, seed: u64) {
    if world
        .goal
        .is_some_and(|g| world.grid.is_free(g) && goal_reachable(&world.grid, world.start, g))
    {
        return;
    }
    world.goal = pick_goal(&world.grid, world.start, seed);
}

/// A seeded random goal reachable from `start` (also on the lattice graph, see
/// [`goal_reachable`]), at least 40% of the largest BFS distance away.
pub fn pick_goal(g: &OccupancyGrid, start: Pos, seed: u64) -> Option<Pos> {
    let free = Mask::from_fn(g.width(), g.height(), |p| g.at(p) == Cell::Free);
    let d = bfs_distance(&free, start);
    let max = d.iter().filter(|&&x| x != u32::MAX).max().copied()?;
    let cands: Vec<Pos> = (0..d.len())
        .filter(|&i| d[i] != u32::MAX && d[i] as f64 >= 0.4 * max as f64)
        .map(|i| g.pos_of(i))
        .filter(|&p| has_clearance(g, p, 1))
        .collect();
    let mut cands = cands;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    while !cands.is_empty() {
        let c = cands.swap_remove(rng.gen_range(0..cands.len()));
        if goal_reachable(g, start, c) {
            return Some(c);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_map_sets() {
        let v = expand_map_set("generated:all:2:7").unwrap();
        assert_eq!(v.len(), 6);
        assert_eq!(v[1].name(), "room_8");
        assert_eq!(v[2].kind(), "tunnel");
        assert!(expand_map_set("generated:castle:2").is_err());
        assert!(expand_map_set("generated:room:0").is_err());
        assert!(expand_map_set("generated:room:x").is_err());
        assert!(matches!(parse_generated_one("generated:room:5"), Ok(Some(s)) if s.seed == 5));
        assert!(parse_generated_one("generated:room:5:6").is_err());
        assert!(matches!(parse_generated_one("maps/a.png"), Ok(None)));
    }

    #[test]
    fn select_maps_skips_then_limits_and_refuses_an_empty_selection() {
        let names = |v: Vec<MapRef>| v.iter().map(MapRef::name).collect::<Vec<_>>();
        let v = select_maps("generated:room:5:10", 2, Some(2)).unwrap();
        assert_eq!(names(v), ["room_12", "room_13"]);
        let v = select_maps("generated:room:5:10", 3, None).unwrap();
        assert_eq!(names(v), ["room_13", "room_14"]);
        let v = select_maps("generated:room:5:10", 0, Some(9)).unwrap();
        assert_eq!(v.len(), 5);
        let e = select_maps("generated:room:5:10", 5, None).unwrap_err();
        assert_eq!(
            e.to_string(),
            "map set generated:room:5:10 has 5 maps, all left out by --skip 5"
        );
        assert!(select_maps("generated:room:0", 0, None).is_err());
    }

    #[test]
    fn held_out_maps_are_generated_ones_from_the_eval_seed_base_up() {
        let v = expand_map_set(&format!("generated:room:2:{}", EVAL_SEED_BASE - 1)).unwrap();
        assert!(!v[0].is_held_out());
        assert!(v[1].is_held_out());
        let file = MapRef::File {
            path: PathBuf::from("maps/1000001.png"),
            kind: "dungeon".into(),
        };
        assert!(!file.is_held_out());
    }

    #[test]
    fn natural_order() {
        let mut v = vec!["10.png", "2.png", "1.png", "img_3.png"];
        v.sort_by_key(|s| natural_key(s));
        assert_eq!(v, vec!["1.png", "2.png", "10.png", "img_3.png"]);
    }
}
