//! PNG and PGM (binary P5 and ASCII P2) decoding and encoding of occupancy grids.
//!
//! One image pixel is one cell; image row `r` is grid row `y = r` (no flip: the simulator's frame
//! is image rows, as in the reference implementation); the decoded grid's origin is `[0, 0]`.
//! Three pixel conventions are understood (see [`ImageConvention`]): the DungeonMaps RGBA palette,
//! the reference's single-channel ground truth (algorithm spec §1.2) and belief snapshots
//! (255 free / 1 occupied / 127 unknown).

use std::path::Path;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{DynamicImage, ExtendedColorType, ImageEncoder};

use crate::map::{Cell, MapError, OccupancyGrid, Pos};

/// DungeonMaps colour of occupied cells (obstacles and the outside of the building).
pub const DUNGEON_OCCUPIED: [u8; 3] = [127, 127, 127];
/// DungeonMaps colour of free floor.
pub const DUNGEON_FREE: [u8; 3] = [195, 195, 194];
/// DungeonMaps colour of the 16x16 start-marker block (free cells).
pub const DUNGEON_START: [u8; 3] = [255, 216, 0];
/// Row-major rank, among the DungeonMaps marker pixels, of the start cell (block-left+15, block-top+7).
pub const DUNGEON_START_RANK: usize = 127;
/// Grey value of the reference start-marker pixels (free).
pub const REF_START_MARKER: u8 = 208;
/// Grey value of the reference goal-marker pixels (free).
pub const REF_GOAL_MARKER: u8 = 232;
/// Row-major rank, among the reference marker pixels, of the start or goal cell (the 11th pixel).
pub const REF_MARKER_RANK: usize = 10;
/// Side of the square marker block written by [`encode_reference_png`].
pub const REF_MARKER_BLOCK: i32 = 5;

/// How pixel values map to cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ImageConvention {
    /// Pick Dungeon, Belief or Reference from the image content (see [`detect_convention`]).
    Auto,
    /// DungeonMaps RGB(A) palette; other colours by the grey rule "grey > 150 free".
    Dungeon,
    /// Reference ground truth: grey > 150 or 50..=80 free, else occupied; 208 start, 232 goal.
    Reference,
    /// Belief snapshot: 100..=160 unknown, > 160 free, < 100 occupied; reference markers optional.
    Belief,
}

/// A decoded image: the grid, the markers found and the convention actually applied.
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedMap {
    /// The occupancy grid (origin `[0, 0]`, one cell per pixel, row `y` = image row).
    pub grid: OccupancyGrid,
    /// The start cell given by the start marker, if the image has one.
    pub start: Option<Pos>,
    /// The goal cell given by the goal marker (reference/belief conventions only), if any.
    pub goal: Option<Pos>,
    /// The convention applied (never `Auto`).
    pub convention: ImageConvention,
}

/// Grey value of an RGB colour with the reference's luminance weights 0.2125/0.7154/0.0721,
/// truncated toward zero (exact integer arithmetic, so grey colours keep their value).
pub fn luminance(rgb: [u8; 3]) -> u8 {
    let [r, g, b] = rgb.map(u32::from);
    ((2125 * r + 7154 * g + 721 * b) / 10_000) as u8
}

/// Whether a reference grey value is free: > 150, or 50..=80 (markers 208 and 232 included).
pub fn reference_is_free(v: u8) -> bool {
    v > 150 || (50..=80).contains(&v)
}

/// The cell of a belief grey value: 100..=160 unknown, > 160 free, < 100 occupied.
pub fn belief_cell(v: u8) -> Cell {
    match v {
        0..=99 => Cell::Occupied,
        100..=160 => Cell::Unknown,
        _ => Cell::Free,
    }
}

/// Pixel data of a decoded image: colour images keep RGB (alpha dropped), grey images one channel.
enum Pixels {
    Rgb(Vec<[u8; 3]>),
    Grey(Vec<u8>),
}

impl Pixels {
    fn from_image(img: &DynamicImage) -> Pixels {
        if img.color().has_color() {
            Pixels::Rgb(img.to_rgb8().pixels().map(|p| p.0).collect())
        } else {
            Pixels::Grey(img.to_luma8().into_raw())
        }
    }

    fn rgb(&self) -> Vec<[u8; 3]> {
        match self {
            Pixels::Rgb(v) => v.clone(),
            Pixels::Grey(v) => v.iter().map(|&g| [g, g, g]).collect(),
        }
    }

    fn grey(&self) -> Vec<u8> {
        match self {
            Pixels::Rgb(v) => v.iter().map(|&c| luminance(c)).collect(),
            Pixels::Grey(v) => v.clone(),
        }
    }

    /// Grey values when every pixel is grey (a grey image, or an RGB image with R = G = B).
    fn grey_content(&self) -> Option<Vec<u8>> {
        match self {
            Pixels::Grey(v) => Some(v.clone()),
            Pixels::Rgb(v) => v
                .iter()
                .map(|&[r, g, b]| (r == g && g == b).then_some(r))
                .collect(),
        }
    }
}

/// The convention `Auto` resolves to for an image: RGB(A) images holding the dungeon start colour,
/// or only dungeon palette colours, are Dungeon; grey content whose values in 100..=160 exist and
/// are all exactly 127 is Belief; everything else is Reference.
pub fn detect_convention(img: &DynamicImage) -> ImageConvention {
    detect_pixels(&Pixels::from_image(img))
}

fn detect_pixels(px: &Pixels) -> ImageConvention {
    if let Pixels::Rgb(v) = px {
        let has_marker = v.contains(&DUNGEON_START);
        let all_palette = v
            .iter()
            .all(|c| *c == DUNGEON_OCCUPIED || *c == DUNGEON_FREE || *c == DUNGEON_START);
        if has_marker || all_palette {
            return ImageConvention::Dungeon;
        }
    }
    if let Some(grey) = px.grey_content() {
        let mut mid = grey.iter().filter(|v| (100..=160).contains(*v)).peekable();
        if mid.peek().is_some() && mid.all(|&v| v == 127) {
            return ImageConvention::Belief;
        }
    }
    ImageConvention::Reference
}

/// The marker pixel of a given row-major rank, or the middle one if there are fewer.
fn pick_marker(indices: &[usize], rank: usize) -> Option<usize> {
    if indices.is_empty() {
        None
    } else if indices.len() > rank {
        Some(indices[rank])
    } else {
        Some(indices[indices.len() / 2])
    }
}

fn indices_of(grey: &[u8], value: u8) -> Vec<usize> {
    grey.iter()
        .enumerate()
        .filter(|(_, v)| **v == value)
        .map(|(i, _)| i)
        .collect()
}

fn pos_of_index(i: usize, width: usize) -> Pos {
    Pos::new((i % width) as i32, (i / width) as i32)
}

/// Decodes PNG, PGM (P5/P2) or another format the `image` crate recognises from its content.
/// `label` names the source in errors.
pub fn decode_image_bytes(
    bytes: &[u8],
    convention: ImageConvention,
    resolution: f64,
    label: &str,
) -> Result<DecodedMap, MapError> {
    let img = decode_raw_image(bytes, label)?;
    decode_dynamic_image(&img, convention, resolution, label)
}

/// The most cells an image map may have (8192 x 8192, as many as a generated world).
pub const MAX_IMAGE_CELLS: usize = 1 << 26;

/// The format (guessed from content) and size of an encoded image, read from its header without
/// decoding the pixels, so a caller can refuse an image that is too large (a small PNG can hold
/// a huge one) before paying for it. Unknown formats and unreadable headers give
/// [`MapError::Image`] naming `label`.
pub fn image_header(bytes: &[u8], label: &str) -> Result<(image::ImageFormat, u32, u32), MapError> {
    let err = |reason: String| MapError::Image {
        path: label.to_string(),
        reason,
    };
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?;
    let format = reader
        .format()
        .ok_or_else(|| err("not an image format this build reads (PNG, PGM, GIF)".into()))?;
    let (w, h) = reader.into_dimensions().map_err(|e| err(e.to_string()))?;
    Ok((format, w, h))
}

/// Decodes bytes (format guessed from content) into an `image` crate image; garbage, truncated
/// data and zero-size images give [`MapError::Image`] naming `label`.
pub fn decode_raw_image(bytes: &[u8], label: &str) -> Result<DynamicImage, MapError> {
    let err = |reason: String| MapError::Image {
        path: label.to_string(),
        reason,
    };
    if bytes.is_empty() {
        return Err(err("no data (empty input)".to_string()));
    }
    // The size from the header first: a small file can hold a huge image.
    let (_, w, h) = image_header(bytes, label)?;
    if w as u64 * h as u64 > MAX_IMAGE_CELLS as u64 {
        return Err(err(format!(
            "the image is {w}x{h}, more than the {MAX_IMAGE_CELLS} cells a map may have"
        )));
    }
    let img = image::load_from_memory(bytes).map_err(|e| err(e.to_string()))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(err(format!(
            "image has zero size ({}x{})",
            img.width(),
            img.height()
        )));
    }
    Ok(img)
}

/// Converts an already decoded image with a convention (see [`decode_image_bytes`]).
pub fn decode_dynamic_image(
    img: &DynamicImage,
    convention: ImageConvention,
    resolution: f64,
    label: &str,
) -> Result<DecodedMap, MapError> {
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(MapError::Image {
            path: label.to_string(),
            reason: format!("image has zero size ({w}x{h})"),
        });
    }
    let px = Pixels::from_image(img);
    let applied = match convention {
        ImageConvention::Auto => detect_pixels(&px),
        c => c,
    };
    let (cells, start, goal) = match applied {
        ImageConvention::Dungeon => {
            let rgb = px.rgb();
            let cells = rgb
                .iter()
                .map(|&c| {
                    if c == DUNGEON_OCCUPIED {
                        Cell::Occupied
                    } else if c == DUNGEON_FREE || c == DUNGEON_START || luminance(c) > 150 {
                        Cell::Free
                    } else {
                        Cell::Occupied
                    }
                })
                .collect::<Vec<_>>();
            let markers: Vec<usize> = rgb
                .iter()
                .enumerate()
                .filter(|(_, c)| **c == DUNGEON_START)
                .map(|(i, _)| i)
                .collect();
            (cells, pick_marker(&markers, DUNGEON_START_RANK), None)
        }
        ImageConvention::Reference | ImageConvention::Belief | ImageConvention::Auto => {
            let grey = px.grey();
            let cells = if applied == ImageConvention::Belief {
                grey.iter().map(|&v| belief_cell(v)).collect::<Vec<_>>()
            } else {
                grey.iter()
                    .map(|&v| {
                        if reference_is_free(v) {
                            Cell::Free
                        } else {
                            Cell::Occupied
                        }
                    })
                    .collect()
            };
            let start = pick_marker(&indices_of(&grey, REF_START_MARKER), REF_MARKER_RANK);
            let goal = pick_marker(&indices_of(&grey, REF_GOAL_MARKER), REF_MARKER_RANK);
            (cells, start, goal)
        }
    };
    let grid = OccupancyGrid::from_cells(w, h, resolution, [0.0, 0.0], cells)?;
    Ok(DecodedMap {
        grid,
        start: start.map(|i| pos_of_index(i, w)),
        goal: goal.map(|i| pos_of_index(i, w)),
        convention: applied,
    })
}

/// Reads and decodes an image file (see [`decode_image_bytes`]); errors name the path.
pub fn load_image(
    path: &Path,
    convention: ImageConvention,
    resolution: f64,
) -> Result<DecodedMap, MapError> {
    let label = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|source| MapError::Io {
        path: label.clone(),
        source,
    })?;
    decode_image_bytes(&bytes, convention, resolution, &label)
}

/// Grey bytes of a grid in the reference values: free 255, occupied 1, unknown 127.
fn grey_bytes(grid: &OccupancyGrid) -> Vec<u8> {
    grid.cells().iter().map(|c| c.to_ref_byte()).collect()
}

/// PNG bytes of a single-channel 8-bit image.
pub fn encode_grey_png(width: usize, height: usize, grey: &[u8]) -> Result<Vec<u8>, MapError> {
    encode_grey_png_with(
        width,
        height,
        grey,
        CompressionType::Fast,
        FilterType::Adaptive,
    )
}

/// [`encode_grey_png`] with every row unfiltered (filter type 0), fast zlib: what the service
/// sends, so that a client with only zlib (the ROS bridge) reads it by dropping each row's
/// filter byte.
pub fn encode_grey_png_unfiltered(
    width: usize,
    height: usize,
    grey: &[u8],
) -> Result<Vec<u8>, MapError> {
    // zlib level 1: `Fast` (fdeflate) left a 4000x4000 map of three values at 16 MB unfiltered.
    encode_grey_png_with(
        width,
        height,
        grey,
        CompressionType::Level(1),
        FilterType::NoFilter,
    )
}

fn encode_grey_png_with(
    width: usize,
    height: usize,
    grey: &[u8],
    compression: CompressionType,
    filter: FilterType,
) -> Result<Vec<u8>, MapError> {
    let err = |reason: String| MapError::Image {
        path: "<PNG encoder>".to_string(),
        reason,
    };
    let w = u32::try_from(width).map_err(|_| err(format!("width {width} exceeds u32")))?;
    let h = u32::try_from(height).map_err(|_| err(format!("height {height} exceeds u32")))?;
    if Some(grey.len()) != width.checked_mul(height) {
        return Err(err(format!(
            "{} bytes for a {width}x{height} image",
            grey.len()
        )));
    }
    let mut out = Vec::new();
    PngEncoder::new_with_quality(&mut out, compression, filter)
        .write_image(grey, w, h, ExtendedColorType::L8)
        .map_err(|e| err(e.to_string()))?;
    Ok(out)
}

/// Chooses the marker pixels for `target`: free, in-map cells not in `blocked`, at most one 5x5
/// block containing `target`, such that the decoder's rule (the pixel of row-major rank 10, or the
/// middle pixel when there are fewer than 11) gives back `target`. The canonical block (x from
/// target.x to +4, y from target.y−2 to +2, so target is its rank-10 pixel) is preferred; where
/// borders or non-free cells break it, the block is shifted or trimmed (down to the single pixel
/// `target` in the top-left corner, where no larger set can decode back).
fn place_marker(
    grid: &OccupancyGrid,
    target: Pos,
    blocked: &[bool],
    what: &str,
) -> Result<Vec<usize>, MapError> {
    if !grid.contains(target) {
        return Err(MapError::Invalid(format!(
            "{what} ({}, {}) lies outside the {}x{} map",
            target.x,
            target.y,
            grid.width(),
            grid.height()
        )));
    }
    let ti = grid.index(target);
    if grid.at(target) != Cell::Free {
        return Err(MapError::Invalid(format!(
            "{what} ({}, {}) is not a free cell ({:?}): its marker would decode as free",
            target.x,
            target.y,
            grid.at(target)
        )));
    }
    if blocked[ti] {
        return Err(MapError::Invalid(format!(
            "{what} ({}, {}) coincides with another marker",
            target.x, target.y
        )));
    }
    let n = REF_MARKER_BLOCK;
    let mut origins = vec![(target.x, target.y - n / 2)];
    for by in target.y - (n - 1)..=target.y {
        for bx in target.x - (n - 1)..=target.x {
            if (bx, by) != origins[0] {
                origins.push((bx, by));
            }
        }
    }
    let mut best: Vec<usize> = vec![ti];
    for (bx, by) in origins {
        let mut before = Vec::new();
        let mut after = Vec::new();
        for y in by..by + n {
            for x in bx..bx + n {
                let p = Pos::new(x, y);
                if !grid.is_free(p) {
                    continue;
                }
                let i = grid.index(p);
                if blocked[i] {
                    continue;
                }
                match i.cmp(&ti) {
                    std::cmp::Ordering::Less => before.push(i),
                    std::cmp::Ordering::Greater => after.push(i),
                    std::cmp::Ordering::Equal => {}
                }
            }
        }
        let (nb, na) = if before.len() >= REF_MARKER_RANK {
            (REF_MARKER_RANK, after.len())
        } else {
            // Fewer than 11 pixels in all: the target must be the middle one, rank = count / 2.
            let mut pick = (0, 0);
            for b in 0..=before.len() {
                for a in 0..=after.len() {
                    let total = b + 1 + a;
                    if total <= REF_MARKER_RANK && b == total / 2 && total > pick.0 + 1 + pick.1 {
                        pick = (b, a);
                    }
                }
            }
            pick
        };
        if nb + 1 + na > best.len() {
            let mut set: Vec<usize> = before[before.len() - nb..].to_vec();
            set.push(ti);
            set.extend_from_slice(&after[..na]);
            best = set;
        }
    }
    Ok(best)
}

/// Reference-convention grey PNG: free 255, occupied 1 (unknown written 127, which the Reference
/// convention reads back as occupied), start marker 208 and goal marker 232 as 5x5 blocks placed so
/// that decoding returns `start` and `goal` exactly. A grid without unknown cells round-trips
/// through [`ImageConvention::Reference`] (and `Auto`); with unknown cells, through `Belief`.
/// Errors if a marker lies outside the map, on a non-free cell, or start equals goal.
pub fn encode_reference_png(
    grid: &OccupancyGrid,
    start: Option<Pos>,
    goal: Option<Pos>,
) -> Result<Vec<u8>, MapError> {
    let mut px = grey_bytes(grid);
    let mut blocked = vec![false; px.len()];
    if let (Some(s), Some(g)) = (start, goal)
        && s == g
    {
        return Err(MapError::Invalid(format!(
            "start and goal are the same cell ({}, {}); their markers cannot both be encoded",
            s.x, s.y
        )));
    }
    // The goal cell itself must stay out of the start marker (and vice versa).
    if let Some(g) = goal
        && grid.contains(g)
    {
        blocked[grid.index(g)] = true;
    }
    if let Some(s) = start {
        let set = place_marker(grid, s, &blocked, "start")?;
        for i in set {
            px[i] = REF_START_MARKER;
            blocked[i] = true;
        }
    }
    if let Some(g) = goal {
        if grid.contains(g) {
            blocked[grid.index(g)] = false;
        }
        let set = place_marker(grid, g, &blocked, "goal")?;
        for i in set {
            px[i] = REF_GOAL_MARKER;
        }
    }
    encode_grey_png(grid.width(), grid.height(), &px)
}

/// Belief-convention grey PNG: free 255, occupied 1, unknown 127 (no markers).
pub fn encode_belief_png(grid: &OccupancyGrid) -> Result<Vec<u8>, MapError> {
    encode_grey_png(grid.width(), grid.height(), &grey_bytes(grid))
}

/// [`encode_belief_png`] with unfiltered rows (see [`encode_grey_png_unfiltered`]).
pub fn encode_belief_png_unfiltered(grid: &OccupancyGrid) -> Result<Vec<u8>, MapError> {
    encode_grey_png_unfiltered(grid.width(), grid.height(), &grey_bytes(grid))
}

/// Binary PGM (P5, maxval 255) with the belief values: free 255, occupied 1, unknown 127.
pub fn encode_pgm(grid: &OccupancyGrid) -> Vec<u8> {
    let mut out = format!("P5\n{} {}\n255\n", grid.width(), grid.height()).into_bytes();
    out.extend(grey_bytes(grid));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, Luma, Rgba, RgbaImage};

    fn grey_png(w: u32, h: u32, f: impl Fn(u32, u32) -> u8) -> Vec<u8> {
        let img = GrayImage::from_fn(w, h, |x, y| Luma([f(x, y)]));
        let mut out = Vec::new();
        PngEncoder::new(&mut out)
            .write_image(img.as_raw(), w, h, ExtendedColorType::L8)
            .unwrap();
        out
    }

    fn rgba_png(img: &RgbaImage) -> Vec<u8> {
        let mut out = Vec::new();
        PngEncoder::new(&mut out)
            .write_image(
                img.as_raw(),
                img.width(),
                img.height(),
                ExtendedColorType::Rgba8,
            )
            .unwrap();
        out
    }

    /// A deterministic free/occupied pattern with free cells at the corners and the centre.
    fn pattern(w: usize, h: usize, unknown: bool) -> OccupancyGrid {
        let mut g = OccupancyGrid::filled(w, h, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        for p in g.positions().collect::<Vec<_>>() {
            let k = (p.x * 7 + p.y * 13) % 11;
            if k == 3 {
                g.set(p, Cell::Occupied);
            } else if unknown && k == 5 {
                g.set(p, Cell::Unknown);
            }
        }
        let (w, h) = (w as i32, h as i32);
        for p in [
            Pos::new(0, 0),
            Pos::new(w - 1, 0),
            Pos::new(0, h - 1),
            Pos::new(w - 1, h - 1),
            Pos::new(w / 2, h / 2),
            Pos::new(3, 4),
        ] {
            g.set(p, Cell::Free);
        }
        g
    }

    #[test]
    fn luminance_weights() {
        assert_eq!(luminance([127, 127, 127]), 127);
        assert_eq!(luminance([195, 195, 194]), 194);
        assert_eq!(luminance(DUNGEON_START), 208);
        assert_eq!(luminance([255, 255, 255]), 255);
        assert_eq!(luminance([0, 0, 0]), 0);
        assert_eq!(luminance([208, 208, 208]), 208);
    }

    #[test]
    fn reference_round_trip_with_markers_everywhere() {
        for (w, h) in [(20usize, 15usize), (7, 9), (5, 5), (13, 6)] {
            let g = pattern(w, h, false);
            let (wi, hi) = (w as i32, h as i32);
            let spots = [
                Pos::new(0, 0),
                Pos::new(wi - 1, 0),
                Pos::new(0, hi - 1),
                Pos::new(wi - 1, hi - 1),
                Pos::new(wi / 2, hi / 2),
                Pos::new(3, 4),
            ];
            for &s in &spots {
                for goal in std::iter::once(None).chain(spots.iter().map(|&p| Some(p))) {
                    if goal == Some(s) {
                        assert!(encode_reference_png(&g, Some(s), goal).is_err());
                        continue;
                    }
                    let png = encode_reference_png(&g, Some(s), goal).unwrap();
                    for conv in [ImageConvention::Reference, ImageConvention::Auto] {
                        let d = decode_image_bytes(&png, conv, 0.4, "mem").unwrap();
                        assert_eq!(d.convention, ImageConvention::Reference);
                        assert_eq!(d.grid, g, "{w}x{h} start {s:?} goal {goal:?}");
                        assert_eq!(d.start, Some(s), "{w}x{h} start {s:?} goal {goal:?}");
                        assert_eq!(d.goal, goal, "{w}x{h} start {s:?} goal {goal:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn reference_round_trip_every_start_goal_pair() {
        // Walls and clipping in every direction: every ordered pair of distinct free cells.
        let mut g = OccupancyGrid::filled(7, 6, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        for p in [
            Pos::new(2, 1),
            Pos::new(3, 1),
            Pos::new(1, 3),
            Pos::new(4, 4),
            Pos::new(5, 2),
        ] {
            g.set(p, Cell::Occupied);
        }
        let free: Vec<Pos> = g.positions().filter(|&p| g.is_free(p)).collect();
        for &s in &free {
            for goal in std::iter::once(None).chain(free.iter().map(|&p| Some(p))) {
                if goal == Some(s) {
                    continue;
                }
                let png = encode_reference_png(&g, Some(s), goal).unwrap();
                let d = decode_image_bytes(&png, ImageConvention::Auto, 0.4, "mem").unwrap();
                assert_eq!(d.grid, g);
                assert_eq!(
                    (d.start, d.goal),
                    (Some(s), goal),
                    "start {s:?} goal {goal:?}"
                );
            }
            // Goal alone.
            let png = encode_reference_png(&g, None, Some(s)).unwrap();
            let d = decode_image_bytes(&png, ImageConvention::Reference, 0.4, "mem").unwrap();
            assert_eq!((d.start, d.goal), (None, Some(s)));
        }
    }

    #[test]
    fn reference_marker_is_canonical_block_when_room() {
        let g = OccupancyGrid::filled(12, 12, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        let s = Pos::new(3, 5);
        let png = encode_reference_png(&g, Some(s), None).unwrap();
        let img = image::load_from_memory(&png).unwrap().to_luma8();
        for y in 0..12 {
            for x in 0..12 {
                let inside = (3..=7).contains(&x) && (3..=7).contains(&y);
                let want = if inside { REF_START_MARKER } else { 255 };
                assert_eq!(img.get_pixel(x, y).0[0], want, "({x}, {y})");
            }
        }
    }

    #[test]
    fn reference_markers_avoid_walls_and_each_other() {
        let mut g = OccupancyGrid::filled(10, 10, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        for x in 0..10 {
            g.set(Pos::new(x, 4), Cell::Occupied);
        }
        // Start right below a wall, goal adjacent to the start.
        let s = Pos::new(2, 5);
        let goal = Pos::new(3, 5);
        let png = encode_reference_png(&g, Some(s), Some(goal)).unwrap();
        let d = decode_image_bytes(&png, ImageConvention::Reference, 0.4, "mem").unwrap();
        assert_eq!(d.grid, g);
        assert_eq!((d.start, d.goal), (Some(s), Some(goal)));
        let img = image::load_from_memory(&png).unwrap().to_luma8();
        for x in 0..10 {
            assert_eq!(img.get_pixel(x, 4).0[0], 1, "markers never overwrite walls");
        }
    }

    #[test]
    fn reference_marker_errors() {
        let mut g = OccupancyGrid::filled(6, 6, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        g.set(Pos::new(1, 1), Cell::Occupied);
        g.set(Pos::new(2, 2), Cell::Unknown);
        for bad in [
            Pos::new(-1, 0),
            Pos::new(6, 0),
            Pos::new(0, 6),
            Pos::new(1, 1),
            Pos::new(2, 2),
        ] {
            assert!(matches!(
                encode_reference_png(&g, Some(bad), None),
                Err(MapError::Invalid(_))
            ));
            assert!(matches!(
                encode_reference_png(&g, None, Some(bad)),
                Err(MapError::Invalid(_))
            ));
        }
        assert!(encode_reference_png(&g, Some(Pos::new(4, 4)), Some(Pos::new(4, 4))).is_err());
    }

    #[test]
    fn one_pixel_map_round_trips() {
        let g = OccupancyGrid::filled(1, 1, 0.4, [0.0, 0.0], Cell::Free).unwrap();
        let png = encode_reference_png(&g, Some(Pos::new(0, 0)), None).unwrap();
        let d = decode_image_bytes(&png, ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.grid, g);
        assert_eq!(d.start, Some(Pos::new(0, 0)));
    }

    #[test]
    fn belief_png_and_pgm_round_trip() {
        for (w, h) in [(9usize, 4usize), (1, 1), (4, 11)] {
            let g = pattern(w, h, true);
            let png = encode_belief_png(&g).unwrap();
            let pgm = encode_pgm(&g);
            assert!(pgm.starts_with(format!("P5\n{w} {h}\n255\n").as_bytes()));
            for bytes in [&png, &pgm] {
                let d = decode_image_bytes(bytes, ImageConvention::Belief, 0.25, "mem").unwrap();
                assert_eq!(d.grid.cells(), g.cells());
                assert_eq!((d.grid.width(), d.grid.height()), (w, h));
                assert_eq!(d.grid.resolution(), 0.25);
                assert_eq!(d.grid.origin(), [0.0, 0.0]);
                assert_eq!((d.start, d.goal), (None, None));
            }
        }
        // Auto picks Belief as soon as unknown (127) cells are present.
        let g = pattern(9, 4, true);
        assert!(g.count(Cell::Unknown) > 0);
        let d = decode_image_bytes(&encode_pgm(&g), ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Belief);
        assert_eq!(d.grid, g);
    }

    #[test]
    fn reference_encoding_with_unknown_round_trips_through_belief() {
        let g = pattern(12, 10, true);
        let s = Pos::new(3, 4);
        let png = encode_reference_png(&g, Some(s), None).unwrap();
        let d = decode_image_bytes(&png, ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Belief);
        assert_eq!(d.grid, g);
        assert_eq!(d.start, Some(s));
        // Read as Reference, unknown (127) is occupied.
        let d = decode_image_bytes(&png, ImageConvention::Reference, 0.4, "mem").unwrap();
        assert_eq!(d.grid.count(Cell::Unknown), 0);
        assert_eq!(
            d.grid.count(Cell::Occupied),
            g.count(Cell::Occupied) + g.count(Cell::Unknown)
        );
    }

    #[test]
    fn ascii_pgm_decodes() {
        let p2 = b"P2\n# a comment\n3 2\n255\n255 1 127\n208 130 99\n";
        let d = decode_image_bytes(p2, ImageConvention::Belief, 0.4, "p2").unwrap();
        use Cell::*;
        assert_eq!(
            d.grid.cells(),
            &[Free, Occupied, Unknown, Free, Unknown, Occupied]
        );
        assert_eq!(d.start, Some(Pos::new(0, 1)));
        // maxval 15 is scaled to 0..=255.
        let p2 = b"P2 2 1 15 15 0\n";
        let d = decode_image_bytes(p2, ImageConvention::Reference, 0.4, "p2").unwrap();
        assert_eq!(d.grid.cells(), &[Free, Occupied]);
    }

    #[test]
    fn reference_rule_and_marker_ranks() {
        let vals: [u8; 12] = [0, 49, 50, 80, 81, 127, 150, 151, 208, 232, 255, 65];
        let png = grey_png(12, 1, |x, _| vals[x as usize]);
        let d = decode_image_bytes(&png, ImageConvention::Reference, 0.4, "mem").unwrap();
        use Cell::*;
        assert_eq!(
            d.grid.cells(),
            &[
                Occupied, Occupied, Free, Free, Occupied, Occupied, Occupied, Free, Free, Free,
                Free, Free
            ]
        );
        assert_eq!(d.start, Some(Pos::new(8, 0)));
        assert_eq!(d.goal, Some(Pos::new(9, 0)));
        // 30 start pixels over two rows of 15: rank 10 = (10, 0); 3 goal pixels: the middle one.
        let png = grey_png(15, 4, |x, y| match (x, y) {
            (_, 0) | (_, 1) => REF_START_MARKER,
            (4..=6, 3) => REF_GOAL_MARKER,
            _ => 255,
        });
        let d = decode_image_bytes(&png, ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Reference);
        assert_eq!(d.start, Some(Pos::new(10, 0)));
        assert_eq!(d.goal, Some(Pos::new(5, 3)));
        assert_eq!(d.grid.count(Cell::Free), 60);
    }

    #[test]
    fn belief_rule_and_auto_detection() {
        let vals: [u8; 8] = [127, 99, 100, 160, 161, 1, 255, 208];
        let png = grey_png(8, 1, |x, _| vals[x as usize]);
        let d = decode_image_bytes(&png, ImageConvention::Belief, 0.4, "mem").unwrap();
        use Cell::*;
        assert_eq!(
            d.grid.cells(),
            &[
                Unknown, Occupied, Unknown, Unknown, Free, Occupied, Free, Free
            ]
        );
        assert_eq!(d.start, Some(Pos::new(7, 0)));
        // Values in 100..=160 other than 127 make Auto choose Reference.
        let d = decode_image_bytes(&png, ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Reference);
        let png = grey_png(3, 1, |x, _| [127, 1, 255][x as usize]);
        let d = decode_image_bytes(&png, ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Belief);
        assert_eq!(d.grid.cells(), &[Unknown, Occupied, Free]);
        // An RGBA image whose pixels are all grey is treated as grey content.
        let img = RgbaImage::from_fn(3, 1, |x, _| {
            let v = [127, 1, 255][x as usize];
            Rgba([v, v, v, 255])
        });
        let d = decode_image_bytes(&rgba_png(&img), ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Belief);
        assert_eq!(d.grid.cells(), &[Unknown, Occupied, Free]);
        // A colour image outside the dungeon palette is Reference (luminance grey).
        let img = RgbaImage::from_fn(2, 1, |x, _| {
            if x == 0 {
                Rgba([255, 0, 0, 255])
            } else {
                Rgba([0, 255, 0, 255])
            }
        });
        let d = decode_image_bytes(&rgba_png(&img), ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Reference);
        // Red: grey 54 (free band 50..=80); green: grey 182 (> 150).
        assert_eq!(d.grid.cells(), &[Free, Free]);
    }

    fn synthetic_dungeon() -> RgbaImage {
        // 24 x 20: occupied border, free floor, a 16x16 marker block at left 4, top 2, one
        // light-grey pixel (free by the grey rule) and one dark-brown pixel (occupied).
        RgbaImage::from_fn(24, 20, |x, y| {
            let c = if x == 0 || y == 0 || x == 23 || y == 19 {
                DUNGEON_OCCUPIED
            } else if (4..20).contains(&x) && (2..18).contains(&y) {
                DUNGEON_START
            } else if (x, y) == (1, 1) {
                [200, 200, 200]
            } else if (x, y) == (2, 1) {
                [100, 50, 30]
            } else {
                DUNGEON_FREE
            };
            Rgba([c[0], c[1], c[2], 255])
        })
    }

    #[test]
    fn dungeon_synthetic() {
        let img = synthetic_dungeon();
        let png = rgba_png(&img);
        for conv in [ImageConvention::Auto, ImageConvention::Dungeon] {
            let d = decode_image_bytes(&png, conv, 0.4, "mem").unwrap();
            assert_eq!(d.convention, ImageConvention::Dungeon);
            assert_eq!((d.grid.width(), d.grid.height()), (24, 20));
            assert_eq!(d.start, Some(Pos::new(4 + 15, 2 + 7)));
            assert_eq!(d.goal, None);
            let border = 2 * 24 + 2 * 18;
            assert_eq!(d.grid.count(Cell::Occupied), border + 1);
            assert_eq!(d.grid.at(Pos::new(1, 1)), Cell::Free);
            assert_eq!(d.grid.at(Pos::new(2, 1)), Cell::Occupied);
            assert_eq!(d.grid.at(Pos::new(19, 9)), Cell::Free);
            assert_eq!(d.grid.at(Pos::new(0, 5)), Cell::Occupied);
        }
        // The same image as Reference: the marker (grey 208) still gives the start (rank 10).
        let d = decode_image_bytes(&png, ImageConvention::Reference, 0.4, "mem").unwrap();
        assert_eq!(d.start, Some(Pos::new(4 + 10, 2)));
        assert_eq!(d.grid.at(Pos::new(5, 5)), Cell::Free);
    }

    #[test]
    fn dungeon_few_markers_and_palette_only() {
        // Three marker pixels: the middle one is the start.
        let img = RgbaImage::from_fn(6, 3, |x, y| {
            let c = if y == 1 && (1..=3).contains(&x) {
                DUNGEON_START
            } else if y == 0 {
                DUNGEON_OCCUPIED
            } else {
                DUNGEON_FREE
            };
            Rgba([c[0], c[1], c[2], 255])
        });
        let d = decode_image_bytes(&rgba_png(&img), ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Dungeon);
        assert_eq!(d.start, Some(Pos::new(2, 1)));
        assert_eq!(d.grid.count(Cell::Free), 12);
        // Palette colours without a marker are still Dungeon, with no start.
        let img = RgbaImage::from_fn(2, 1, |x, _| {
            let c = if x == 0 {
                DUNGEON_OCCUPIED
            } else {
                DUNGEON_FREE
            };
            Rgba([c[0], c[1], c[2], 255])
        });
        let d = decode_image_bytes(&rgba_png(&img), ImageConvention::Auto, 0.4, "mem").unwrap();
        assert_eq!(d.convention, ImageConvention::Dungeon);
        assert_eq!(d.start, None);
        assert_eq!(d.grid.cells(), &[Cell::Occupied, Cell::Free]);
    }

    #[test]
    fn dungeon_real_map_if_present() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/dungeon/train/1.png");
        if !path.exists() {
            eprintln!("skipping: {} not present", path.display());
            return;
        }
        let d = load_image(&path, ImageConvention::Auto, 0.4).unwrap();
        assert_eq!(d.convention, ImageConvention::Dungeon);
        assert_eq!((d.grid.width(), d.grid.height()), (640, 480));
        let s = d.start.expect("start marker");
        assert!(d.grid.is_free(s));
        let free = d.grid.count(Cell::Free);
        eprintln!("{}: start {s:?}, {free} free cells", path.display());
        assert!((28416..=111360).contains(&free), "free cells {free}");
        assert_eq!(d.grid.count(Cell::Unknown), 0);
    }

    #[test]
    fn bad_input_gives_errors() {
        let g = pattern(16, 12, false);
        let png = encode_reference_png(&g, Some(Pos::new(3, 4)), None).unwrap();
        for cut in [0, 1, 8, 20, png.len() / 2, png.len() - 13] {
            let r = decode_image_bytes(&png[..cut], ImageConvention::Auto, 0.4, "cut.png");
            match r {
                Err(MapError::Image { path, reason }) => {
                    assert_eq!(path, "cut.png");
                    assert!(!reason.is_empty());
                }
                other => panic!("cut {cut}: expected Image error, got {other:?}"),
            }
        }
        let garbage: Vec<u8> = (0..200u32).map(|i| (i * 37 % 251) as u8).collect();
        assert!(matches!(
            decode_image_bytes(&garbage, ImageConvention::Auto, 0.4, "g"),
            Err(MapError::Image { .. })
        ));
        let mut bad_png = png.clone();
        bad_png[40] ^= 0xFF;
        assert!(decode_image_bytes(&bad_png, ImageConvention::Auto, 0.4, "x").is_err());
        let pgm = encode_pgm(&g);
        assert!(matches!(
            decode_image_bytes(&pgm[..pgm.len() - 5], ImageConvention::Belief, 0.4, "t.pgm"),
            Err(MapError::Image { .. })
        ));
        for zero in [&b"P5\n0 0\n255\n"[..], b"P5\n0 4\n255\n", b"P2\n3 0\n255\n"] {
            assert!(matches!(
                decode_image_bytes(zero, ImageConvention::Belief, 0.4, "z.pgm"),
                Err(MapError::Image { .. })
            ));
        }
        // A header promising a huge image is refused by the decoder's allocation limit.
        assert!(matches!(
            decode_image_bytes(
                b"P5\n200000 200000\n255\n\0",
                ImageConvention::Auto,
                0.4,
                "h"
            ),
            Err(MapError::Image { .. })
        ));
        assert!(matches!(
            decode_image_bytes(b"P2\n2 1\n255\n1 300\n", ImageConvention::Belief, 0.4, "o"),
            Err(MapError::Image { .. })
        ));
        assert!(matches!(
            decode_image_bytes(&png, ImageConvention::Auto, 0.0, "r"),
            Err(MapError::BadResolution(_))
        ));
    }

    #[test]
    fn all_occupied_image_is_not_an_error() {
        let png = grey_png(4, 3, |_, _| 1);
        let d = decode_image_bytes(&png, ImageConvention::Reference, 0.4, "mem").unwrap();
        assert_eq!(d.grid.count(Cell::Occupied), 12);
        assert_eq!(d.start, None);
    }

    #[test]
    fn missing_file_is_io_error() {
        let p = Path::new("/nonexistent/dir/map.png");
        match load_image(p, ImageConvention::Auto, 0.4) {
            Err(MapError::Io { path, .. }) => assert!(path.contains("map.png")),
            other => panic!("expected Io error, got {other:?}"),
        }
    }

    #[test]
    fn load_image_from_file() {
        let dir = tempfile::tempdir().unwrap();
        let g = pattern(8, 6, false);
        let path = dir.path().join("m.png");
        std::fs::write(
            &path,
            encode_reference_png(&g, Some(Pos::new(3, 4)), None).unwrap(),
        )
        .unwrap();
        let d = load_image(&path, ImageConvention::Auto, 0.4).unwrap();
        assert_eq!(d.grid, g);
        assert_eq!(d.start, Some(Pos::new(3, 4)));
        std::fs::write(&path, b"not an image").unwrap();
        match load_image(&path, ImageConvention::Auto, 0.4) {
            Err(MapError::Image { path: p, .. }) => assert!(p.ends_with("m.png")),
            other => panic!("expected Image error, got {other:?}"),
        }
    }
}
