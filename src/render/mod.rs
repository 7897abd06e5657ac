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

/// A viridis-like colour for `t` in [0, 1].
pub fn viridis(t: f32) -> Rgb<u8> {
    const STOPS: [[f32; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = t.clamp(0.0, 1.0) * 4.0;
    let i = (t.floor() as usize).min(3);
    let f = t - i as f32;
    let c = |k: usize| (STOPS[i][k] + (STOPS[i + 1][k] - STOPS[i][k]) * f).round() as u8;
    Rgb([c(0), c(1), c(2)])
}

/// The uncertainty map: known free cells light, known occupied dark, unknown cells coloured by
/// P(free), with a labelled colour bar.
pub fn probability_map(
    belief: &OccupancyGrid,
    p_free: &[f32],
    scale: u32,
) -> Result<RgbImage, RenderError> {
    use plotters::prelude::*;
    let s = scale.max(1);
    let (mw, mh) = (belief.width() as u32 * s, belief.height() as u32 * s);
    let bar_w = 110u32;
    let (w, h) = (mw + bar_w, mh.max(220));
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    for y in 0..mh {
        for x in 0..mw {
            let p = Pos::new((x / s) as i32, (y / s) as i32);
            let i = belief.index(p);
            let c = match belief.at(p) {
                Cell::Free => FREE,
                Cell::Occupied => OCCUPIED,
                Cell::Unknown => viridis(p_free[i]),
            };
            img.put_pixel(x, y, c);
        }
    }
    let mut buf = img.into_raw();
    {
        plot::ensure_font_pub();
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let e = |x: &dyn std::fmt::Display| RenderError::Plot(x.to_string());
        let (bx, by, bh) = (mw as i32 + 20, 30i32, (h as i32 - 60).min(300));
        for k in 0..bh {
            let t = 1.0 - k as f32 / (bh - 1).max(1) as f32;
            let c = viridis(t);
            root.draw(&Rectangle::new(
                [(bx, by + k), (bx + 22, by + k + 1)],
                RGBColor(c[0], c[1], c[2]).filled(),
            ))
            .map_err(|x| e(&x))?;
        }
        let style = ("sans-serif", 14).into_font().color(&BLACK);
        for (t, label) in [(1.0f32, "1.0"), (0.5, "0.5"), (0.0, "0.0")] {
            let y = by + ((1.0 - t) * (bh - 1) as f32) as i32;
            root.draw(&Text::new(label, (bx + 28, y - 7), style.clone()))
                .map_err(|x| e(&x))?;
        }
        root.draw(&Text::new("P(free)", (bx - 6, 8), style.clone()))
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    RgbImage::from_raw(w, h, buf).ok_or_else(|| RenderError::Plot("bad image buffer".into()))
}

/// Images side by side with a gap, on white.
pub fn hstack(images: &[RgbImage], gap: u32) -> RgbImage {
    let w =
        images.iter().map(|i| i.width()).sum::<u32>() + gap * images.len().saturating_sub(1) as u32;
    let h = images.iter().map(|i| i.height()).max().unwrap_or(1);
    let mut out = RgbImage::from_pixel(w.max(1), h, Rgb([255, 255, 255]));
    let mut x = 0i64;
    for i in images {
        image::imageops::replace(&mut out, i, x, 0);
        x += (i.width() + gap) as i64;
    }
    out
}
