//! Finding and loading ONNX Runtime (dynamically, once per process). Search order:
//! 1. `ORT_DYLIB_PATH` (a file);
//! 2. `libonnxruntime.so*` next to the executable, in `../lib` of it, and in `.ort/` of the
//!    current folder and of the source tree (where `scripts/fetch-onnxruntime.sh` puts it);
//! 3. the `onnxruntime` Python wheel's `onnxruntime/capi/` folder in the usual site-packages
//!    locations (user and system);
//! 4. `/usr/local/lib` and `/usr/lib`.
//!
//! When none is found the error lists where it looked and how to fix it.

use super::PredictError;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The ONNX Runtime version the `api-31` feature needs.
pub const ORT_VERSION: &str = "1.31.1";

static ENV: OnceLock<Result<ort::environment::Environment, String>> = OnceLock::new();

/// Library files in a folder whose name starts with `libonnxruntime.so`, best first.
fn libs_in(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("libonnxruntime.so"))
        })
        .collect();
    v.sort();
    v.reverse();
    v
}

/// Candidate folders, in search order.
fn candidate_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Ok(exe) = std::env::current_exe()
        && let Some(d) = exe.parent()
    {
        dirs.push(d.to_path_buf());
        dirs.push(d.join("../lib"));
        // target/{debug,release}/ -> the source tree's .ort/
        dirs.push(d.join("../../.ort"));
        dirs.push(d.join("../../../.ort"));
    }
    dirs.push(PathBuf::from(".ort"));
    dirs.push(PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.ort")));
    if let Some(home) = std::env::var_os("HOME") {
        let home = PathBuf::from(home);
        for py in ["python3.11", "python3.12", "python3.13"] {
            dirs.push(home.join(format!(".local/lib/{py}/site-packages/onnxruntime/capi")));
        }
    }
    for base in ["/usr/local/lib", "/usr/lib"] {
        for py in ["python3.11", "python3.12", "python3.13"] {
            dirs.push(PathBuf::from(format!(
                "{base}/{py}/site-packages/onnxruntime/capi"
            )));
            dirs.push(PathBuf::from(format!(
                "{base}/{py}/dist-packages/onnxruntime/capi"
            )));
        }
        dirs.push(PathBuf::from(base));
    }
    dirs
}

/// The library to load, or the list of places searched.
pub fn locate() -> Result<PathBuf, Vec<PathBuf>> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        let p = PathBuf::from(p);
        return if p.is_file() { Ok(p) } else { Err(vec![p]) };
    }
    let dirs = candidate_dirs();
    for d in &dirs {
        if let Some(f) = libs_in(d).into_iter().next() {
            return Ok(f);
        }
    }
    Err(dirs)
}

fn init() -> Result<ort::environment::Environment, String> {
    let path = locate().map_err(|searched| {
        format!(
            "ONNX Runtime {ORT_VERSION} was not found (searched ORT_DYLIB_PATH and {}). Run \
             `bash scripts/fetch-onnxruntime.sh` in the source tree (it puts the library from the \
             PyPI wheel onnxruntime=={ORT_VERSION} into .ort/), or set ORT_DYLIB_PATH to a \
             libonnxruntime.so of version {ORT_VERSION}.",
            searched
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    let builder = ort::init_from(&path).map_err(|e| {
        format!(
            "cannot load ONNX Runtime from {}: {e}. It must be version {ORT_VERSION}; set \
             ORT_DYLIB_PATH to another library or run `bash scripts/fetch-onnxruntime.sh`.",
            path.display()
        )
    })?;
    builder
        .with_name("cogniplan")
        .build()
        .map_err(|e| format!("cannot start ONNX Runtime from {}: {e}", path.display()))
}

/// The process-wide ONNX Runtime environment (loaded on first use).
pub fn environment() -> Result<&'static ort::environment::Environment, PredictError> {
    ENV.get_or_init(init)
        .as_ref()
        .map_err(|e| PredictError::Runtime(e.clone()))
}

/// An ONNX Runtime session of the model in `bytes` with `threads` intra-op threads. A runtime
/// that cannot load is [`PredictError::Runtime`]; a model it refuses is [`PredictError::Model`]
/// naming `what`.
pub fn session(
    bytes: &[u8],
    what: &str,
    threads: usize,
) -> Result<ort::session::Session, PredictError> {
    let env = environment()?;
    let model_err = |reason: String| PredictError::Model {
        what: what.to_string(),
        reason,
    };
    ort::session::Session::builder(env)
        .map_err(|e| model_err(e.to_string()))?
        .with_intra_threads(threads.max(1))
        .map_err(|e| model_err(e.to_string()))?
        .commit_from_memory(bytes)
        .map_err(|e| model_err(e.to_string()))
}
