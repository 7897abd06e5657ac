//! Outdoor scenes: open ground inside a 1-cell boundary wall, with buildings (plain, L-shaped or
//! rotated rectangles, 4–20 m), straight and L-shaped walls, small objects (cars, containers, rocks),
//! and round trees (alone or in groves). Every obstacle keeps a clear gap (2–5 cells) to the ones
//! placed before it and to the boundary, so no area is sealed off.

use super::common::{
    P2, Raster, Shape, WorldRng, add, chance, normalize, perp, rf, ri, scale, unit_vec,
};

/// Obstacles per 10,000 cells are scaled by this area unit.
const AREA_UNIT: f64 = 10_000.0;
/// Placement attempts per obstacle.
const TRIES: usize = 25;

/// Free ground plus the "no new obstacle here" zone (existing obstacles grown by their gap).
struct Scene {
    ground: Raster,
    zone: Raster,
}

impl Scene {
    /// Places the obstacle made of `parts` when none of its cells is in the zone; grows the zone by
    /// `gap` around it. Returns whether it was placed.
    fn place(&mut self, parts: &[Shape], gap: f64) -> bool {
        let (w, h) = (self.ground.w, self.ground.h);
        if parts.iter().any(|s| !s.within(w, h, 1) || self.zone.any(s)) {
            return false;
        }
        for s in parts {
            self.ground.draw(s, false);
            self.zone.draw(&s.dilated(gap), true);
        }
        true
    }
}

/// Draws an outdoor scene on a `w` x `h` grid (`true` = free).
pub(super) fn generate(w: i32, h: i32, rng: &mut WorldRng) -> Raster {
    let mut ground = Raster::new(w, h, true);
    ground.border(1, false);
    let mut zone = Raster::new(w, h, false);
    zone.border(4, true);
    let mut s = Scene { ground, zone };
    let units = (w as f64) * (h as f64) / AREA_UNIT;
    let (fw, fh) = (w as f64, h as f64);
    let rand_pt = |rng: &mut WorldRng| [rf(rng, 2.0, fw - 2.0), rf(rng, 2.0, fh - 2.0)];

    // Per-map mix: from open parkland to built-up blocks.
    let urban = rf(rng, 0.0, 1.0);
    let n_buildings = (units * rf(rng, 0.8, 1.5 + 3.0 * urban)).round() as usize;
    let n_walls = (units * rf(rng, 0.5, 3.0)).round() as usize;
    let n_small = (units * rf(rng, 1.0, 5.0)).round() as usize;
    let n_groves = (units * rf(rng, 0.2, 1.6 - urban)).round() as usize;
    let n_trees = (units * rf(rng, 3.0, 16.0 - 8.0 * urban)).round() as usize;

    // Buildings first (largest), then walls, small objects, groves and lone trees.
    for _ in 0..n_buildings {
        for _ in 0..TRIES {
            let c = rand_pt(rng);
            let parts = building(rng, c);
            let gap = rf(rng, 3.0, 5.0);
            if s.place(&parts, gap) {
                break;
            }
        }
    }
    for _ in 0..n_walls {
        for _ in 0..TRIES {
            let c = rand_pt(rng);
            let parts = wall(rng, c);
            if s.place(&parts, 3.0) {
                break;
            }
        }
    }
    for _ in 0..n_small {
        for _ in 0..TRIES {
            let c = rand_pt(rng);
            let part = if chance(rng, 0.6) {
                let e = if chance(rng, 0.7) {
                    axis(rng)
                } else {
                    unit_vec(rng)
                };
                Shape::Oriented {
                    c,
                    e,
                    hl: rf(rng, 2.0, 4.0),
                    hw: rf(rng, 1.0, 2.0),
                }
            } else {
                Shape::Disc {
                    c,
                    r: rf(rng, 1.5, 2.5),
                }
            };
            if s.place(&[part], 3.0) {
                break;
            }
        }
    }
    for _ in 0..n_groves {
        let centre = rand_pt(rng);
        let radius = rf(rng, 12.0, 40.0);
        let n = (radius * radius / rf(rng, 18.0, 45.0)) as usize;
        for _ in 0..n {
            let c = add(centre, scale(unit_vec(rng), radius * rf(rng, 0.0, 1.0)));
            let r = rf(rng, 1.0, 3.0);
            s.place(&[Shape::Disc { c, r }], 2.0);
        }
    }
    for _ in 0..n_trees {
        for _ in 0..TRIES {
            let c = rand_pt(rng);
            if s.place(
                &[Shape::Disc {
                    c,
                    r: rf(rng, 1.0, 3.0),
                }],
                2.0,
            ) {
                break;
            }
        }
    }
    s.ground
}

/// A random axis direction (+x or +y).
fn axis(rng: &mut WorldRng) -> P2 {
    if chance(rng, 0.5) {
        [1.0, 0.0]
    } else {
        [0.0, 1.0]
    }
}

/// A side length (cells) between `lo` and `hi`, biased toward small.
fn side(rng: &mut WorldRng, lo: f64, hi: f64) -> f64 {
    let u = rf(rng, 0.0, 1.0) * rf(rng, 0.0, 1.0);
    lo + (hi - lo) * u.sqrt() * rf(rng, 0.6, 1.0)
}

/// A building near `c`: a plain rectangle, an L of two rectangles, or a rotated rectangle.
fn building(rng: &mut WorldRng, c: P2) -> Vec<Shape> {
    let (bw, bh) = (side(rng, 10.0, 50.0) as i32, side(rng, 10.0, 50.0) as i32);
    let (x0, y0) = (c[0] as i32 - bw / 2, c[1] as i32 - bh / 2);
    let main = Shape::Rect {
        x0,
        y0,
        x1: x0 + bw,
        y1: y0 + bh,
    };
    let u = rf(rng, 0.0, 1.0);
    if u < 0.55 {
        vec![main]
    } else if u < 0.82 {
        // An L: a wing of the same depth sticking out of one corner.
        let ww = ri(rng, 8, (bw * 2 / 3).max(8));
        let wl = ri(rng, 8, 30);
        let wing = match ri(rng, 0, 3) {
            0 => Shape::Rect {
                x0,
                y0: y0 + bh,
                x1: x0 + ww,
                y1: y0 + bh + wl,
            },
            1 => Shape::Rect {
                x0: x0 + bw - ww,
                y0: y0 - wl,
                x1: x0 + bw,
                y1: y0,
            },
            2 => Shape::Rect {
                x0: x0 + bw,
                y0,
                x1: x0 + bw + wl,
                y1: y0 + ww.min(bh),
            },
            _ => Shape::Rect {
                x0: x0 - wl,
                y0: y0 + bh - ww.min(bh),
                x1: x0,
                y1: y0 + bh,
            },
        };
        vec![main, wing]
    } else {
        let e = unit_vec(rng);
        vec![Shape::Oriented {
            c,
            e,
            hl: bw as f64 / 2.0,
            hw: bh as f64 / 2.0,
        }]
    }
}

/// A wall from `c`: a straight segment (axis-aligned or at any angle) or an L of two perpendicular
/// segments, 1–2 cells thick, 10–60 cells long.
fn wall(rng: &mut WorldRng, c: P2) -> Vec<Shape> {
    let e = if chance(rng, 0.6) {
        if chance(rng, 0.5) {
            axis(rng)
        } else {
            scale(axis(rng), -1.0)
        }
    } else {
        unit_vec(rng)
    };
    // 0.75 keeps a 45-degree one-cell wall 4-connected (no diagonal leaks); 1.1 is two cells thick.
    let r = if chance(rng, 0.6) { 0.75 } else { 1.1 };
    let l1 = rf(rng, 10.0, 60.0);
    let b = add(c, scale(e, l1));
    let mut parts = vec![Shape::Capsule { a: c, b, r }];
    if chance(rng, 0.4) {
        let side = if chance(rng, 0.5) { 1.0 } else { -1.0 };
        let e2 = normalize(scale(perp(e), side));
        let l2 = rf(rng, 8.0, 40.0);
        parts.push(Shape::Capsule {
            a: b,
            b: add(b, scale(e2, l2)),
            r,
        });
    }
    parts
}

#[cfg(test)]
mod tests {
    use super::super::common::label4;
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn obstacles_never_seal_off_ground() {
        for seed in 0..20 {
            let mut rng = WorldRng::seed_from_u64(seed);
            let (w, h) = if seed % 2 == 0 {
                (250, 250)
            } else {
                (300, 120)
            };
            let c = generate(w, h, &mut rng);
            let (_, sizes) = label4(&c);
            assert_eq!(sizes.len(), 2, "seed {seed}: all ground is one region");
            // The boundary wall is one cell thick: the second ring is open ground.
            for x in 1..w - 1 {
                assert!(c.get(x, 1) && c.get(x, h - 2));
            }
            for y in 1..h - 1 {
                assert!(c.get(1, y) && c.get(w - 2, y));
            }
        }
    }

    #[test]
    fn scenes_hold_all_obstacle_types() {
        let mut rng = WorldRng::seed_from_u64(3);
        let c = generate(400, 400, &mut rng);
        let inverse = Raster {
            w: c.w,
            h: c.h,
            v: c.v.iter().map(|&f| !f).collect(),
        };
        let (_, sizes) = label4(&inverse);
        let obstacles = &sizes[2..];
        // Buildings (>= 100 cells), trees and small things (<= 30 cells), something in between.
        assert!(obstacles.iter().any(|&s| s >= 100));
        assert!(obstacles.iter().filter(|&&s| s <= 30).count() >= 20);
        assert!(obstacles.iter().any(|&s| s > 30 && s < 100));
    }
}
