//! Models embedded in the binary at build time (`models/generator.onnx`, present when the build
//! script found it), so `cogniplan serve` and `cogniplan predict` work from any folder, and
//! their expected sha256 from `models/manifest.json`.

/// The embedded generator model, if the binary was built with one.
#[cfg(cogniplan_embedded_generator)]
pub const GENERATOR: Option<&[u8]> = Some(include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/models/generator.onnx"
)));
/// The embedded generator model, if the binary was built with one.
#[cfg(not(cogniplan_embedded_generator))]
pub const GENERATOR: Option<&[u8]> = None;

/// The embedded exploration policy (`models/explore.onnx`), if the binary was built with one.
#[cfg(cogniplan_embedded_explore)]
pub const EXPLORE: Option<&[u8]> = Some(include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/models/explore.onnx"
)));
/// The embedded exploration policy (`models/explore.onnx`), if the binary was built with one.
#[cfg(not(cogniplan_embedded_explore))]
pub const EXPLORE: Option<&[u8]> = None;
/// The embedded navigation policy (`models/navigate.onnx`), if the binary was built with one.
#[cfg(cogniplan_embedded_navigate)]
pub const NAVIGATE: Option<&[u8]> = Some(include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/models/navigate.onnx"
)));
/// The embedded navigation policy (`models/navigate.onnx`), if the binary was built with one.
#[cfg(not(cogniplan_embedded_navigate))]
pub const NAVIGATE: Option<&[u8]> = None;

/// The embedded `models/manifest.json`, if the binary was built with a model.
#[cfg(cogniplan_embedded_generator)]
pub const MANIFEST: Option<&str> = Some(include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/models/manifest.json"
)));
/// The embedded `models/manifest.json`, if the binary was built with a model.
#[cfg(not(cogniplan_embedded_generator))]
pub const MANIFEST: Option<&str> = None;

/// The sha256 that the manifest records for model `name` (`models.<name>.sha256`): from
/// `dir/manifest.json` when a models folder is given, else from the embedded manifest.
pub fn manifest_sha256(name: &str, dir: Option<&std::path::Path>) -> Option<String> {
    let text = match dir {
        Some(d) => std::fs::read_to_string(d.join("manifest.json")).ok()?,
        None => MANIFEST?.to_string(),
    };
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("models")?
        .get(name)?
        .get("sha256")?
        .as_str()
        .map(str::to_string)
}
