"""Export the policy network to ONNX and check ONNX Runtime against PyTorch.

    python -m cogniplan_training.export_policy --checkpoint /work/runs/bc/latest.pt \\
        --out ../models --name explore --golden-data /work/data/bc/round0

Several ``--checkpoint``s export one ensemble: the mean of the members' action probabilities.

Writes ``NAME.onnx`` with inputs ``node_inputs`` (1, N, F) float32, ``node_padding_mask``
(1, 1, N) uint8, ``edge_mask`` (1, N, N) uint8, ``current_index`` (1, 1, 1) int64,
``current_edge`` (1, 25, 1) int64, ``edge_padding_mask`` (1, 1, 25) uint8 (1 = masked, as the
server's tensors) and output ``logp`` (1, 25); N is dynamic; dense attention. Checks ONNX Runtime
against PyTorch on recorded observations (max abs diff of the valid slots' log-probabilities
< 1e-4 and the same argmax) and saves them with PyTorch's outputs as ``NAME_golden.bin`` +
``.json`` for the Rust test.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from .imitate import batch_tensors, load_policy, load_samples
from .policy_net import PolicyNet

INPUTS = ["node_inputs", "node_padding_mask", "edge_mask", "current_index", "current_edge", "edge_padding_mask"]


class Exported(torch.nn.Module):
    def __init__(self, net: PolicyNet):
        super().__init__()
        self.net = net

    def forward(self, node_inputs, node_padding_mask, edge_mask, current_index, current_edge, edge_padding_mask):
        return self.net(node_inputs, node_padding_mask.bool(), edge_mask.bool(), current_index, current_edge,
                        edge_padding_mask.bool(), attention="dense")


class Ensemble(torch.nn.Module):
    """Several policies as one: the mean of their action probabilities (as log-probabilities)."""

    def __init__(self, nets: list[PolicyNet]):
        super().__init__()
        self.members = torch.nn.ModuleList(Exported(n) for n in nets)

    def forward(self, *inputs):
        logps = torch.stack([m(*inputs) for m in self.members])  # (M, 1, K)
        top = logps.max(dim=0).values  # finite: log(mean(exp)) without exp underflow at masked slots
        return top + torch.log(torch.exp(logps - top).mean(dim=0))


def onnx_inputs(sample: dict) -> dict:
    x, pad, edge, cur, slots, epm = batch_tensors([sample])
    return {"node_inputs": x.numpy(), "node_padding_mask": pad.numpy().astype(np.uint8),
            "edge_mask": edge.numpy().astype(np.uint8), "current_index": cur.numpy(),
            "current_edge": slots.numpy(), "edge_padding_mask": epm.numpy().astype(np.uint8)}


def export(checkpoints: list[str], out_dir: str, name: str, golden_data: list[str], n_golden: int = 3,
           opset: int = 17) -> dict:
    import onnxruntime as ort

    nets = [load_policy(c) for c in checkpoints]
    net = nets[0]
    if any(n.cfg.to_dict() != net.cfg.to_dict() for n in nets):
        raise SystemExit("ensemble members must share one network configuration")
    model = (Exported(net) if len(nets) == 1 else Ensemble(nets)).eval()
    samples, labels = load_samples(golden_data)
    if not samples:
        raise SystemExit(f"no recorded observations in {golden_data}")
    rng = np.random.default_rng(0)
    picks = rng.choice(len(samples), size=min(n_golden, len(samples)), replace=False)
    example = onnx_inputs(samples[int(picks[0])])
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.onnx"
    dyn = {"node_inputs": {1: "n"}, "node_padding_mask": {2: "n"}, "edge_mask": {1: "n", 2: "n"}}
    torch.onnx.export(model, tuple(torch.from_numpy(example[k]) for k in INPUTS), str(path), input_names=INPUTS,
                      output_names=["logp"], dynamic_axes=dyn, opset_version=opset, dynamo=False)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    golden, max_diff = [], 0.0
    for i in picks:
        inp = onnx_inputs(samples[int(i)])
        with torch.no_grad():
            ref = model(*(torch.from_numpy(inp[k]) for k in INPUTS)).numpy()
        got = sess.run(["logp"], inp)[0]
        valid = inp["edge_padding_mask"].reshape(-1) == 0
        d = float(np.abs(ref.reshape(-1)[valid] - got.reshape(-1)[valid]).max())
        max_diff = max(max_diff, d)
        if int(ref.argmax()) != int(got.argmax()):
            raise SystemExit(f"ONNX Runtime and PyTorch pick different slots on sample {i}")
        golden.append((inp, ref.reshape(-1), int(labels[i])))
    if max_diff >= 1e-4:
        raise SystemExit(f"ONNX Runtime differs from PyTorch by {max_diff:.2e} (>= 1e-4)")
    # Golden file: per sample, its arrays in INPUTS order then logp, little-endian, concatenated.
    blob, index = bytearray(), []
    for inp, ref, label in golden:
        entry = {"n": int(inp["node_inputs"].shape[1]), "f": int(inp["node_inputs"].shape[2]),
                 "offset": len(blob), "label": label, "argmax": int(ref.argmax())}
        for k in INPUTS:
            blob += np.ascontiguousarray(inp[k]).tobytes()
        blob += ref.astype(np.float32).tobytes()
        index.append(entry)
    (out / f"{name}_golden.bin").write_bytes(bytes(blob))
    meta = {"inputs": INPUTS, "dtypes": ["f32", "u8", "u8", "i64", "i64", "u8"], "output": "logp",
            "samples": index, "max_abs_diff_ort_vs_torch": max_diff}
    (out / f"{name}_golden.json").write_text(json.dumps(meta, indent=1))
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    params = sum(p.numel() for p in model.parameters())
    return {"file": path.name, "sha256": sha, "parameters": params, "opset": opset, "members": len(nets),
            "max_abs_diff_ort_vs_torch": max_diff, "config": net.cfg.to_dict()}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", action="append", required=True,
                    help="a policy checkpoint; give several for an ensemble (mean of their action probabilities)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--name", default="explore")
    ap.add_argument("--golden-data", action="append", required=True)
    ap.add_argument("--opset", type=int, default=17)
    a = ap.parse_args(argv)
    print(json.dumps(export(a.checkpoint, a.out, a.name, a.golden_data, opset=a.opset), indent=1))


if __name__ == "__main__":
    main()
