//! Invariant and shape tests of the procedural worlds, plus an ignored picture dump for eyeballing.

use super::common::{Raster, bfs4, edt_sq, label4};
use super::*;

/// Sizes every invariant is checked at.
const SIZES: [(usize, usize); 3] = [(250, 250), (120, 300), (640, 480)];

fn raster(w: &World) -> Raster {
    Raster {
        w: w.grid.width() as i32,
        h: w.grid.height() as i32,
        v: w.grid.cells().iter().map(|&c| c == Cell::Free).collect(),
    }
}

/// Shape statistics of a world.
#[derive(Debug)]
struct Stats {
    free_fraction: f64,
    /// Mean distance (cells) from a free cell to the nearest occupied one.
    mean_clearance: f64,
    /// Fraction of wall-face cells that lie on straight axis-aligned faces of >= 8 cells.
    straight: f64,
    /// Occupied 4-components not touching the map's border (obstacles or walls ringed by free
    /// space, i.e. loops of the free space).
    islands: usize,
    /// Fraction of free cells more than 5 cells from any wall.
    wide: f64,
}

fn stats(w: &World) -> Stats {
    let r = raster(w);
    let d = edt_sq(&r);
    let free: Vec<usize> = (0..r.v.len()).filter(|&i| r.v[i]).collect();
    let mean_clearance = free.iter().map(|&i| d[i].sqrt()).sum::<f64>() / free.len() as f64;
    // Wall faces: occupied cells with a free 4-neighbour on a given side; runs along the face.
    let (mut faces, mut straight) = (0usize, 0usize);
    for (dx, dy) in [(0, 1), (0, -1), (1, 0), (-1, 0)] {
        let along_x = dx == 0;
        let (outer, inner) = if along_x { (r.h, r.w) } else { (r.w, r.h) };
        for o in 0..outer {
            let mut run = 0usize;
            for k in 0..=inner {
                let (x, y) = if along_x { (k, o) } else { (o, k) };
                let face = k < inner && !r.get(x, y) && r.get(x + dx, y + dy);
                if face {
                    run += 1;
                    faces += 1;
                } else {
                    if run >= 8 {
                        straight += run;
                    }
                    run = 0;
                }
            }
        }
    }
    let inverse = Raster {
        w: r.w,
        h: r.h,
        v: r.v.iter().map(|&f| !f).collect(),
    };
    let (labels, sizes) = label4(&inverse);
    let islands = sizes.len() - 2; // label 0 (free cells) and the border-connected rock
    assert_eq!(
        labels[0], 1,
        "the border belongs to the first occupied component"
    );
    let wide = free.iter().filter(|&&i| d[i] > 25.0).count() as f64 / free.len() as f64;
    Stats {
        free_fraction: free.len() as f64 / r.v.len() as f64,
        mean_clearance,
        straight: straight as f64 / faces.max(1) as f64,
        islands,
        wide,
    }
}

fn make(kind: LayoutKind, seed: u64, w: usize, h: usize) -> World {
    generate(&WorldSpec::new(kind, seed).with_size(w, h)).expect("world generates")
}

/// Checks every structural invariant of one world.
fn check_invariants(world: &World, spec: &WorldSpec) {
    let g = &world.grid;
    let tag = format!("{} {}x{}", world.name, spec.width, spec.height);
    assert_eq!((g.width(), g.height()), (spec.width, spec.height), "{tag}");
    assert_eq!(g.resolution(), 0.4);
    assert_eq!(g.origin(), [0.0, 0.0]);
    assert_eq!(world.name, format!("{}_{}", spec.kind.name(), spec.seed));
    assert_eq!(world.kind, spec.kind.name());
    assert_eq!(g.count(Cell::Unknown), 0, "{tag}");
    // No slits: free space is unchanged by an opening with the slit kernel.
    let free = crate::map::morph::Mask::from_fn(g.width(), g.height(), |p| g.at(p) == Cell::Free);
    assert_eq!(
        crate::map::morph::open(&free, 5),
        free,
        "{tag}: a slit narrower than 5 cells"
    );
    let (w, h) = (g.width() as i32, g.height() as i32);
    for x in 0..w {
        assert_eq!(g.at(Pos::new(x, 0)), Cell::Occupied, "{tag}");
        assert_eq!(g.at(Pos::new(x, h - 1)), Cell::Occupied, "{tag}");
    }
    for y in 0..h {
        assert_eq!(g.at(Pos::new(0, y)), Cell::Occupied, "{tag}");
        assert_eq!(g.at(Pos::new(w - 1, y)), Cell::Occupied, "{tag}");
    }
    let r = raster(world);
    let clear = edt_sq(&r);
    let s = g.index(world.start);
    assert!(g.is_free(world.start), "{tag}: start free");
    assert!(
        clear[s] >= 9.0,
        "{tag}: start clearance {}",
        clear[s].sqrt()
    );
    let (labels, sizes) = label4(&r);
    assert_eq!(sizes.len(), 2, "{tag}: exactly one free component");
    assert_eq!(labels[s], 1);
    let frac = sizes[1] as f64 / r.v.len() as f64;
    assert!(
        frac >= spec.min_free_fraction(),
        "{tag}: free fraction {frac}"
    );
    match world.goal {
        None => assert!(!spec.with_goal),
        Some(goal) => {
            assert!(spec.with_goal);
            let gi = g.index(goal);
            assert!(g.is_free(goal), "{tag}: goal free");
            assert!(clear[gi] >= 4.0, "{tag}: goal clearance");
            let d = bfs4(&r, s);
            let far = *d.iter().max().unwrap();
            assert!(
                d[gi] > 0 && d[gi] as f64 >= 0.4 * far as f64,
                "{tag}: goal {} of {far}",
                d[gi]
            );
        }
    }
}

#[test]
fn invariants_hold_for_all_kinds_sizes_and_seeds() {
    for kind in LayoutKind::ALL {
        for &(w, h) in &SIZES {
            let seeds: &[u64] = if w * h > 100_000 {
                &[0, 7]
            } else {
                &[0, 1, 2, 3, 42]
            };
            for &seed in seeds {
                let spec = WorldSpec::new(kind, seed).with_size(w, h);
                let world = generate(&spec).unwrap();
                check_invariants(&world, &spec);
            }
        }
    }
}

#[test]
fn small_and_odd_sizes_work() {
    for kind in LayoutKind::ALL {
        for (w, h) in [(40, 40), (41, 57), (400, 200), (60, 200)] {
            for seed in [3u64, 11] {
                let spec = WorldSpec::new(kind, seed).with_size(w, h);
                let world = generate(&spec).unwrap_or_else(|e| panic!("{kind} {w}x{h}: {e}"));
                check_invariants(&world, &spec);
            }
        }
    }
}

#[test]
fn same_spec_same_world_and_seeds_differ() {
    for kind in LayoutKind::ALL {
        for &(w, h) in &SIZES[..2] {
            let a = make(kind, 5, w, h);
            let b = make(kind, 5, w, h);
            assert_eq!(a.grid.cells(), b.grid.cells());
            assert_eq!((a.start, a.goal), (b.start, b.goal));
            let c = make(kind, 6, w, h);
            let diff = a
                .grid
                .cells()
                .iter()
                .zip(c.grid.cells())
                .filter(|(x, y)| x != y)
                .count();
            assert!(
                diff > a.grid.cells().len() / 50,
                "{kind}: seeds 5 and 6 differ in {diff} cells"
            );
        }
    }
}

#[test]
fn goal_is_optional_and_does_not_change_the_map() {
    for kind in LayoutKind::ALL {
        let spec = WorldSpec::new(kind, 9);
        let with = generate(&spec).unwrap();
        let without = generate(&spec.without_goal()).unwrap();
        assert!(with.goal.is_some());
        assert_eq!(without.goal, None);
        assert_eq!(with.grid.cells(), without.grid.cells());
        assert_eq!(with.start, without.start);
    }
}

#[test]
fn bad_sizes_are_rejected() {
    for kind in LayoutKind::ALL {
        for (w, h) in [(39, 100), (100, 39), (0, 0), (10, 10)] {
            let e = generate(&WorldSpec::new(kind, 1).with_size(w, h)).unwrap_err();
            assert!(matches!(e, WorldError::TooSmall { .. }), "{e}");
        }
        let e = generate(&WorldSpec::new(kind, 1).with_size(1 << 14, 1 << 14)).unwrap_err();
        assert!(matches!(e, WorldError::TooLarge { .. }), "{e}");
        let e = generate(&WorldSpec::new(kind, 1).with_size(usize::MAX, 2 << 10)).unwrap_err();
        assert!(matches!(e, WorldError::TooLarge { .. }), "{e}");
    }
}

#[test]
fn kinds_differ_from_each_other() {
    let a = make(LayoutKind::Room, 1, 250, 250);
    let b = make(LayoutKind::Tunnel, 1, 250, 250);
    let c = make(LayoutKind::Outdoor, 1, 250, 250);
    assert_ne!(a.grid.cells(), b.grid.cells());
    assert_ne!(b.grid.cells(), c.grid.cells());
}

/// Worlds of one kind over several seeds and sizes, with their statistics.
fn sample(kind: LayoutKind) -> Vec<(String, Stats)> {
    let mut out = Vec::new();
    for (&(w, h), seeds) in SIZES.iter().zip([0u64..6, 10..13, 20..21]) {
        for seed in seeds {
            let world = make(kind, seed, w, h);
            out.push((format!("{} {w}x{h}", world.name), stats(&world)));
        }
    }
    out
}

#[test]
fn room_worlds_look_like_floor_plans() {
    for (tag, s) in sample(LayoutKind::Room) {
        assert!((0.5..=0.9).contains(&s.free_fraction), "{tag}: {s:?}");
        // Rooms: wider than corridors, narrower than open ground.
        assert!((3.5..=8.0).contains(&s.mean_clearance), "{tag}: {s:?}");
        // Walls are long straight axis-aligned runs.
        assert!(s.straight >= 0.7, "{tag}: {s:?}");
        assert!((0.1..=0.7).contains(&s.wide), "{tag}: {s:?}");
    }
}

#[test]
fn tunnel_worlds_look_like_tunnels() {
    for (tag, s) in sample(LayoutKind::Tunnel) {
        assert!((0.09..=0.35).contains(&s.free_fraction), "{tag}: {s:?}");
        // Corridor-like: free cells are close to a wall, almost none far from one.
        assert!(s.mean_clearance <= 5.0, "{tag}: {s:?}");
        assert!(s.wide <= 0.5, "{tag}: {s:?}");
        // Bending corridors: few long straight axis-aligned wall runs.
        assert!(s.straight <= 0.35, "{tag}: {s:?}");
    }
    let samples = sample(LayoutKind::Tunnel);
    let loops = samples.iter().filter(|(_, s)| s.islands >= 1).count();
    assert!(
        2 * loops >= samples.len(),
        "only {loops} of {} tunnel maps have a loop",
        samples.len()
    );
}

#[test]
fn outdoor_worlds_look_like_open_ground() {
    for (tag, s) in sample(LayoutKind::Outdoor) {
        assert!((0.7..=0.97).contains(&s.free_fraction), "{tag}: {s:?}");
        assert!(s.mean_clearance >= 4.0, "{tag}: {s:?}");
        assert!(s.wide >= 0.25, "{tag}: {s:?}");
        // Buildings and walls give straight faces, trees round ones.
        assert!((0.25..=0.85).contains(&s.straight), "{tag}: {s:?}");
        // Many free-standing obstacles.
        assert!(s.islands >= 30, "{tag}: {s:?}");
    }
}

#[test]
fn first_attempt_usually_succeeds_and_small_maps_work() {
    for kind in LayoutKind::ALL {
        let retried = (0..30)
            .filter(|&seed| generate_counted(&WorldSpec::new(kind, seed)).unwrap().1 > 0)
            .count();
        assert!(retried <= 1, "{kind}: {retried} of 30 seeds needed a retry");
        for seed in 0..25 {
            for (w, h) in [(40, 40), (40, 90), (55, 41)] {
                let spec = WorldSpec::new(kind, seed).with_size(w, h);
                let world =
                    generate(&spec).unwrap_or_else(|e| panic!("{kind} {w}x{h} seed {seed}: {e}"));
                check_invariants(&world, &spec);
            }
        }
    }
}

#[test]
fn generation_is_fast() {
    // Loose bound (debug builds, busy machines); release is a few ms for 250 x 250.
    for kind in LayoutKind::ALL {
        let t = std::time::Instant::now();
        for seed in 0..5 {
            make(kind, seed, 250, 250);
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / 5.0;
        assert!(ms < 250.0, "{kind}: {ms:.1} ms per 250x250 world");
    }
}

/// Prints the shape statistics of many worlds (calibration aid: `-- --ignored --nocapture`).
#[test]
#[ignore]
fn print_stats() {
    for kind in LayoutKind::ALL {
        for &(w, h) in &SIZES {
            let mut v = Vec::new();
            for seed in 0..12 {
                let t = std::time::Instant::now();
                let (world, attempt) =
                    generate_counted(&WorldSpec::new(kind, seed).with_size(w, h)).unwrap();
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let s = stats(&world);
                v.push([
                    s.free_fraction,
                    s.mean_clearance,
                    s.straight,
                    ms,
                    s.islands as f64,
                    s.wide,
                    attempt as f64,
                ]);
            }
            let col = |k: usize| {
                let xs: Vec<f64> = v.iter().map(|t| t[k]).collect();
                let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                let mean = xs.iter().sum::<f64>() / xs.len() as f64;
                format!("{lo:.3}..{hi:.3} (mean {mean:.3})")
            };
            println!(
                "{kind:8} {w}x{h}: free {} clear {} straight {} ms {} islands {} wide {} attempt {}",
                col(0),
                col(1),
                col(2),
                col(3),
                col(4),
                col(5),
                col(6)
            );
        }
    }
}

/// Writes contact sheets of worlds to /tmp/cogniplan_worlds (`-- --ignored`).
#[test]
#[ignore]
fn dump_pictures() {
    let dir = std::path::Path::new("/tmp/cogniplan_worlds");
    std::fs::create_dir_all(dir).unwrap();
    for kind in LayoutKind::ALL {
        for &(w, h, n, first) in &[
            (250usize, 250usize, 6u64, 0u64),
            (640, 480, 2, 100),
            (120, 300, 4, 200),
            (40, 40, 6, 300),
        ] {
            let cols = 3.min(n as usize);
            let rows = (n as usize).div_ceil(cols);
            let (sw, sh) = (cols * (w + 4), rows * (h + 4));
            let mut img = image::GrayImage::from_pixel(sw as u32, sh as u32, image::Luma([90]));
            for k in 0..n {
                let world = make(kind, first + k, w, h);
                let (ox, oy) = ((k as usize % cols) * (w + 4), (k as usize / cols) * (h + 4));
                for p in world.grid.positions() {
                    let v = if world.grid.at(p) == Cell::Free {
                        255
                    } else {
                        0
                    };
                    img.put_pixel(
                        (ox + p.x as usize) as u32,
                        (oy + p.y as usize) as u32,
                        image::Luma([v]),
                    );
                }
                for (c, val) in [(Some(world.start), 140u8), (world.goal, 60)] {
                    let Some(c) = c else { continue };
                    for dy in -2..=2 {
                        for dx in -2..=2 {
                            let q = Pos::new(c.x + dx, c.y + dy);
                            if world.grid.contains(q) {
                                img.put_pixel(
                                    (ox + q.x as usize) as u32,
                                    (oy + q.y as usize) as u32,
                                    image::Luma([val]),
                                );
                            }
                        }
                    }
                }
            }
            img.save(dir.join(format!("{kind}_{w}x{h}.png"))).unwrap();
        }
        // Single maps at 3x for detail.
        for seed in [0u64, 1] {
            let world = make(kind, seed, 250, 250);
            let k = 3;
            let img = image::GrayImage::from_fn(250 * k, 250 * k, |x, y| {
                let p = Pos::new((x / k) as i32, (y / k) as i32);
                image::Luma([if world.grid.at(p) == Cell::Free {
                    255
                } else {
                    0
                }])
            });
            img.save(dir.join(format!("{kind}_{seed}_x3.png"))).unwrap();
        }
    }
}
