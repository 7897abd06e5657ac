//! Models embedded in the binary at build time (`models/generator.onnx`, present when the build
//! script found it), so `cogniplan serve` and `cogniplan predict` work from any folder, and
//! their expected sha256 from `models/manifest.json`.

/// `pub const $name: Option<&[u8]>`: the bytes of `models/$file` when the build script set
/// `cfg($cfg)` (the file existed at build time), else `None`.
macro_rules! embedded_model {
    ($(#[$doc:meta])* $name:ident, $cfg:ident, $file:literal) => {
        $(#[$doc])*
        #[cfg($cfg)]
        pub const $name: Option<&[u8]> =
            Some(include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/models/", $file)));
        $(#[$doc])*
        #[cfg(not($cfg))]
        pub const $name: Option<&[u8]> = None;
    };
}

embedded_model!(
    /// The embedded generator model, if the binary was built with one.
    GENERATOR,
    cogniplan_embedded_generator,
    "generator.onnx"
);
embedded_model!(
    /// The embedded exploration policy (`models/explore.onnx`), if the binary was built with one.
    EXPLORE,
    cogniplan_embedded_explore,
    "explore.onnx"
);
embedded_model!(
    /// The embedded navigation policy (`models/navigate.onnx`), if the binary was built with one.
    NAVIGATE,
    cogniplan_embedded_navigate,
    "navigate.onnx"
);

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
