//! Build script: compiles `proto/cogniplan/v1/planner.proto` with protox (a pure-Rust protobuf
//! compiler, so no `protoc` is needed) into tonic/prost code plus the descriptor set served by
//! gRPC reflection, and embeds `models/generator.onnx`, `models/explore.onnx` and
//! `models/navigate.onnx` when they exist.

use prost::Message;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = "proto/cogniplan/v1/planner.proto";
    println!("cargo:rerun-if-changed={proto}");
    let fds = protox::compile([proto], ["proto"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("cogniplan_descriptor.bin"), fds.encode_to_vec())?;
    tonic_prost_build::configure()
        .build_client(true)
        .build_server(true)
        .codec_path("crate::service::codec::Proto")
        .compile_fds(fds)?;

    println!("cargo::rustc-check-cfg=cfg(cogniplan_embedded_generator)");
    println!("cargo:rerun-if-changed=models/generator.onnx");
    println!("cargo:rerun-if-changed=models/manifest.json");
    println!("cargo:rerun-if-changed=models");
    if std::path::Path::new("models/generator.onnx").exists() {
        println!("cargo:rustc-cfg=cogniplan_embedded_generator");
    }
    for (file, cfg) in [
        ("models/explore.onnx", "cogniplan_embedded_explore"),
        ("models/navigate.onnx", "cogniplan_embedded_navigate"),
    ] {
        println!("cargo::rustc-check-cfg=cfg({cfg})");
        println!("cargo:rerun-if-changed={file}");
        if std::path::Path::new(file).exists() {
            println!("cargo:rustc-cfg={cfg}");
        }
    }
    Ok(())
}
