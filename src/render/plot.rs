//! Line plots with plotters (bitmap backend, embedded font): exploration progress per planner,
//! prediction quality by distance.

use super::RenderError;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();

/// Registers the embedded font once (plotters needs one to draw text without system fonts).
fn ensure_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// Makes sure the embedded font is registered (for other drawing code of this crate).
pub fn ensure_font_pub() {
    ensure_font();
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LineStyle {
    /// Index into the palette; `None` = the series' own index.
    pub colour: Option<usize>,
    /// Dashed instead of solid (for a baseline beside a solid series of the same colour).
    pub dashed: bool,
    /// A dot at every point (for few, discrete points such as distance bands).
    pub markers: bool,
}

/// A named series of (x, y) points.
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: LineStyle,
}

impl Series {
    /// A solid line in the series' own palette colour.
    pub fn new(name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            name: name.into(),
            points,
            style: LineStyle::default(),
        }
    }

    /// The same series drawn with `style`.
    pub fn styled(mut self, style: LineStyle) -> Self {
        self.style = style;
        self
    }
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Picture size and the plotting area inside it, in pixels (measured on the drawn PNGs: the
/// margins, the caption and the label areas take the rest).
const SIZE: (u32, u32) = (900, 560);
const AREA_PX: (f64, f64) = (814.0, 453.0);
/// Legend box estimate at the 15 px label font: per character, fixed width, per row, fixed height.
const LEGEND_PX: (f64, f64, f64, f64) = (7.0, 45.0, 19.0, 12.0);

/// The legend corners in the order they are preferred when they cover equally few points, each
/// with where its box lies: (at the right edge, at the bottom edge).
const CORNERS: [(SeriesLabelPosition, bool, bool); 4] = [
    (SeriesLabelPosition::LowerRight, true, true),
    (SeriesLabelPosition::UpperRight, true, false),
    (SeriesLabelPosition::LowerLeft, false, true),
    (SeriesLabelPosition::UpperLeft, false, false),
];

/// The corner whose legend box covers the fewest points of the lines (each segment sampled at
/// every pixel or so), in [`CORNERS`] order on ties. `area` is the plotting area in pixels.
fn legend_corner(
    series: &[Series],
    x_range: (f64, f64),
    y_range: (f64, f64),
    area: (f64, f64),
) -> SeriesLabelPosition {
    let chars = series
        .iter()
        .map(|s| s.name.chars().count())
        .max()
        .unwrap_or(0);
    let bw = LEGEND_PX.1 + LEGEND_PX.0 * chars as f64;
    let bh = LEGEND_PX.3 + LEGEND_PX.2 * series.len() as f64;
    let sx = area.0 / (x_range.1 - x_range.0).max(f64::MIN_POSITIVE);
    let sy = area.1 / (y_range.1 - y_range.0).max(f64::MIN_POSITIVE);
    // Pixel position with y growing downwards, as on the picture.
    let px = |(x, y): (f64, f64)| ((x - x_range.0) * sx, (y_range.1 - y) * sy);
    let mut samples = Vec::new();
    for s in series {
        let pts: Vec<(f64, f64)> = s.points.iter().copied().map(px).collect();
        if let [only] = pts.as_slice() {
            samples.push(*only);
        }
        for w in pts.windows(2) {
            let (a, b) = (w[0], w[1]);
            let n = ((b.0 - a.0).hypot(b.1 - a.1).ceil() as usize).clamp(1, 4096);
            samples.extend((0..=n).map(|k| {
                let t = k as f64 / n as f64;
                (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
            }));
        }
    }
    let covered = |right: bool, bottom: bool| {
        let x0 = if right { area.0 - bw } else { 0.0 };
        let y0 = if bottom { area.1 - bh } else { 0.0 };
        samples
            .iter()
            .filter(|p| p.0 >= x0 && p.0 <= x0 + bw && p.1 >= y0 && p.1 <= y0 + bh)
            .count()
    };
    // `min_by_key` keeps the first of equal minima, so ties go by the order of CORNERS.
    CORNERS
        .into_iter()
        .min_by_key(|&(_, right, bottom)| covered(right, bottom))
        .map_or(SeriesLabelPosition::LowerRight, |(c, _, _)| c)
}

/// Draws line series into a PNG with axis labels and a legend, in the corner that hides the
/// fewest points of the lines.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    y_range: (f64, f64),
) -> Result<(), RenderError> {
    ensure_font();
    let e = |x: &dyn std::fmt::Display| RenderError::Plot(format!("{}: {x}", path.display()));
    let x_max = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .fold(1.0f64, f64::max);
    let corner = legend_corner(series, (0.0, x_max), y_range, AREA_PX);
    let (w, h) = SIZE;
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..x_max, y_range.0..y_range.1)
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|x| e(&x))?;
        for (i, s) in series.iter().enumerate() {
            let c = COLOURS[s.style.colour.unwrap_or(i) % COLOURS.len()];
            let line = c.stroke_width(2);
            let drawn = if s.style.dashed {
                chart.draw_series(DashedLineSeries::new(s.points.iter().copied(), 8, 5, line))
            } else {
                chart.draw_series(LineSeries::new(s.points.iter().copied(), line))
            }
            .map_err(|x| e(&x))?;
            let dashed = s.style.dashed;
            // Two 7 px dashes with a gap, or one 20 px line drawn as two halves.
            let (a, b) = if dashed { (7, 13) } else { (10, 10) };
            drawn.label(s.name.clone()).legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (a, 0)], line)
                    + PathElement::new(vec![(b, 0), (20, 0)], line)
            });
            if s.style.markers {
                chart
                    .draw_series(s.points.iter().map(|&p| Circle::new(p, 3, c.filled())))
                    .map_err(|x| e(&x))?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .position(corner)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| e(&"bad plot buffer"))?;
    super::save_png(&img, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn corner_of(series: &[Series]) -> SeriesLabelPosition {
        legend_corner(series, (0.0, 10.0), (0.0, 1.0), AREA_PX)
    }

    #[test]
    fn legend_keeps_the_lower_right_corner_when_it_is_empty() {
        // Exploration progress: rising curves leave the lower right empty.
        let rising = Series::new("nearest", vec![(0.0, 0.0), (2.0, 0.8), (10.0, 1.0)]);
        assert!(matches!(
            corner_of(&[rising]),
            SeriesLabelPosition::LowerRight
        ));
    }

    #[test]
    fn legend_moves_away_from_lines_in_its_corner() {
        // Falling curves end in the lower right, and one flat high line fills the top.
        let falling = Series::new("tunnel: own class", vec![(0.0, 0.8), (10.0, 0.0)]);
        let high = Series::new("outdoor: own class", vec![(0.0, 0.95), (10.0, 0.9)]);
        let c = corner_of(&[falling, high]);
        assert!(
            matches!(c, SeriesLabelPosition::LowerLeft),
            "expected the empty lower left, got {c:?}"
        );
    }
}
