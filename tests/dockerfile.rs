//! No Docker engine runs here, so this checks the Dockerfile against the repository: every path
//! it copies exists, it uses the same ONNX Runtime set-up script as `.ci/run`, and the runtime
//! image is non-root, exposes both ports and has a health check that the binary implements.

use std::path::Path;

fn dockerfile() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Dockerfile"))
        .expect("Dockerfile")
}

#[test]
fn copied_paths_exist_and_the_setup_script_is_the_ci_one() {
    let d = dockerfile();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for line in d
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("COPY ") && !l.contains("--from="))
    {
        let parts: Vec<&str> = line.split_whitespace().collect();
        for src in &parts[1..parts.len() - 1] {
            assert!(
                root.join(src).exists(),
                "Dockerfile copies {src}, which is not in the repository"
            );
        }
    }
    let ci = std::fs::read_to_string(root.join(".ci/run")).expect(".ci/run");
    let tests = std::fs::read_to_string(root.join("scripts/test.sh")).expect("scripts/test.sh");
    assert!(
        ci.contains("bash scripts/test.sh"),
        ".ci/run runs scripts/test.sh"
    );
    assert!(
        tests.contains("bash scripts/fetch-onnxruntime.sh"),
        "scripts/test.sh runs the set-up script"
    );
    assert!(
        d.contains("RUN bash scripts/fetch-onnxruntime.sh"),
        "the Dockerfile runs the same script"
    );
    let version =
        std::fs::read_to_string(root.join("scripts/fetch-onnxruntime.sh")).expect("script");
    assert!(version.contains("VERSION=1.31.1") && d.contains("libonnxruntime.so.1.31.1"));
}

#[test]
fn runtime_image_is_non_root_with_ports_and_health_check() {
    let d = dockerfile();
    let runtime = d.split("AS runtime").nth(1).expect("a runtime stage");
    assert!(runtime.contains("USER cogniplan"));
    assert!(runtime.contains("EXPOSE 50051 8080"));
    assert!(runtime.contains("HEALTHCHECK"));
    assert!(runtime.contains("\"cogniplan\", \"health\""));
    // The health command exists in the binary.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cogniplan"))
        .args(["health", "--help"])
        .output()
        .expect("run cogniplan");
    assert!(out.status.success());
    // And fails, with a message, when nothing listens.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_cogniplan"))
        .args([
            "health",
            "--url",
            "http://127.0.0.1:9/healthz",
            "--timeout-ms",
            "500",
        ])
        .output()
        .expect("run cogniplan");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not reachable"));
}
