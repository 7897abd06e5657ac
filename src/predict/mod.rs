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
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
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

/// The generator (ONNX Runtime sessions of one model). One session runs one call at a time, so
/// concurrent callers (bench jobs, server requests) get a pool: a caller takes a free session, a
/// new one is made while the pool is below [`Generator::max_sessions`], else it waits for one.
pub struct Generator {
    bytes: Vec<u8>,
    what: String,
    threads: usize,
    max_sessions: usize,
    pool: Mutex<Vec<Arc<Mutex<ort::session::Session>>>>,
    next: AtomicUsize,
}

impl Generator {
    /// Loads a model from bytes with `threads` intra-op threads per session, and up to one session
    /// per `threads` of the machine's cores.
    pub fn from_bytes(bytes: &[u8], what: &str, threads: usize) -> Result<Generator, PredictError> {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        Self::with_sessions(bytes, what, threads, cores / threads.max(1))
    }

    /// Loads a model from bytes with `threads` intra-op threads per session and at most
    /// `max_sessions` sessions (at least 1; the first is made now, so a bad model fails here).
    pub fn with_sessions(
        bytes: &[u8],
        what: &str,
        threads: usize,
        max_sessions: usize,
    ) -> Result<Generator, PredictError> {
        let first = runtime::session(bytes, what, threads)?;
        Ok(Generator {
            bytes: bytes.to_vec(),
            what: what.to_string(),
            threads,
            max_sessions: max_sessions.max(1),
            pool: Mutex::new(vec![Arc::new(Mutex::new(first))]),
            next: AtomicUsize::new(0),
        })
    }

    /// The most sessions this generator makes.
    pub fn max_sessions(&self) -> usize {
        self.max_sessions
    }

    /// The sessions made so far.
    pub fn sessions(&self) -> usize {
        self.pool.lock().map_or(0, |p| p.len())
    }

    /// A session for one call: a free one, else a new one below the limit, else the next in turn
    /// (the caller then waits on its lock).
    fn session(&self) -> Result<Arc<Mutex<ort::session::Session>>, PredictError> {
        let poisoned = || PredictError::Run("the session pool lock is poisoned".into());
        let mut pool = self.pool.lock().map_err(|_| poisoned())?;
        if let Some(free) = pool.iter().find(|s| s.try_lock().is_ok()) {
            return Ok(free.clone());
        }
        if pool.len() < self.max_sessions {
            let s = Arc::new(Mutex::new(runtime::session(
                &self.bytes,
                &self.what,
                self.threads,
            )?));
            pool.push(s.clone());
            return Ok(s);
        }
        let k = self.next.fetch_add(1, Ordering::Relaxed) % pool.len();
        Ok(pool[k].clone())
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
        let session = self.session()?;
        let mut s = session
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
        let rs = resample::Resampled::new(grid, MODEL_RESOLUTION)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// One run on session-independent input (a 256x256 window, all unknown but the centre).
    fn run_once(g: &Generator) -> Vec<f32> {
        let (h, w) = (MODEL_WINDOW, MODEL_WINDOW);
        let mut belief = vec![0.5f32; h * w];
        let mut mask = vec![1.0f32; h * w];
        for y in 120..136 {
            for x in 120..136 {
                belief[y * w + x] = 1.0;
                mask[y * w + x] = 0.0;
            }
        }
        g.run(1, h, w, belief, mask, vec![1.0, 0.0, 0.0])
            .expect("a run")
    }

    #[test]
    fn a_busy_session_sends_the_next_caller_to_a_new_one_up_to_the_limit() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/models/generator.onnx");
        let bytes = std::fs::read(path).expect("models/generator.onnx");
        let g = Generator::with_sessions(&bytes, "generator.onnx", 1, 2).expect("the model loads");
        assert_eq!((g.sessions(), g.max_sessions()), (1, 2));
        let first = g.session().expect("a session");
        let on_first = run_once(&g);
        let held = first.lock().expect("the first session");
        // The first session is busy: a second is made, and the call runs there.
        let second = g.session().expect("a session");
        assert!(!Arc::ptr_eq(&first, &second));
        assert_eq!(g.sessions(), 2);
        let on_second = run_once(&g);
        assert_eq!(
            on_first, on_second,
            "every session of one model computes the same"
        );
        // At the limit no third is made.
        assert!(Arc::ptr_eq(&g.session().expect("a session"), &second));
        assert_eq!(g.sessions(), 2);
        drop(held);
        assert!(Arc::ptr_eq(&g.session().expect("a session"), &first));
        // One session at most: every caller shares it.
        let single = Generator::with_sessions(&bytes, "generator.onnx", 1, 0).expect("loads");
        let only = single.session().expect("a session");
        let _busy = only.lock().expect("the session");
        assert!(Arc::ptr_eq(&single.session().expect("a session"), &only));
        assert_eq!(single.sessions(), 1);
    }
}
