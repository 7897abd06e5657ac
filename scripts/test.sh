#!/usr/bin/env bash
# The project's tests (what .ci/run and the README run): ONNX Runtime into .ort/, the Rust tests,
# then the Python client's tests and the ROS 1 bridge's end-to-end tests (a real ROS master,
# Debian packages installed by the script) against the freshly built server binary.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/fetch-onnxruntime.sh
cargo test
# `cargo test` has just built the server binary for the integration tests (test profile,
# target/debug/cogniplan); the clients' tests use that one. A separate `cargo build` would
# rebuild 45 crates in the dev profile (about 3 minutes of CI) for no other gain.
test -x target/debug/cogniplan || { echo "target/debug/cogniplan was not built by cargo test" >&2; exit 1; }
COGNIPLAN_BIN="$PWD/target/debug/cogniplan" bash clients/python/run-tests.sh -q
COGNIPLAN_BIN="$PWD/target/debug/cogniplan" bash clients/ros/run-tests.sh
