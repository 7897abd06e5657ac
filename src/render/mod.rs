//! Pictures: maps, beliefs, graphs and trajectories as RGB images (PNG), run animations (GIF) and
//! exploration-progress plots.

pub mod plot;

use crate::graph::BeliefGraph;
use crate::map::{Cell, OccupancyGrid, Pos};
use crate::sim::Episode;
use image::{Rgb, RgbImage};
use std::path::Path;
use thiserror::Error;

/// Rendering errors.
#[derive(Debug, Error)]
pub enum RenderError {
    #[error("cannot write {path}: {reason}")]
    Write { path: String, reason: String },
    #[error("plot failed: {0}")]
    Plot(String),
}

pub const FREE: Rgb<u8> = Rgb([245, 245, 240]);
pub const OCCUPIED: Rgb<u8> = Rgb([40, 40, 48]);
pub const UNKNOWN: Rgb<u8> = Rgb([150, 150, 158]);
pub const TRAJ: Rgb<u8> = Rgb([220, 40, 40]);
pub const START: Rgb<u8> = Rgb([30, 170, 60]);
pub const GOAL: Rgb<u8> = Rgb([30, 90, 230]);
pub const EDGE: Rgb<u8> = Rgb([150, 190, 230]);
pub const NODE: Rgb<u8> = Rgb([60, 110, 200]);
pub const UTIL: Rgb<u8> = Rgb([250, 160, 20]);
pub const PATH: Rgb<u8> = Rgb([200, 40, 200]);
pub const FRONTIER: Rgb<u8> = Rgb([255, 60, 0]);

/// A canvas holding a grid drawn at an integer scale.
pub struct Canvas {
    pub img: RgbImage,
    pub scale: u32,
    pub ox: u32,
}

impl Canvas {
    /// Draws `grid` at `scale` pixels per cell.
    pub fn of_grid(grid: &OccupancyGrid, scale: u32) -> Canvas {
        let s = scale.max(1);
        let mut img = RgbImage::new(grid.width() as u32 * s, grid.height() as u32 * s);
        for (x, y, px) in img.enumerate_pixels_mut() {
            let p = Pos::new((x / s) as i32, (y / s) as i32);
            *px = match grid.at(p) {
                Cell::Free => FREE,
                Cell::Occupied => OCCUPIED,
                Cell::Unknown => UNKNOWN,
            };
        }
        Canvas {
            img,
            scale: s,
            ox: 0,
        }
    }

    fn center(&self, p: Pos) -> (i64, i64) {
        let s = self.scale as i64;
        (
            p.x as i64 * s + s / 2 + self.ox as i64,
            p.y as i64 * s + s / 2,
        )
    }

    fn put(&mut self, x: i64, y: i64, c: Rgb<u8>) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, c);
        }
    }

    /// A straight line between two cell centres.
    pub fn line(&mut self, a: Pos, b: Pos, c: Rgb<u8>) {
        let (x0, y0) = self.center(a);
        let (x1, y1) = self.center(b);
        let n = (x1 - x0).abs().max((y1 - y0).abs()).max(1);
        for i in 0..=n {
            let x = x0 + (x1 - x0) * i / n;
            let y = y0 + (y1 - y0) * i / n;
            self.put(x, y, c);
        }
    }

    /// A filled disc of radius `r` pixels at a cell centre.
    pub fn disc(&mut self, p: Pos, r: i64, c: Rgb<u8>) {
        let (cx, cy) = self.center(p);
        for dy in -r..=r {
            for dx in -r..=r {
                if dx * dx + dy * dy <= r * r {
                    self.put(cx + dx, cy + dy, c);
                }
            }
        }
    }

    /// A polyline through cell centres.
    pub fn polyline(&mut self, pts: &[Pos], c: Rgb<u8>) {
        for w in pts.windows(2) {
            self.line(w[0], w[1], c);
        }
    }

    /// The belief graph: edges, nodes, and nodes with utility highlighted.
    pub fn graph(&mut self, g: &BeliefGraph) {
        for n in g.nodes() {
            for m in n.neighbours() {
                self.line(n.cell, g.node(m).cell, EDGE);
            }
        }
        let r = (self.scale as i64).max(1);
        for n in g.nodes() {
            self.disc(n.cell, r, if n.gain() > 0 { UTIL } else { NODE });
        }
        for &f in g.global_frontiers() {
            self.disc(f, (r / 2).max(1), FRONTIER);
        }
    }
}

/// Scale that makes the longer side about `target` pixels (at least 1).
pub fn auto_scale(grid: &OccupancyGrid, target: u32) -> u32 {
    (target / grid.width().max(grid.height()) as u32).clamp(1, 8)
}

/// Side-by-side panels: ground truth with the trajectory | belief with graph, trajectory, path.
pub fn run_panels(ep: &Episode, path: &[Pos]) -> RgbImage {
    let truth = &ep.world().grid;
    let s = auto_scale(truth, 500);
    let r = 2 * s as i64;
    let mut left = Canvas::of_grid(truth, s);
    left.polyline(ep.trajectory(), TRAJ);
    let mut right = Canvas::of_grid(ep.belief(), s);
    if let Some(g) = ep.graph() {
        right.graph(g);
    }
    right.polyline(path, PATH);
    right.polyline(ep.trajectory(), TRAJ);
    for c in [&mut left, &mut right] {
        c.disc(ep.world().start, r, START);
        if let Some(goal) = ep.goal() {
            c.disc(goal, r, GOAL);
        }
        c.disc(ep.robot(), r, TRAJ);
    }
    let gap = 8;
    let (w, h) = (left.img.width(), left.img.height());
    let mut out = RgbImage::from_pixel(2 * w + gap, h, Rgb([255, 255, 255]));
    image::imageops::replace(&mut out, &left.img, 0, 0);
    image::imageops::replace(&mut out, &right.img, (w + gap) as i64, 0);
    out
}

/// One animation frame: the belief with graph, trajectory and robot.
pub fn frame(ep: &Episode, scale: u32) -> RgbImage {
    let mut c = Canvas::of_grid(ep.belief(), scale);
    if let Some(g) = ep.graph() {
        c.graph(g);
    }
    c.polyline(ep.trajectory(), TRAJ);
    let r = 2 * scale as i64;
    c.disc(ep.world().start, r, START);
    if let Some(goal) = ep.goal() {
        c.disc(goal, r, GOAL);
    }
    c.disc(ep.robot(), r, TRAJ);
    c.img
}

/// Writes an RGB image as PNG.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<(), RenderError> {
    img.save_with_format(path, image::ImageFormat::Png)
        .map_err(|e| RenderError::Write {
            path: path.display().to_string(),
            reason: e.to_string(),
        })
}

/// Writes frames as a looping GIF, `delay_ms` per frame.
pub fn save_gif(frames: Vec<RgbImage>, path: &Path, delay_ms: u32) -> Result<(), RenderError> {
    use image::codecs::gif::{GifEncoder, Repeat};
    use image::{Delay, Frame};
    let err = |e: &dyn std::fmt::Display| RenderError::Write {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let f = std::fs::File::create(path).map_err(|e| err(&e))?;
    let mut enc = GifEncoder::new_with_speed(std::io::BufWriter::new(f), 20);
    enc.set_repeat(Repeat::Infinite).map_err(|e| err(&e))?;
    for img in frames {
        let rgba = image::DynamicImage::ImageRgb8(img).into_rgba8();
        let fr = Frame::from_parts(rgba, 0, 0, Delay::from_numer_denom_ms(delay_ms, 1));
        enc.encode_frame(fr).map_err(|e| err(&e))?;
    }
    Ok(())
}
