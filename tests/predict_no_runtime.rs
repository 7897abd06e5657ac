//! Without ONNX Runtime, loading a generator fails with an error that says how to fix it.

use cogniplan::predict::{Generator, PredictError};

#[test]
fn missing_runtime_library_is_a_clear_error() {
    // SAFETY: this test binary has a single test and no other threads read the environment.
    unsafe { std::env::set_var("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so.1.31.1") };
    let err = Generator::from_bytes(b"not a model", "test model", 1)
        .err()
        .expect("must fail");
    let msg = err.to_string();
    assert!(matches!(err, PredictError::Runtime(_)), "{msg}");
    assert!(msg.contains("ONNX Runtime 1.31.1 was not found"), "{msg}");
    assert!(msg.contains("fetch-onnxruntime.sh"), "{msg}");
    assert!(msg.contains("ORT_DYLIB_PATH"), "{msg}");
}
