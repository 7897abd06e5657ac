//! The generator through the real ONNX Runtime (fetched by scripts/fetch-onnxruntime.sh).

use cogniplan::map::{Cell, Pos};
use cogniplan::predict::{Generator, PredictError, conditioning};
use std::path::PathBuf;

#[test]
fn corrupted_or_missing_model_is_a_clear_error() {
    let err = Generator::from_bytes(b"\x08\x07garbage, not an ONNX protobuf", "corrupt.onnx", 1)
        .err()
        .expect("must fail");
    assert!(matches!(err, PredictError::Model { .. }), "{err}");
    assert!(err.to_string().contains("corrupt.onnx"), "{err}");
    let err = Generator::from_file(std::path::Path::new("/nonexistent/generator.onnx"), 1)
        .err()
        .expect("must fail");
    assert!(
        err.to_string().contains("/nonexistent/generator.onnx"),
        "{err}"
    );
    assert!(conditioning(0).is_err() && conditioning(8).is_err());
    assert_eq!(conditioning(4).unwrap().len(), 4);
}

/// The folder holding generator.onnx and its golden pair (COGNIPLAN_MODELS or models/).
fn models() -> PathBuf {
    std::env::var_os("COGNIPLAN_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/models")))
}

fn read_f32(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

#[test]
fn rust_output_equals_the_training_codes_golden_output() {
    let dir = models();
    let g = Generator::from_file(&dir.join("generator.onnx"), 1).unwrap();
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("generator_golden.json")).unwrap()).unwrap();
    let (n, h, w) = (
        meta["n"].as_u64().unwrap() as usize,
        meta["h"].as_u64().unwrap() as usize,
        meta["w"].as_u64().unwrap() as usize,
    );
    let all = read_f32(&std::fs::read(dir.join("generator_golden.bin")).unwrap());
    let plane = n * h * w;
    let (b, rest) = all.split_at(plane);
    let (m, rest) = rest.split_at(plane);
    let (z, expect) = rest.split_at(n * 3);
    let got = g.run(n, h, w, b.to_vec(), m.to_vec(), z.to_vec()).unwrap();
    let worst = got
        .iter()
        .zip(expect)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "max abs diff {worst}");
}

#[test]
fn predictions_keep_known_cells_and_probabilities_in_range() {
    use cogniplan::sim::worlds::{WorldSpec, generate};
    use cogniplan::sim::{LayoutKind, Lidar};
    let g = Generator::from_file(&models().join("generator.onnx"), 2).unwrap();
    let world = generate(&WorldSpec::new(LayoutKind::Room, 1_000_003)).unwrap();
    let mut belief = world.grid.like(Cell::Unknown);
    Lidar::default().scan(&world.grid, &mut belief, world.start);
    let p = g
        .predict(&belief, world.start, conditioning(4).unwrap(), 256)
        .unwrap();
    assert_eq!(p.layouts.len(), 4);
    for l in &p.layouts {
        for (a, k) in l.cells().iter().zip(belief.cells()) {
            if *k != Cell::Unknown {
                assert_eq!(a, k);
            }
        }
    }
    assert!(p.p_free.values().iter().all(|v| (0.0..=1.0).contains(v)));
    let distinct = (1..4).filter(|&i| p.layouts[i] != p.layouts[0]).count();
    assert!(distinct >= 1, "|Z| = 4 gave one layout only");
    assert_eq!(
        p.max.get(Pos::new(world.start.x, world.start.y)),
        Some(Cell::Free)
    );
}

#[test]
fn the_embedded_model_is_the_committed_one() {
    use cogniplan::predict::embedded;
    use sha2::Digest;
    let bytes = embedded::GENERATOR.expect("the binary embeds models/generator.onnx");
    let file = std::fs::read(models().join("generator.onnx")).unwrap();
    if std::env::var_os("COGNIPLAN_MODELS").is_none() {
        assert_eq!(bytes, &file[..]);
    }
    let sha: String = sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(
        embedded::manifest_sha256("generator", None).as_deref(),
        Some(sha.as_str())
    );
    // And it loads.
    Generator::from_bytes(bytes, "embedded generator", 1).unwrap();
}
