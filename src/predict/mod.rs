//! Layout prediction (spec §4): the conditional inpainting generator, run once per conditioning
//! vector in one batched ONNX Runtime call, its outputs post-processed into binary layouts, and
//! their per-cell mean (P(free), the uncertainty map) and max.
//!
//! The pure parts (input building per axis, windowing, post-processing) are in [`input`] and
//! [`post`]; [`runtime`] finds and loads ONNX Runtime; [`Generator`] wraps the session.

pub mod embedded;
pub mod eval;
pub mod input;
pub mod post;
pub mod resample;
pub mod runtime;

use crate::map::{OccupancyGrid, Pos};
use std::sync::Mutex;
use thiserror::Error;

/// Prediction errors. Each says what to do next.
#[derive(Debug, Error)]
pub enum PredictError {
    #[error("{0}")]
    Runtime(String),
    #[error("cannot load the generator model {what}: {reason}")]
    Model { what: String, reason: String },
    #[error("ONNX Runtime failed while predicting: {0}")]
    Run(String),
    #[error("invalid prediction request: {0}")]
    Invalid(String),
}

/// The generator model window (cells); larger maps are windowed around the robot.
pub const MODEL_WINDOW: usize = 256;
/// The cell size the generator was trained on (metres).
pub const MODEL_RESOLUTION: f64 = 0.4;

/// The conditioning vectors of spec §4.3 (room, tunnel, outdoor mixtures), in order.
pub const Z_VECTORS: [[f32; 3]; 7] = [
    [0.333, 0.333, 0.333],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.6, 0.2, 0.2],
    [0.2, 0.6, 0.2],
    [0.2, 0.2, 0.6],
];

/// The conditioning set of size `n`: |Z| = 1, 4 or 7 (spec §4.3); other sizes up to 7 take the
/// first `n` vectors.
pub fn conditioning(n: usize) -> Result<&'static [[f32; 3]], PredictError> {
    if n == 0 || n > Z_VECTORS.len() {
        return Err(PredictError::Invalid(format!(
            "number of predictions must be 1..=7 (|Z| = 1, 4 or 7 in the paper), got {n}"
        )));
    }
    Ok(&Z_VECTORS[..n])
}

/// The generator session (ONNX Runtime). `run` is serialised by a mutex.
pub struct Generator {
    session: Mutex<ort::session::Session>,
}

impl Generator {
    /// Loads a model from bytes with `threads` intra-op threads.
    pub fn from_bytes(bytes: &[u8], what: &str, threads: usize) -> Result<Generator, PredictError> {
        let session = runtime::session(bytes, what, threads)?;
        Ok(Generator {
            session: Mutex::new(session),
        })
    }

    /// Loads a model file.
    pub fn from_file(path: &std::path::Path, threads: usize) -> Result<Generator, PredictError> {
        let bytes = std::fs::read(path).map_err(|e| PredictError::Model {
            what: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_bytes(&bytes, &path.display().to_string(), threads)
    }

    /// One batched call: `belief` and `mask` are (n, h, w) row-major, `z` is (n, 3); returns the
    /// raw generator output (n, h, w).
    pub fn run(
        &self,
        n: usize,
        h: usize,
        w: usize,
        belief: Vec<f32>,
        mask: Vec<f32>,
        z: Vec<f32>,
    ) -> Result<Vec<f32>, PredictError> {
        use ort::value::Tensor;
        let run_err = |e: ort::Error| PredictError::Run(e.to_string());
        if belief.len() != n * h * w || mask.len() != n * h * w || z.len() != n * 3 {
            return Err(PredictError::Invalid(
                "input sizes do not match (n, h, w)".into(),
            ));
        }
        let shape = vec![n as i64, 1, h as i64, w as i64];
        let b = Tensor::from_array((shape.clone(), belief)).map_err(run_err)?;
        let m = Tensor::from_array((shape, mask)).map_err(run_err)?;
        let zt = Tensor::from_array((vec![n as i64, 3], z)).map_err(run_err)?;
        let mut s = self
            .session
            .lock()
            .map_err(|_| PredictError::Run("the session lock is poisoned".into()))?;
        let out = s
            .run(ort::inputs!["belief" => b, "mask" => m, "z" => zt])
            .map_err(run_err)?;
        let v = out
            .get("out")
            .ok_or_else(|| PredictError::Run("the model has no output named 'out'".into()))?;
        let (_, data) = v.try_extract_tensor::<f32>().map_err(run_err)?;
        if data.len() != n * h * w {
            return Err(PredictError::Run(format!(
                "output has {} values, expected {}",
                data.len(),
                n * h * w
            )));
        }
        Ok(data.to_vec())
    }

    /// Predicts `n` layouts (|Z| = n, spec §4.3) of a grid of any cell size: grids at the model's
    /// 0.4 m directly, others on a 0.4 m copy mapped back ([`resample`]).
    pub fn predict_any(
        &self,
        grid: &OccupancyGrid,
        robot: Pos,
        n: usize,
    ) -> Result<post::Prediction, PredictError> {
        let zs = conditioning(n)?;
        if (grid.resolution() - MODEL_RESOLUTION).abs() <= 1e-6 {
            return self.predict(grid, robot, zs, MODEL_WINDOW);
        }
        let rs = resample::Resampled::new(grid, MODEL_RESOLUTION);
        let coarse = self.predict(&rs.coarse, rs.to_coarse(robot), zs, MODEL_WINDOW)?;
        Ok(rs.back(grid, &coarse))
    }

    /// Predicts layouts of `belief` around `robot` with the conditioning vectors `zs`.
    pub fn predict(
        &self,
        belief: &OccupancyGrid,
        robot: Pos,
        zs: &[[f32; 3]],
        window: usize,
    ) -> Result<post::Prediction, PredictError> {
        let inp = input::ModelInput::build(belief, robot, window)?;
        let n = zs.len();
        let (h, w) = (inp.height, inp.width);
        let mut b = Vec::with_capacity(n * h * w);
        let mut m = Vec::with_capacity(n * h * w);
        for _ in 0..n {
            b.extend_from_slice(&inp.belief);
            m.extend_from_slice(&inp.mask);
        }
        let z: Vec<f32> = zs.iter().flatten().copied().collect();
        let out = self.run(n, h, w, b, m, z)?;
        Ok(post::postprocess(belief, &inp, &out, n))
    }
}
