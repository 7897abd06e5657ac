//! `cogniplan predict` (layouts and uncertainty of one belief, as PNGs) and `cogniplan eval
//! inpaint` (model quality on a dataset against the trivial predictors).

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use cogniplan::map::image_codec::{ImageConvention, encode_belief_png, load_image};
use cogniplan::map::{Cell, OccupancyGrid};
use cogniplan::predict::embedded::GENERATOR;
use cogniplan::predict::eval::{Counts, SampleScores, central_free_cell, score_banded};
use cogniplan::predict::{Generator, MODEL_RESOLUTION, conditioning};
use cogniplan::render;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};

/// The generator: `--model`, else `models/generator.onnx` of the current folder, else the one
/// embedded in the binary (as the planners and the server load it). Returns it with where it
/// came from.
fn load_generator(arg: &Option<PathBuf>, threads: usize) -> Result<(Generator, String)> {
    let local = PathBuf::from("models/generator.onnx");
    let path = match arg {
        Some(p) => Some(p.clone()),
        None => Some(local.clone()).filter(|p| p.is_file()),
    };
    if let Some(p) = path {
        return Ok((Generator::from_file(&p, threads)?, p.display().to_string()));
    }
    match GENERATOR {
        Some(b) => Ok((
            Generator::from_bytes(b, "embedded generator", threads)?,
            "the embedded generator".into(),
        )),
        None => bail!(
            "no generator model: {} does not exist and none is embedded in this binary; pass \
             --model PATH (export one with `python -m cogniplan_training.export`)",
            local.display()
        ),
    }
}

#[derive(Args)]
pub struct PredictArgs {
    /// Belief image (255 free, 1 occupied, 127 unknown; or any convention `explore` reads).
    #[arg(long)]
    map: PathBuf,
    /// Ground truth for the panel.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// Number of conditioning vectors |Z| (1, 4 or 7).
    #[arg(long, default_value_t = 4)]
    n: usize,
    /// The generator (.onnx); default: models/generator.onnx, else the embedded one.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Robot cell X,Y (centre of the model window on large maps); default: a central known cell.
    #[arg(long, allow_hyphen_values = true)]
    robot: Option<String>,
    /// Model window (cells, multiple of 4).
    #[arg(long, default_value_t = 256)]
    window: usize,
    /// ONNX Runtime intra-op threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Output folder.
    #[arg(long, default_value = ".")]
    out: PathBuf,
}

fn load_belief(p: &Path) -> Result<OccupancyGrid> {
    Ok(load_image(p, ImageConvention::Belief, MODEL_RESOLUTION)
        .with_context(|| format!("loading belief {}", p.display()))?
        .grid)
}

pub fn predict(a: PredictArgs) -> Result<()> {
    let belief = load_belief(&a.map)?;
    // The ground truth is read before anything is written, so a bad one leaves no output.
    let truth = a
        .truth
        .as_ref()
        .map(|tp| {
            load_image(tp, ImageConvention::Auto, MODEL_RESOLUTION)
                .with_context(|| format!("loading ground truth {}", tp.display()))
                .map(|d| d.grid)
        })
        .transpose()?;
    let robot = match &a.robot {
        Some(r) => super::parse_pos(r)?,
        None => central_free_cell(&belief).context("the belief has no known free cell")?,
    };
    if belief.get(robot) != Some(Cell::Free) {
        bail!(
            "robot cell ({}, {}) is not a known free cell of the belief",
            robot.x,
            robot.y
        );
    }
    let zs = conditioning(a.n)?;
    let (g, model) = load_generator(&a.model, a.threads)?;
    let t = std::time::Instant::now();
    let p = g.predict(&belief, robot, zs, a.window)?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    super::ensure_dir(&a.out)?;
    let scale = render::auto_scale(&belief, 320);
    let mut tiles = vec![render::Canvas::of_grid(&belief, scale).img];
    for (k, l) in p.layouts.iter().enumerate() {
        let f = a.out.join(format!("layout_{k}.png"));
        std::fs::write(&f, encode_belief_png(l)?)
            .with_context(|| format!("writing {}", f.display()))?;
        tiles.push(render::Canvas::of_grid(l, scale).img);
    }
    let pm = render::probability_map(&belief, p.p_free.values(), scale)?;
    render::save_png(&pm, &a.out.join("uncertainty.png"))?;
    tiles.push(pm);
    if let Some(truth) = &truth {
        tiles.push(render::Canvas::of_grid(truth, scale).img);
    }
    render::save_png(&render::hstack(&tiles, 8), &a.out.join("panel.png"))?;
    let unknown: Vec<f32> = belief
        .cells()
        .iter()
        .zip(p.p_free.values())
        .filter(|(c, _)| **c == Cell::Unknown)
        .map(|(_, &v)| v)
        .collect();
    let mean = unknown.iter().sum::<f32>() / unknown.len().max(1) as f32;
    println!(
        "predicted {} layouts of {} ({}x{}) with {model} in {ms:.1} ms; mean P(free) over unknown cells {mean:.3}; wrote layout_*.png uncertainty.png panel.png to {}",
        p.layouts.len(),
        a.map.display(),
        belief.width(),
        belief.height(),
        a.out.display()
    );
    Ok(())
}

#[derive(Subcommand)]
pub enum EvalCmd {
    /// Layout prediction quality on a dataset of `cogniplan dataset inpaint`.
    Inpaint(EvalArgs),
}

#[derive(Args)]
pub struct EvalArgs {
    /// Dataset folder (manifest.jsonl, part/, full/).
    #[arg(long)]
    data: PathBuf,
    /// The generator (.onnx); default: models/generator.onnx, else the embedded one.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Conditioning set size (the layouts for the sample's class are among them when n >= 4).
    #[arg(long, default_value_t = 4)]
    n: usize,
    /// Evaluated cells: unknown cells within this many cells of known free space (16 m).
    #[arg(long, default_value_t = 40)]
    range: u32,
    #[arg(long, default_value_t = 256)]
    window: usize,
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Use only the first N samples.
    #[arg(long)]
    limit: Option<usize>,
    /// Also score by distance from known free space: the bands' upper bounds in cells,
    /// increasing, e.g. `5,10,20,40` (band j: more than the previous bound, at most this one;
    /// written to inpaint_eval_bands.json, inpaint_eval_bands.png and as a second table in
    /// inpaint_eval.md).
    #[arg(long, value_delimiter = ',')]
    bands: Vec<u32>,
    /// Output folder (inpaint_eval.json, inpaint_eval.md).
    #[arg(long)]
    out: PathBuf,
}

#[derive(serde::Deserialize)]
struct Line {
    part: String,
    full: String,
    kind: String,
    class: usize,
}

#[derive(Default, serde::Serialize)]
struct Totals {
    samples: usize,
    model_class: Counts,
    model_mean: Counts,
    all_free: Counts,
    all_occupied: Counts,
    nearest: Counts,
    pairwise_f1_sum: f64,
    pairwise_n: usize,
}

impl Totals {
    /// Adds one sample's scores.
    fn add(&mut self, s: &SampleScores) {
        self.samples += 1;
        self.model_class.merge(&s.model_class);
        self.model_mean.merge(&s.model_mean);
        self.all_free.merge(&s.all_free);
        self.all_occupied.merge(&s.all_occupied);
        self.nearest.merge(&s.nearest);
        if let Some(f) = s.pairwise_f1 {
            self.pairwise_f1_sum += f;
            self.pairwise_n += 1;
        }
    }
}

/// The scores by distance band (`--bands`).
#[derive(serde::Serialize)]
struct BandReport<'a> {
    /// Upper bounds of the bands, in cells (band j starts above bound j - 1, the first above 0).
    bands: &'a [u32],
    resolution_m: f64,
    /// Per layout kind and "all", one entry per band.
    per: &'a std::collections::BTreeMap<String, Vec<Totals>>,
}

/// Checks `--bands`: positive and strictly increasing.
fn check_bands(bands: &[u32]) -> Result<()> {
    if bands.first() == Some(&0) || bands.windows(2).any(|w| w[0] >= w[1]) {
        bail!("--bands must be positive and strictly increasing, got {bands:?}");
    }
    Ok(())
}

/// F1 of free space against the distance band (its middle, in metres): the own-class layout and
/// "nearest known cell" for each kind (the "all" rows left out).
fn bands_plot(
    path: &Path,
    bands: &[u32],
    per: &std::collections::BTreeMap<String, Vec<Totals>>,
) -> Result<()> {
    let mids: Vec<f64> = bands
        .iter()
        .scan(0u32, |lo, &hi| {
            let m = f64::from(*lo + hi) / 2.0 * MODEL_RESOLUTION;
            *lo = hi;
            Some(m)
        })
        .collect();
    let mut series = Vec::new();
    // One colour per kind: its own-class layout solid, "nearest known cell" dashed.
    for (colour, (k, ts)) in per.iter().filter(|(k, _)| k.as_str() != "all").enumerate() {
        for (name, dashed, pick) in [
            (
                "own class",
                false,
                (|t: &Totals| t.model_class.f1()) as fn(&Totals) -> f64,
            ),
            ("nearest known cell", true, |t: &Totals| t.nearest.f1()),
        ] {
            let style = render::plot::LineStyle {
                colour: Some(colour),
                dashed,
                markers: true,
            };
            series.push(
                render::plot::Series::new(
                    format!("{k}: {name}"),
                    mids.iter().zip(ts).map(|(&m, t)| (m, pick(t))).collect(),
                )
                .styled(style),
            );
        }
    }
    render::plot::line_plot(
        path,
        "Free-space F1 by distance from known free space",
        "distance from known free space (m), middle of each band",
        "F1 of free space",
        &series,
        (0.0, 1.0),
    )?;
    Ok(())
}

/// The Markdown table of the band scores.
fn bands_table(bands: &[u32], per: &std::collections::BTreeMap<String, Vec<Totals>>) -> String {
    let mut md = format!(
        "\nBy distance from known free space (4-connected steps; {MODEL_RESOLUTION} m cells).\n\n| layout | band (cells) | band (m) | cells | F1: own class | F1: P(free) > 0.5 | F1: unknown = free | F1: nearest known | MAE: P(free) | MAE: unknown = occupied | MAE: nearest known |\n|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (k, ts) in per {
        let mut lo = 0;
        for (t, &hi) in ts.iter().zip(bands) {
            md.push_str(&format!(
                "| {k} | {lo}–{hi} | {:.1}–{:.1} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |\n",
                lo as f64 * MODEL_RESOLUTION,
                hi as f64 * MODEL_RESOLUTION,
                t.model_mean.n(),
                t.model_class.f1(),
                t.model_mean.f1(),
                t.all_free.f1(),
                t.nearest.f1(),
                t.model_mean.mae(),
                t.all_occupied.mae(),
                t.nearest.mae()
            ));
            lo = hi;
        }
    }
    md
}

pub fn eval(cmd: EvalCmd) -> Result<()> {
    let EvalCmd::Inpaint(a) = cmd;
    let manifest = a.data.join("manifest.jsonl");
    let text = std::fs::read_to_string(&manifest)
        .with_context(|| format!("reading {}", manifest.display()))?;
    let mut lines: Vec<Line> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let line: Line = serde_json::from_str(l)
                .with_context(|| format!("{} line {}: malformed", manifest.display(), i + 1))?;
            if line.class > 2 {
                bail!(
                    "{} line {}: class {} is not 0 (room), 1 (tunnel) or 2 (outdoor)",
                    manifest.display(),
                    i + 1,
                    line.class
                );
            }
            Ok(line)
        })
        .collect::<Result<_>>()?;
    if let Some(l) = a.limit {
        lines.truncate(l);
    }
    if lines.is_empty() {
        bail!(
            "{} has no samples to evaluate{}",
            manifest.display(),
            if a.limit == Some(0) {
                " (--limit 0)"
            } else {
                ""
            }
        );
    }
    check_bands(&a.bands)?;
    let zs = conditioning(a.n)?;
    let (g, model) = load_generator(&a.model, a.threads)?;
    eprintln!("eval inpaint: {} samples with {model}", lines.len());
    let mut per: std::collections::BTreeMap<String, Totals> = Default::default();
    let mut per_band: std::collections::BTreeMap<String, Vec<Totals>> = Default::default();
    let pb = ProgressBar::new(lines.len() as u64).with_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} samples {elapsed_precise} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    for l in &lines {
        let belief = load_belief(&a.data.join(&l.part))?;
        let truth = load_image(
            &a.data.join(&l.full),
            ImageConvention::Reference,
            MODEL_RESOLUTION,
        )?
        .grid;
        let Some(robot) = central_free_cell(&belief) else {
            continue;
        };
        let p = g.predict(&belief, robot, zs, a.window)?;
        // Vector 1 + class is the one-hot of the class (room, tunnel, outdoor).
        let own = (1 + l.class).min(p.layouts.len() - 1);
        let (s, sb) = score_banded(&belief, &truth, &p, own, a.range, &a.bands);
        for key in [l.kind.clone(), "all".to_string()] {
            per.entry(key.clone()).or_default().add(&s);
            if !sb.is_empty() {
                let ts = per_band
                    .entry(key)
                    .or_insert_with(|| sb.iter().map(|_| Totals::default()).collect());
                for (t, b) in ts.iter_mut().zip(&sb) {
                    t.add(b);
                }
            }
        }
        pb.inc(1);
    }
    pb.finish_and_clear();
    super::ensure_dir(&a.out)?;
    std::fs::write(
        a.out.join("inpaint_eval.json"),
        serde_json::to_vec_pretty(&per)?,
    )?;
    let mut md = format!(
        "Free-space prediction over unknown cells within {} cells ({:.1} m) of known free space; |Z| = {}.\n\n| layout | samples | predictor | MAE | IoU | F1 |\n|---|---:|---|---:|---:|---:|\n",
        a.range,
        a.range as f64 * MODEL_RESOLUTION,
        a.n
    );
    for (k, t) in &per {
        for (name, c) in [
            ("model, z = own class", &t.model_class),
            ("model, P(free) > 0.5", &t.model_mean),
            ("unknown = free", &t.all_free),
            ("unknown = occupied", &t.all_occupied),
            ("nearest known cell", &t.nearest),
        ] {
            md.push_str(&format!(
                "| {k} | {} | {name} | {:.3} | {:.3} | {:.3} |\n",
                t.samples,
                c.mae(),
                c.iou(),
                c.f1()
            ));
        }
        if t.pairwise_n > 0 {
            md.push_str(&format!(
                "| {k} | {} | diversity: mean pairwise F1 between layouts | | | {:.3} |\n",
                t.samples,
                t.pairwise_f1_sum / t.pairwise_n as f64
            ));
        }
    }
    if !a.bands.is_empty() {
        let report = BandReport {
            bands: &a.bands,
            resolution_m: MODEL_RESOLUTION,
            per: &per_band,
        };
        std::fs::write(
            a.out.join("inpaint_eval_bands.json"),
            serde_json::to_vec_pretty(&report)?,
        )?;
        md.push_str(&bands_table(&a.bands, &per_band));
        bands_plot(&a.out.join("inpaint_eval_bands.png"), &a.bands, &per_band)?;
    }
    std::fs::write(a.out.join("inpaint_eval.md"), &md)?;
    print!("{md}");
    Ok(())
}
