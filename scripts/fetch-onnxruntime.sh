#!/usr/bin/env bash
# Puts ONNX Runtime's shared library (from the PyPI wheel onnxruntime==1.31.1) into .ort/ of the
# source tree, where cogniplan finds it. Needs python3 with pip; takes a few seconds.
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION=1.31.1
if ls .ort/libonnxruntime.so.${VERSION} >/dev/null 2>&1; then
  exit 0
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m pip download --quiet --no-deps --only-binary=:all: -d "$tmp" "onnxruntime==${VERSION}"
mkdir -p .ort
python3 - "$tmp" "$VERSION" <<'PY'
import glob, sys, zipfile
tmp, version = sys.argv[1], sys.argv[2]
wheel = glob.glob(f"{tmp}/onnxruntime-{version}-*.whl")[0]
with zipfile.ZipFile(wheel) as z:
    name = f"onnxruntime/capi/libonnxruntime.so.{version}"
    with z.open(name) as src, open(f".ort/libonnxruntime.so.{version}", "wb") as dst:
        dst.write(src.read())
PY
echo "ONNX Runtime ${VERSION} in .ort/"
