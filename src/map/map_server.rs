//! ROS `map_server` maps: a YAML file naming an image plus its placement and thresholds.
//!
//! Pixel rule (as ROS 1 `map_server`'s image loader): the mean `v` of the colour channels gives the
//! occupancy `p = (255 − v) / 255`, or `v / 255` with `negate`. Trinary: `p > occupied_thresh`
//! occupied, `p < free_thresh` free, else unknown. Scale: the same, and fully transparent pixels
//! (alpha 0) unknown. Raw: `v` (or `255 − v` with `negate`) is the ROS occupancy value itself,
//! 0..=100 mapped with [`Thresholds`], anything else unknown.
//!
//! Differences from ROS 1 on purpose: alpha is never averaged in (ROS 1 trinary mode averages it
//! with the colour channels); scale-mode values between the thresholds become `Unknown` (our cells
//! have no probability); `negate`, `occupied_thresh`, `free_thresh` and `mode` may be omitted
//! (defaults 0, 0.65, 0.196, trinary); a non-zero yaw is rejected.
//!
//! Image row 0 is the top of the map (highest y): grid row `y = height − 1 − r`.

use std::path::{Path, PathBuf};

use image::DynamicImage;
use serde_yaml::Value;

use crate::map::image_codec::{decode_raw_image, encode_grey_png};
use crate::map::ros::Thresholds;
use crate::map::{Cell, MapError, OccupancyGrid};

/// Pixel value written by [`save_map_server`] for free cells (as ROS `map_saver`).
pub const SAVE_FREE: u8 = 254;
/// Pixel value written by [`save_map_server`] for occupied cells (as ROS `map_saver`).
pub const SAVE_OCCUPIED: u8 = 0;
/// Pixel value written by [`save_map_server`] for unknown cells (as ROS `map_saver`).
pub const SAVE_UNKNOWN: u8 = 205;
/// `occupied_thresh` written by [`save_map_server`] and used when the YAML omits it.
pub const DEFAULT_OCCUPIED_THRESH: f64 = 0.65;
/// `free_thresh` written by [`save_map_server`] and used when the YAML omits it.
pub const DEFAULT_FREE_THRESH: f64 = 0.196;

/// How `map_server` interprets pixel values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum MapMode {
    /// Thresholds give occupied / free / unknown (the default).
    #[default]
    Trinary,
    /// Thresholds give occupied / free; in between and transparent pixels are unknown.
    Scale,
    /// The pixel value is the ROS occupancy value (0..=100, other values unknown).
    Raw,
}

impl MapMode {
    /// The YAML spelling of the mode.
    pub fn as_str(self) -> &'static str {
        match self {
            MapMode::Trinary => "trinary",
            MapMode::Scale => "scale",
            MapMode::Raw => "raw",
        }
    }
}

/// The contents of a `map_server` YAML file.
#[derive(Debug, Clone, PartialEq)]
pub struct MapServerMeta {
    /// The image path as written (relative paths are relative to the YAML file's folder).
    pub image: PathBuf,
    /// Metres per cell (finite, > 0).
    pub resolution: f64,
    /// World pose `[x, y, yaw]` of the lower-left corner of the map (yaw must be 0 to load).
    pub origin: [f64; 3],
    /// Whether dark pixels mean free instead of occupied.
    pub negate: bool,
    /// Occupancy above which a cell is occupied (0..=1).
    pub occupied_thresh: f64,
    /// Occupancy below which a cell is free (0..=1, less than `occupied_thresh`).
    pub free_thresh: f64,
    /// Pixel interpretation mode.
    pub mode: MapMode,
}

fn yaml_err(label: &str, reason: impl Into<String>) -> MapError {
    MapError::Yaml {
        path: label.to_string(),
        reason: reason.into(),
    }
}

/// A YAML scalar as a number: numbers, or strings that parse as one (yaml-cpp reads both).
fn as_number(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => s.trim().parse::<f64>().ok(),
        _ => None,
    }
}

fn number_key(
    map: &serde_yaml::Mapping,
    key: &str,
    label: &str,
    default: Option<f64>,
) -> Result<f64, MapError> {
    match map.get(key) {
        None | Some(Value::Null) => {
            default.ok_or_else(|| yaml_err(label, format!("missing required key `{key}`")))
        }
        Some(v) => as_number(v)
            .ok_or_else(|| yaml_err(label, format!("`{key}` must be a number (got {v:?})"))),
    }
}

/// Parses `map_server` YAML text; `label` names the source in errors. Every error is
/// [`MapError::Yaml`] naming the offending key.
pub fn parse_map_server_yaml(text: &str, label: &str) -> Result<MapServerMeta, MapError> {
    let doc: Value = serde_yaml::from_str(text)
        .map_err(|e| yaml_err(label, format!("malformed YAML text: {e}")))?;
    let Value::Mapping(map) = doc else {
        return Err(yaml_err(
            label,
            "the document must be a mapping with keys image, resolution, origin, ...",
        ));
    };

    let image = match map.get("image") {
        None | Some(Value::Null) => return Err(yaml_err(label, "missing required key `image`")),
        Some(Value::String(s)) if !s.trim().is_empty() => PathBuf::from(s.trim()),
        Some(v) => {
            return Err(yaml_err(
                label,
                format!("`image` must be a non-empty path string (got {v:?})"),
            ));
        }
    };

    let resolution = number_key(&map, "resolution", label, None)?;
    super::check_resolution(resolution).map_err(|e| yaml_err(label, e.to_string()))?;

    let origin = match map.get("origin") {
        None | Some(Value::Null) => return Err(yaml_err(label, "missing required key `origin`")),
        Some(Value::Sequence(seq)) if seq.len() == 3 => {
            let mut o = [0.0; 3];
            for (k, (slot, v)) in o.iter_mut().zip(seq).enumerate() {
                let name = ["x", "y", "yaw"][k];
                *slot = as_number(v).filter(|x| x.is_finite()).ok_or_else(|| {
                    yaml_err(
                        label,
                        format!("`origin` {name} must be a finite number (got {v:?})"),
                    )
                })?;
            }
            o
        }
        Some(v) => {
            return Err(yaml_err(
                label,
                format!("`origin` must be a list [x, y, yaw] of 3 numbers (got {v:?})"),
            ));
        }
    };

    let negate = match map.get("negate") {
        None | Some(Value::Null) => false,
        Some(Value::Bool(b)) => *b,
        Some(Value::Number(n)) if n.as_i64() == Some(0) => false,
        Some(Value::Number(n)) if n.as_i64() == Some(1) => true,
        Some(v) => {
            return Err(yaml_err(
                label,
                format!("`negate` must be 0, 1, true or false (got {v:?})"),
            ));
        }
    };

    let occupied_thresh = number_key(
        &map,
        "occupied_thresh",
        label,
        Some(DEFAULT_OCCUPIED_THRESH),
    )?;
    let free_thresh = number_key(&map, "free_thresh", label, Some(DEFAULT_FREE_THRESH))?;
    for (key, t) in [
        ("occupied_thresh", occupied_thresh),
        ("free_thresh", free_thresh),
    ] {
        if !(0.0..=1.0).contains(&t) {
            return Err(yaml_err(
                label,
                format!("`{key}` must be in [0, 1] (got {t})"),
            ));
        }
    }
    if free_thresh >= occupied_thresh {
        return Err(yaml_err(
            label,
            format!(
                "`free_thresh` ({free_thresh}) must be less than `occupied_thresh` ({occupied_thresh})"
            ),
        ));
    }

    let mode = match map.get("mode") {
        None | Some(Value::Null) => MapMode::Trinary,
        Some(Value::String(s)) => match s.as_str() {
            "trinary" => MapMode::Trinary,
            "scale" => MapMode::Scale,
            "raw" => MapMode::Raw,
            other => {
                return Err(yaml_err(
                    label,
                    format!("unknown `mode` {other:?} (expected trinary, scale or raw)"),
                ));
            }
        },
        Some(v) => {
            return Err(yaml_err(
                label,
                format!("`mode` must be trinary, scale or raw (got {v:?})"),
            ));
        }
    };

    Ok(MapServerMeta {
        image,
        resolution,
        origin,
        negate,
        occupied_thresh,
        free_thresh,
        mode,
    })
}

/// The cell of one pixel: `v` the colour-channel mean (alpha excluded), `alpha` 0..=255.
fn pixel_cell(meta: &MapServerMeta, th: Thresholds, v: f64, alpha: u8) -> Cell {
    let v = if meta.negate { 255.0 - v } else { v };
    if meta.mode == MapMode::Raw {
        // The C loader truncates the (non-negative) mean to an integer.
        let raw = v.trunc();
        return if (0.0..=100.0).contains(&raw) {
            th.classify(raw as i8).unwrap_or(Cell::Unknown)
        } else {
            Cell::Unknown
        };
    }
    if meta.mode == MapMode::Scale && alpha == 0 {
        return Cell::Unknown;
    }
    let p = (255.0 - v) / 255.0;
    if p > meta.occupied_thresh {
        Cell::Occupied
    } else if p < meta.free_thresh {
        Cell::Free
    } else {
        Cell::Unknown
    }
}

/// Converts a decoded image with the YAML's rules (raw mode classified with `th`).
pub fn grid_from_map_image(
    meta: &MapServerMeta,
    img: &DynamicImage,
    th: Thresholds,
    label: &str,
) -> Result<OccupancyGrid, MapError> {
    th.validate()?;
    if meta.origin[2] != 0.0 {
        return Err(yaml_err(
            label,
            format!(
                "`origin` yaw is {} but rotated maps are not supported (yaw must be 0)",
                meta.origin[2]
            ),
        ));
    }
    let (w, h) = (img.width() as usize, img.height() as usize);
    if w == 0 || h == 0 {
        return Err(MapError::Image {
            path: label.to_string(),
            reason: format!("image has zero size ({w}x{h})"),
        });
    }
    let pixels: Vec<(f64, u8)> = if img.color().has_color() {
        img.to_rgba8()
            .pixels()
            .map(|p| {
                let [r, g, b, a] = p.0;
                ((f64::from(r) + f64::from(g) + f64::from(b)) / 3.0, a)
            })
            .collect()
    } else {
        img.to_luma_alpha8()
            .pixels()
            .map(|p| (f64::from(p.0[0]), p.0[1]))
            .collect()
    };
    let mut cells = vec![Cell::Unknown; w * h];
    for (r, row) in pixels.chunks(w).enumerate() {
        let y = h - 1 - r;
        for (x, &(v, a)) in row.iter().enumerate() {
            cells[y * w + x] = pixel_cell(meta, th, v, a);
        }
    }
    OccupancyGrid::from_cells(
        w,
        h,
        meta.resolution,
        [meta.origin[0], meta.origin[1]],
        cells,
    )
}

/// The image path a YAML file refers to: absolute as is, relative to the YAML's folder otherwise.
pub fn resolve_image_path(yaml_path: &Path, image: &Path) -> PathBuf {
    if image.is_absolute() {
        image.to_path_buf()
    } else {
        yaml_path
            .parent()
            .unwrap_or_else(|| Path::new(""))
            .join(image)
    }
}

/// Loads a `map_server` map (YAML + image); raw mode uses [`Thresholds::default`].
pub fn load_map_server(yaml_path: &Path) -> Result<OccupancyGrid, MapError> {
    let label = yaml_path.display().to_string();
    let text = std::fs::read_to_string(yaml_path).map_err(|source| MapError::Io {
        path: label.clone(),
        source,
    })?;
    let meta = parse_map_server_yaml(&text, &label)?;
    let image_path = resolve_image_path(yaml_path, &meta.image);
    let image_label = image_path.display().to_string();
    let bytes = std::fs::read(&image_path).map_err(|source| MapError::Io {
        path: image_label.clone(),
        source,
    })?;
    let img = decode_raw_image(&bytes, &image_label)?;
    grid_from_map_image(&meta, &img, Thresholds::default(), &label)
}

/// The grid's pixels as `map_saver` writes them (free 254, occupied 0, unknown 205), top row first.
pub fn trinary_pixels(grid: &OccupancyGrid) -> Vec<u8> {
    let w = grid.width();
    let mut out = Vec::with_capacity(grid.cells().len());
    for row in grid.cells().chunks(w).rev() {
        out.extend(row.iter().map(|c| match c {
            Cell::Free => SAVE_FREE,
            Cell::Occupied => SAVE_OCCUPIED,
            Cell::Unknown => SAVE_UNKNOWN,
        }));
    }
    out
}

/// The YAML text [`save_map_server`] writes for a grid and an image name.
pub fn map_server_yaml_text(grid: &OccupancyGrid, image_name: &str) -> String {
    let image = serde_yaml::to_string(&Value::String(image_name.to_string()))
        .map(|s| s.trim_end().to_string())
        .unwrap_or_else(|_| image_name.to_string());
    let [ox, oy] = grid.origin();
    format!(
        "image: {image}\nresolution: {:?}\norigin: [{ox:?}, {oy:?}, 0.0]\nnegate: 0\n\
         occupied_thresh: {DEFAULT_OCCUPIED_THRESH}\nfree_thresh: {DEFAULT_FREE_THRESH}\nmode: trinary\n",
        grid.resolution()
    )
}

/// Writes a trinary map: the image `image_name` (relative to the YAML's folder; PGM P5, or a grey
/// PNG if the name ends in `.png`) with `map_saver`'s values, and the YAML (negate 0,
/// occupied_thresh 0.65, free_thresh 0.196), so that [`load_map_server`] gives the grid back.
pub fn save_map_server(
    grid: &OccupancyGrid,
    yaml_path: &Path,
    image_name: &str,
) -> Result<(), MapError> {
    if image_name.trim().is_empty() || image_name.trim() != image_name {
        return Err(MapError::Invalid(format!(
            "image name {image_name:?} must be non-empty without surrounding spaces"
        )));
    }
    let image_path = resolve_image_path(yaml_path, Path::new(image_name));
    let pixels = trinary_pixels(grid);
    let is_png = image_path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    let bytes = if is_png {
        encode_grey_png(grid.width(), grid.height(), &pixels)?
    } else {
        let mut b = format!(
            "P5\n# CREATOR: cogniplan map_server {:.3} m/pix\n{} {}\n255\n",
            grid.resolution(),
            grid.width(),
            grid.height()
        )
        .into_bytes();
        b.extend_from_slice(&pixels);
        b
    };
    let write = |path: &Path, data: &[u8]| {
        std::fs::write(path, data).map_err(|source| MapError::Io {
            path: path.display().to_string(),
            source,
        })
    };
    write(&image_path, &bytes)?;
    write(yaml_path, map_server_yaml_text(grid, image_name).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::Pos;
    use image::{GrayImage, Luma, Rgb, RgbImage, Rgba, RgbaImage};

    const BASE: &str = "image: m.png\nresolution: 0.05\norigin: [-1.0, 2.0, 0.0]\n";

    fn meta(extra: &str) -> MapServerMeta {
        parse_map_server_yaml(&format!("{BASE}{extra}"), "test.yaml").unwrap()
    }

    fn grey(w: u32, h: u32, vals: &[u8]) -> DynamicImage {
        DynamicImage::ImageLuma8(GrayImage::from_fn(w, h, |x, y| {
            Luma([vals[(y * w + x) as usize]])
        }))
    }

    /// Cells in image order (top row first) for compact expectations.
    fn image_order(g: &OccupancyGrid) -> Vec<Cell> {
        g.cells()
            .chunks(g.width())
            .rev()
            .flatten()
            .copied()
            .collect()
    }

    fn mixed_grid() -> OccupancyGrid {
        let mut g = OccupancyGrid::filled(7, 4, 0.05, [-3.5, 1.25], Cell::Free).unwrap();
        g.set(Pos::new(0, 0), Cell::Occupied);
        g.set(Pos::new(6, 3), Cell::Occupied);
        g.set(Pos::new(2, 1), Cell::Unknown);
        g.set(Pos::new(5, 0), Cell::Unknown);
        g.set(Pos::new(3, 3), Cell::Unknown);
        g.set(Pos::new(4, 2), Cell::Occupied);
        g
    }

    #[test]
    fn parse_full_and_defaults() {
        let m = parse_map_server_yaml(
            "image: maps/a.pgm\nresolution: 0.1\norigin: [1, -2.5, 0]\nnegate: 1\n\
             occupied_thresh: 0.7\nfree_thresh: 0.2\nmode: scale\nextra_key: ignored\n",
            "a.yaml",
        )
        .unwrap();
        assert_eq!(
            m,
            MapServerMeta {
                image: PathBuf::from("maps/a.pgm"),
                resolution: 0.1,
                origin: [1.0, -2.5, 0.0],
                negate: true,
                occupied_thresh: 0.7,
                free_thresh: 0.2,
                mode: MapMode::Scale,
            }
        );
        let m = meta("");
        assert!(!m.negate);
        assert_eq!(m.mode, MapMode::Trinary);
        assert_eq!((m.occupied_thresh, m.free_thresh), (0.65, 0.196));
        assert!(meta("negate: true\n").negate);
        assert!(!meta("negate: false\n").negate);
        assert_eq!(meta("mode: raw\n").mode, MapMode::Raw);
        assert_eq!(meta("mode: trinary\n").mode, MapMode::Trinary);
        // Quoted numbers are accepted, as yaml-cpp does.
        let m = parse_map_server_yaml(
            "image: m.pgm\nresolution: \"0.5\"\norigin: [0.0, 0.0, 0.0]\n",
            "q",
        )
        .unwrap();
        assert_eq!(m.resolution, 0.5);
    }

    #[test]
    fn malformed_yaml_errors_name_the_key() {
        let cases: &[(&str, &str)] = &[
            ("resolution: 0.05\norigin: [0, 0, 0]\n", "image"),
            (
                "image: \"\"\nresolution: 0.05\norigin: [0, 0, 0]\n",
                "image",
            ),
            ("image: [a]\nresolution: 0.05\norigin: [0, 0, 0]\n", "image"),
            ("image: m.png\norigin: [0, 0, 0]\n", "resolution"),
            (
                "image: m.png\nresolution: 0\norigin: [0, 0, 0]\n",
                "resolution",
            ),
            (
                "image: m.png\nresolution: -0.1\norigin: [0, 0, 0]\n",
                "resolution",
            ),
            (
                "image: m.png\nresolution: .nan\norigin: [0, 0, 0]\n",
                "resolution",
            ),
            (
                "image: m.png\nresolution: .inf\norigin: [0, 0, 0]\n",
                "resolution",
            ),
            (
                "image: m.png\nresolution: abc\norigin: [0, 0, 0]\n",
                "resolution",
            ),
            ("image: m.png\nresolution: 0.05\n", "origin"),
            ("image: m.png\nresolution: 0.05\norigin: [0, 0]\n", "origin"),
            (
                "image: m.png\nresolution: 0.05\norigin: [0, a, 0]\n",
                "origin",
            ),
            (
                "image: m.png\nresolution: 0.05\norigin: [0, 0, .nan]\n",
                "origin",
            ),
            ("image: m.png\nresolution: 0.05\norigin: 3\n", "origin"),
            (&format!("{BASE}negate: 2\n"), "negate"),
            (&format!("{BASE}negate: maybe\n"), "negate"),
            (&format!("{BASE}occupied_thresh: 1.5\n"), "occupied_thresh"),
            (&format!("{BASE}occupied_thresh: x\n"), "occupied_thresh"),
            (&format!("{BASE}free_thresh: -0.1\n"), "free_thresh"),
            (&format!("{BASE}free_thresh: .nan\n"), "free_thresh"),
            (&format!("{BASE}free_thresh: 0.7\n"), "free_thresh"),
            (&format!("{BASE}free_thresh: 0.65\n"), "free_thresh"),
            (&format!("{BASE}mode: fancy\n"), "mode"),
            (&format!("{BASE}mode: 3\n"), "mode"),
            ("image: [unclosed\n", "malformed"),
            ("image: a\n  bad: indentation\n - x", "malformed"),
            ("- just\n- a list\n", "mapping"),
            ("", "mapping"),
        ];
        for (text, key) in cases {
            match parse_map_server_yaml(text, "bad.yaml") {
                Err(MapError::Yaml { path, reason }) => {
                    assert_eq!(path, "bad.yaml");
                    assert!(reason.contains(key), "{text:?}: {reason}");
                }
                other => panic!("{text:?}: expected Yaml error, got {other:?}"),
            }
        }
    }

    #[test]
    fn trinary_values_and_flip() {
        // Top row (image row 0) is the highest y.
        let img = grey(4, 2, &[0, 254, 205, 100, 89, 90, 255, 50]);
        let g = grid_from_map_image(&meta(""), &img, Thresholds::default(), "t").unwrap();
        use Cell::*;
        // 0: p 1 occ; 254: p .0039 free; 205: p .19608 unknown (>= .196); 100: p .608 unknown;
        // 89: p .651 occ; 90: p .647 unknown; 255: free; 50: p .804 occ.
        assert_eq!(g.get(Pos::new(0, 1)), Some(Occupied));
        assert_eq!(g.get(Pos::new(0, 0)), Some(Occupied));
        assert_eq!(
            image_order(&g),
            vec![
                Occupied, Free, Unknown, Unknown, Occupied, Unknown, Free, Occupied
            ]
        );
        assert_eq!(g.cells()[0..4], [Occupied, Unknown, Free, Occupied]);
        assert_eq!((g.resolution(), g.origin()), (0.05, [-1.0, 2.0]));
        // A larger free_thresh makes 205 free.
        let g = grid_from_map_image(
            &meta("free_thresh: 0.2\n"),
            &img,
            Thresholds::default(),
            "t",
        )
        .unwrap();
        assert_eq!(image_order(&g)[2], Free);
    }

    #[test]
    fn negate() {
        let img = grey(4, 1, &[0, 254, 205, 100]);
        let g =
            grid_from_map_image(&meta("negate: 1\n"), &img, Thresholds::default(), "t").unwrap();
        use Cell::*;
        // p = v / 255: 0 free; .996 occ; .804 occ; .392 unknown.
        assert_eq!(image_order(&g), vec![Free, Occupied, Occupied, Unknown]);
    }

    #[test]
    fn colour_mean_ignores_alpha() {
        let img = DynamicImage::ImageRgb8(RgbImage::from_fn(3, 1, |x, _| {
            Rgb([[255, 0, 0], [0, 255, 255], [255, 255, 250]][x as usize])
        }));
        let g = grid_from_map_image(&meta(""), &img, Thresholds::default(), "t").unwrap();
        use Cell::*;
        // Means 85 (p .667 occ), 170 (p .333 unknown), 253.3 (p .0065 free).
        assert_eq!(image_order(&g), vec![Occupied, Unknown, Free]);
        let img = DynamicImage::ImageRgba8(RgbaImage::from_fn(3, 1, |x, _| {
            Rgba([[254, 254, 254, 0], [0, 0, 0, 0], [205, 205, 205, 255]][x as usize])
        }));
        let g = grid_from_map_image(&meta(""), &img, Thresholds::default(), "t").unwrap();
        assert_eq!(image_order(&g), vec![Free, Occupied, Unknown]);
    }

    #[test]
    fn scale_mode() {
        let img = DynamicImage::ImageRgba8(RgbaImage::from_fn(5, 1, |x, _| {
            Rgba(
                [
                    [254, 254, 254, 255],
                    [254, 254, 254, 0],
                    [0, 0, 0, 128],
                    [150, 150, 150, 255],
                    [0, 0, 0, 0],
                ][x as usize],
            )
        }));
        let g =
            grid_from_map_image(&meta("mode: scale\n"), &img, Thresholds::default(), "t").unwrap();
        use Cell::*;
        assert_eq!(
            image_order(&g),
            vec![Free, Unknown, Occupied, Unknown, Unknown]
        );
        // Grey images without alpha are opaque.
        let img = grey(3, 1, &[0, 255, 150]);
        let g =
            grid_from_map_image(&meta("mode: scale\n"), &img, Thresholds::default(), "t").unwrap();
        assert_eq!(image_order(&g), vec![Occupied, Free, Unknown]);
    }

    #[test]
    fn raw_mode() {
        let vals = [0u8, 19, 20, 64, 65, 100, 101, 255];
        let img = grey(8, 1, &vals);
        let g =
            grid_from_map_image(&meta("mode: raw\n"), &img, Thresholds::default(), "t").unwrap();
        use Cell::*;
        assert_eq!(
            image_order(&g),
            vec![
                Free, Free, Unknown, Unknown, Occupied, Occupied, Unknown, Unknown
            ]
        );
        // Custom thresholds.
        let th = Thresholds::new(50, 51).unwrap();
        let g = grid_from_map_image(&meta("mode: raw\n"), &img, th, "t").unwrap();
        assert_eq!(
            image_order(&g),
            vec![
                Free, Free, Free, Occupied, Occupied, Occupied, Unknown, Unknown
            ]
        );
        // Negate applies before raw (255 - v): 255 -> 0 free, 155 -> 100 occupied, 0 -> 255.
        let img = grey(3, 1, &[255, 155, 0]);
        let g = grid_from_map_image(
            &meta("mode: raw\nnegate: 1\n"),
            &img,
            Thresholds::default(),
            "t",
        )
        .unwrap();
        assert_eq!(image_order(&g), vec![Free, Occupied, Unknown]);
        // RGB mean truncated: (10 + 10 + 11) / 3 = 10.33 -> 10 free; (65+65+64)/3 = 64.67 -> 64.
        let img = DynamicImage::ImageRgb8(RgbImage::from_fn(2, 1, |x, _| {
            Rgb([[10, 10, 11], [65, 65, 64]][x as usize])
        }));
        let g =
            grid_from_map_image(&meta("mode: raw\n"), &img, Thresholds::default(), "t").unwrap();
        assert_eq!(image_order(&g), vec![Free, Unknown]);
    }

    #[test]
    fn yaw_is_rejected() {
        let m = meta("");
        let m = MapServerMeta {
            origin: [0.0, 0.0, 0.5],
            ..m
        };
        match grid_from_map_image(&m, &grey(1, 1, &[0]), Thresholds::default(), "y.yaml") {
            Err(MapError::Yaml { reason, .. }) => assert!(reason.contains("yaw"), "{reason}"),
            other => panic!("expected Yaml error, got {other:?}"),
        }
        let dir = tempfile::tempdir().unwrap();
        let yaml = dir.path().join("m.yaml");
        std::fs::write(
            &yaml,
            "image: m.pgm\nresolution: 0.05\norigin: [0.0, 0.0, 1.57]\n",
        )
        .unwrap();
        std::fs::write(dir.path().join("m.pgm"), b"P5\n1 1\n255\n\x00").unwrap();
        assert!(matches!(load_map_server(&yaml), Err(MapError::Yaml { .. })));
    }

    #[test]
    fn save_load_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        for (i, g) in [
            mixed_grid(),
            OccupancyGrid::filled(1, 1, 0.4, [0.0, 0.0], Cell::Unknown).unwrap(),
            OccupancyGrid::filled(3, 9, 1e-3, [1e-7, -123.456], Cell::Occupied).unwrap(),
        ]
        .into_iter()
        .enumerate()
        {
            for ext in ["pgm", "png"] {
                let yaml = dir.path().join(format!("map{i}_{ext}.yaml"));
                let name = format!("map{i}.{ext}");
                save_map_server(&g, &yaml, &name).unwrap();
                let back = load_map_server(&yaml).unwrap();
                assert_eq!(back, g, "{name}");
            }
        }
        let text = std::fs::read_to_string(dir.path().join("map0_pgm.yaml")).unwrap();
        assert!(text.contains("image: map0.pgm\n"), "{text}");
        assert!(text.contains("negate: 0\n"), "{text}");
        assert!(text.contains("occupied_thresh: 0.65\n"), "{text}");
        assert!(text.contains("free_thresh: 0.196\n"), "{text}");
        let m = parse_map_server_yaml(&text, "t").unwrap();
        assert_eq!(m.origin, [-3.5, 1.25, 0.0]);
        assert_eq!(m.resolution, 0.05);
    }

    #[test]
    fn saved_image_is_flipped_with_map_saver_values() {
        let dir = tempfile::tempdir().unwrap();
        // 3x2: bottom row (y = 0) occupied, top row (y = 1): free, unknown, free.
        let mut g = OccupancyGrid::filled(3, 2, 0.1, [0.0, 0.0], Cell::Occupied).unwrap();
        g.set(Pos::new(0, 1), Cell::Free);
        g.set(Pos::new(1, 1), Cell::Unknown);
        g.set(Pos::new(2, 1), Cell::Free);
        let yaml = dir.path().join("f.yaml");
        save_map_server(&g, &yaml, "f.pgm").unwrap();
        let bytes = std::fs::read(dir.path().join("f.pgm")).unwrap();
        assert!(bytes.starts_with(b"P5\n"));
        // The pixel data are the last 6 bytes: image row 0 = top row (y = 1), row 1 = y = 0.
        assert_eq!(&bytes[bytes.len() - 6..], &[254, 205, 254, 0, 0, 0]);
        let img = image::load_from_memory(&bytes).unwrap().to_luma8();
        assert_eq!(img.get_pixel(1, 0).0[0], SAVE_UNKNOWN);
        for x in 0..3 {
            assert_eq!(img.get_pixel(x, 1).0[0], SAVE_OCCUPIED);
        }
        assert_eq!(load_map_server(&yaml).unwrap(), g);
    }

    #[test]
    fn relative_and_absolute_image_paths() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        let img_path = dir.path().join("sub").join("m.pgm");
        std::fs::write(&img_path, b"P5\n2 1\n255\n\x00\xfe").unwrap();
        let yaml = dir.path().join("rel.yaml");
        std::fs::write(
            &yaml,
            "image: sub/m.pgm\nresolution: 0.5\norigin: [1.0, 2.0, 0.0]\nnegate: 0\n\
             occupied_thresh: 0.65\nfree_thresh: 0.196\n",
        )
        .unwrap();
        let g = load_map_server(&yaml).unwrap();
        assert_eq!(g.cells(), &[Cell::Occupied, Cell::Free]);
        assert_eq!((g.resolution(), g.origin()), (0.5, [1.0, 2.0]));
        let yaml2 = dir.path().join("sub").join("abs.yaml");
        std::fs::write(
            &yaml2,
            format!(
                "image: {}\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nmode: trinary\n",
                img_path.display()
            ),
        )
        .unwrap();
        assert_eq!(load_map_server(&yaml2).unwrap().cells(), g.cells());
        // An ASCII PGM works too.
        std::fs::write(&img_path, b"P2\n2 1\n255\n254 0\n").unwrap();
        assert_eq!(
            load_map_server(&yaml).unwrap().cells(),
            &[Cell::Free, Cell::Occupied]
        );
    }

    #[test]
    fn file_errors() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            load_map_server(&dir.path().join("none.yaml")),
            Err(MapError::Io { .. })
        ));
        let yaml = dir.path().join("m.yaml");
        std::fs::write(
            &yaml,
            "image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n",
        )
        .unwrap();
        match load_map_server(&yaml) {
            Err(MapError::Io { path, .. }) => assert!(path.ends_with("missing.pgm"), "{path}"),
            other => panic!("expected Io error, got {other:?}"),
        }
        std::fs::write(dir.path().join("missing.pgm"), b"P5\n4 4\n255\n\x00\x00").unwrap();
        match load_map_server(&yaml) {
            Err(MapError::Image { path, .. }) => assert!(path.ends_with("missing.pgm"), "{path}"),
            other => panic!("expected Image error, got {other:?}"),
        }
        std::fs::write(&yaml, "image: [broken\n").unwrap();
        assert!(matches!(load_map_server(&yaml), Err(MapError::Yaml { .. })));
        let g = mixed_grid();
        assert!(matches!(
            save_map_server(&g, &yaml, ""),
            Err(MapError::Invalid(_))
        ));
        assert!(matches!(
            save_map_server(&g, &dir.path().join("no/such/dir/m.yaml"), "m.pgm"),
            Err(MapError::Io { .. })
        ));
    }
}
