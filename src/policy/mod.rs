//! The learned planner's policy network, exported by `training/cogniplan_training/export_policy.py`
//! and run with ONNX Runtime: log-probabilities over the 25 neighbour slots of a graph
//! observation ([`crate::graph::Observation`]).
//!
//! Model inputs (N = the observation's node count, no padding rows): `node_inputs` (1, N, F)
//! f32, `node_padding_mask` (1, 1, N) u8, `edge_mask` (1, N, N) u8, `current_index` (1, 1, 1)
//! i64, `current_edge` (1, 25, 1) i64, `edge_padding_mask` (1, 1, 25) u8 (1 = masked); output
//! `logp` (1, 25).

use crate::graph::{K_SLOTS, Observation};
use crate::predict::runtime;
use std::sync::Mutex;
use thiserror::Error;

/// Policy errors.
#[derive(Debug, Error)]
pub enum PolicyError {
    #[error("{0}")]
    Runtime(String),
    #[error("cannot load the policy model {what}: {reason}")]
    Model { what: String, reason: String },
    #[error("ONNX Runtime failed while running the policy: {0}")]
    Run(String),
    #[error("the observation has {got} features per node but the policy {what} takes {want}")]
    FeatureDim {
        what: String,
        got: usize,
        want: usize,
    },
}

/// A policy network session. `run` is serialised by a mutex.
pub struct PolicyModel {
    session: Mutex<ort::session::Session>,
    what: String,
    feature_dim: Option<usize>,
}

impl std::fmt::Debug for PolicyModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PolicyModel")
            .field("what", &self.what)
            .field("feature_dim", &self.feature_dim)
            .finish_non_exhaustive()
    }
}

/// The model's fixed feature count, read from its `node_inputs` input shape.
fn input_feature_dim(s: &ort::session::Session) -> Option<usize> {
    let input = s.inputs().iter().find(|i| i.name() == "node_inputs")?;
    match input.dtype() {
        ort::value::ValueType::Tensor { shape, .. } => {
            shape.get(2).copied().filter(|&d| d > 0).map(|d| d as usize)
        }
        _ => None,
    }
}

impl PolicyModel {
    /// Loads a model from bytes with `threads` intra-op threads.
    pub fn from_bytes(
        bytes: &[u8],
        what: &str,
        threads: usize,
    ) -> Result<PolicyModel, PolicyError> {
        let model_err = |reason: String| PolicyError::Model {
            what: what.to_string(),
            reason,
        };
        let session = runtime::session(bytes, what, threads).map_err(|e| match e {
            crate::predict::PredictError::Model { reason, .. } => model_err(reason),
            other => PolicyError::Runtime(other.to_string()),
        })?;
        let names: Vec<&str> = session.inputs().iter().map(|i| i.name()).collect();
        for want in [
            "node_inputs",
            "node_padding_mask",
            "edge_mask",
            "current_index",
            "current_edge",
            "edge_padding_mask",
        ] {
            if !names.contains(&want) {
                return Err(model_err(format!(
                    "it has no input '{want}' (inputs: {})",
                    names.join(", ")
                )));
            }
        }
        let feature_dim = input_feature_dim(&session);
        Ok(PolicyModel {
            session: Mutex::new(session),
            what: what.to_string(),
            feature_dim,
        })
    }

    /// Loads a model file.
    pub fn from_file(path: &std::path::Path, threads: usize) -> Result<PolicyModel, PolicyError> {
        let bytes = std::fs::read(path).map_err(|e| PolicyError::Model {
            what: path.display().to_string(),
            reason: e.to_string(),
        })?;
        Self::from_bytes(&bytes, &path.display().to_string(), threads)
    }

    /// Features per node the model takes, when its input shape fixes them.
    pub fn feature_dim(&self) -> Option<usize> {
        self.feature_dim
    }

    /// Runs the network on raw tensors (`n` nodes, `f` features): `node_inputs` n x f, `edge_mask`
    /// n x n (1 = no edge), the current index, the 25 slot indices and their mask (1 = invalid).
    #[allow(clippy::too_many_arguments)]
    pub fn run_raw(
        &self,
        n: usize,
        f: usize,
        node_inputs: Vec<f32>,
        node_padding_mask: Vec<u8>,
        edge_mask: Vec<u8>,
        current_index: i64,
        current_edge: Vec<i64>,
        edge_padding_mask: Vec<u8>,
    ) -> Result<[f32; K_SLOTS], PolicyError> {
        use ort::value::Tensor;
        let err = |e: ort::Error| PolicyError::Run(e.to_string());
        if let Some(want) = self.feature_dim.filter(|&d| d != f) {
            return Err(PolicyError::FeatureDim {
                what: self.what.clone(),
                got: f,
                want,
            });
        }
        let (n, k) = (n as i64, K_SLOTS as i64);
        let x = Tensor::from_array((vec![1, n, f as i64], node_inputs)).map_err(err)?;
        let pad = Tensor::from_array((vec![1, 1, n], node_padding_mask)).map_err(err)?;
        let edge = Tensor::from_array((vec![1, n, n], edge_mask)).map_err(err)?;
        let cur = Tensor::from_array((vec![1i64, 1, 1], vec![current_index])).map_err(err)?;
        let slots = Tensor::from_array((vec![1, k, 1], current_edge)).map_err(err)?;
        let epm = Tensor::from_array((vec![1, 1, k], edge_padding_mask)).map_err(err)?;
        let mut s = self
            .session
            .lock()
            .map_err(|_| PolicyError::Run("the session lock is poisoned".into()))?;
        let out = s
            .run(ort::inputs![
                "node_inputs" => x,
                "node_padding_mask" => pad,
                "edge_mask" => edge,
                "current_index" => cur,
                "current_edge" => slots,
                "edge_padding_mask" => epm
            ])
            .map_err(err)?;
        let v = out
            .get("logp")
            .ok_or_else(|| PolicyError::Run("the model has no output named 'logp'".into()))?;
        let (_, data) = v.try_extract_tensor::<f32>().map_err(err)?;
        let mut logp = [0f32; K_SLOTS];
        if data.len() != K_SLOTS {
            return Err(PolicyError::Run(format!(
                "output has {} values, expected {K_SLOTS}",
                data.len()
            )));
        }
        logp.copy_from_slice(data);
        Ok(logp)
    }

    /// Log-probabilities over the slots of an observation (its real nodes only).
    pub fn log_probs(&self, o: &Observation) -> Result<[f32; K_SLOTS], PolicyError> {
        let (n, f, m) = (o.n_nodes, o.feature_dim, o.max_nodes);
        let mut edge = Vec::with_capacity(n * n);
        for r in 0..n {
            edge.extend_from_slice(&o.edge_mask[r * m..r * m + n]);
        }
        self.run_raw(
            n,
            f,
            o.node_inputs[..n * f].to_vec(),
            vec![0; n],
            edge,
            o.current_index as i64,
            o.current_edge.iter().map(|&v| v as i64).collect(),
            o.edge_padding_mask.to_vec(),
        )
    }

    /// The most likely valid slot (ties: the smaller slot), `None` when no slot is valid.
    pub fn best_slot(&self, o: &Observation) -> Result<Option<usize>, PolicyError> {
        Ok(self.best_slot_and_probability(o)?.map(|(s, _)| s))
    }

    /// The most likely valid slot (ties: the smaller slot) and its probability, `None` when no
    /// slot is valid.
    pub fn best_slot_and_probability(
        &self,
        o: &Observation,
    ) -> Result<Option<(usize, f32)>, PolicyError> {
        let logp = self.log_probs(o)?;
        Ok(o.valid_slots()
            .max_by(|&a, &b| logp[a].total_cmp(&logp[b]).then(b.cmp(&a)))
            .map(|s| (s, logp[s].exp())))
    }
}
