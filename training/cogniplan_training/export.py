"""Export the inpainting generator to ONNX and check ONNX Runtime against PyTorch.

    python -m cogniplan_training.export --checkpoint /work/runs/gen1/latest.pt --out models/

Writes `generator.onnx` (inputs `belief` (N,1,H,W), `mask` (N,1,H,W), `z` (N,3); output `out`
(N,1,H,W); dynamic N, H, W with H and W multiples of 4; opset 17), checks ONNX Runtime's output
against PyTorch's on random inputs (max abs diff < 1e-4, else it fails), and saves a golden
input/output pair (`generator_golden.bin` + `.json`) for the Rust tests.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from .inpaint import Z_VECTORS, Generator


class Exported(torch.nn.Module):
    def __init__(self, g: Generator):
        super().__init__()
        self.g = g

    def forward(self, belief, mask, z):
        return self.g(belief, mask, z)


def golden_inputs(seed: int, n: int, h: int, w: int):
    """A belief-like random input: free/occupied/unknown cells with the matching mask."""
    rng = np.random.default_rng(seed)
    v = rng.choice(np.array([255, 1, 127], np.uint8), size=(n, 1, h, w), p=[0.45, 0.15, 0.4])
    belief = (v.astype(np.float32) / 255.0 * 2.0 - 1.0).astype(np.float32)
    mask = (v == 127).astype(np.float32)
    z = np.array([Z_VECTORS[i % len(Z_VECTORS)] for i in range(n)], np.float32)
    return belief, mask, z


def export(checkpoint: str, out_dir: str, opset: int = 17) -> dict:
    ck = torch.load(checkpoint, map_location="cpu", weights_only=False)
    g = Generator(ck["config"]["ngf"])
    g.load_state_dict(ck["generator"])
    g.eval()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "generator.onnx"
    b, m, z = golden_inputs(0, 2, 64, 48)
    torch.onnx.export(
        Exported(g),
        (torch.from_numpy(b), torch.from_numpy(m), torch.from_numpy(z)),
        str(path),
        input_names=["belief", "mask", "z"],
        output_names=["out"],
        dynamic_axes={"belief": {0: "n", 2: "h", 3: "w"}, "mask": {0: "n", 2: "h", 3: "w"},
                      "z": {0: "n"}, "out": {0: "n", 2: "h", 3: "w"}},
        opset_version=opset,
        dynamo=False,
    )
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    worst = 0.0
    for seed, (n, h, w) in enumerate([(1, 64, 64), (4, 96, 128), (7, 60, 100), (2, 252, 252)]):
        b, m, z = golden_inputs(seed, n, h, w)
        with torch.no_grad():
            ref = g(torch.from_numpy(b), torch.from_numpy(m), torch.from_numpy(z)).numpy()
        got = sess.run(["out"], {"belief": b, "mask": m, "z": z})[0]
        worst = max(worst, float(np.abs(ref - got).max()))
    if worst >= 1e-4:
        raise SystemExit(f"ONNX Runtime differs from PyTorch by {worst:.2e} (>= 1e-4)")
    b, m, z = golden_inputs(100, 4, 64, 64)
    with torch.no_grad():
        ref = g(torch.from_numpy(b), torch.from_numpy(m), torch.from_numpy(z)).numpy()
    # Golden pair for the Rust tests: little-endian f32 arrays belief, mask, z, out, concatenated.
    blob = b"".join(a.astype("<f4").tobytes() for a in (b, m, z, ref))
    (out / "generator_golden.bin").write_bytes(blob)
    (out / "generator_golden.json").write_text(json.dumps(
        {"n": 4, "h": 64, "w": 64, "order": ["belief", "mask", "z", "out"], "dtype": "float32-le"}))
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    info = {"file": "generator.onnx", "sha256": sha, "opset": opset, "max_abs_diff_ort_vs_torch": worst,
            "iteration": ck["iteration"], "wall_s": ck["wall_s"], "n_params": ck.get("n_params"),
            "config": ck["config"]}
    print(json.dumps({k: v for k, v in info.items() if k != "config"}, indent=2))
    return info


def write_manifest(out_dir: str, info: dict, record: str | None) -> Path:
    """Adds (or replaces) the generator's entry of `out_dir/manifest.json`: the export facts plus
    the training record (commands, seeds, data, iterations, wall time, hardware) from `record`."""
    path = Path(out_dir) / "manifest.json"
    manifest = json.loads(path.read_text()) if path.exists() else {"models": {}}
    entry = dict(info)
    if record:
        entry["training"] = json.loads(Path(record).read_text())
    manifest.setdefault("models", {})["generator"] = entry
    path.write_text(json.dumps(manifest, indent=2) + "\n")
    return path


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", default="models")
    ap.add_argument("--opset", type=int, default=17)
    ap.add_argument("--record", help="training record JSON to put into manifest.json")
    a = ap.parse_args(argv)
    info = export(a.checkpoint, a.out, a.opset)
    print(f"wrote {write_manifest(a.out, info, a.record)}")


if __name__ == "__main__":
    main()
