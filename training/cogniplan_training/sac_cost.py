"""The cost of one discrete-SAC gradient step on recorded states, to size a run before starting it.

    python -m cogniplan_training.sac_cost --data /work/data/nav/round7rc \\
        --policy checkpoints/nav2/latest.pt --q-embed 32 --q-layers 2

A step is what ``sac.Trainer.update`` does: the policy, Q1 and Q2 forward and backward, the
no-grad target pass on the next states, and three Adam steps. Transitions pair each stored state
with the next stored one (rewards and actions are placeholders: they do not change the cost).
Navigation states serve as their own critic observation, as in ``sac.py``.
"""

from __future__ import annotations

import argparse
import copy
import os
import time
from pathlib import Path

import numpy as np
import torch

from .imitate import load_samples_file
from .policy_net import NetConfig, PolicyNet, QNet
from .sac import Nets, Transition, sac_losses


def step_seconds(samples: list[dict], policy: PolicyNet, qcfg: NetConfig, batch: int, reps: int,
                 attention: str, seed: int) -> list[float]:
    """Wall seconds of ``reps`` gradient steps (the first one included: callers drop it)."""
    torch.manual_seed(seed)
    q1, q2 = QNet(qcfg), QNet(qcfg)
    n = Nets(policy, q1, q2, copy.deepcopy(q1), copy.deepcopy(q2),
             torch.tensor(-2.0, requires_grad=True))
    opts = [torch.optim.Adam(m.parameters(), lr=1e-5) for m in (policy, q1, q2)]
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(reps):
        idx = rng.choice(len(samples) - 1, size=min(batch, len(samples) - 1), replace=False)
        b = [Transition(samples[i], samples[i], 0, 1.0, False, samples[i + 1], samples[i + 1])
             for i in idx]
        t = time.perf_counter()
        L = sac_losses(n, b, 0.1, 1.0, attention)
        for o in opts:
            o.zero_grad()
        for k in ("policy", "q1", "q2"):
            L[k].backward()
        for o in opts:
            o.step()
        out.append(time.perf_counter() - t)
    return out


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="a folder of collected episode files (*.npz)")
    ap.add_argument("--policy", required=True, help="an imitation or SAC checkpoint")
    ap.add_argument("--files", type=int, default=10, help="episode files to read")
    ap.add_argument("--q-embed", type=int, default=0, help="critic width (0 = the policy's)")
    ap.add_argument("--q-heads", type=int, default=0)
    ap.add_argument("--q-layers", type=int, default=0)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--reps", type=int, default=4)
    ap.add_argument("--attention", default="gathered", choices=["gathered", "dense"])
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.reps < 2:
        raise SystemExit("--reps must be at least 2 (the first step is a warm-up)")
    torch.set_num_threads(a.threads)
    files = sorted(Path(a.data).glob("*.npz"))[: a.files]
    if not files:
        raise SystemExit(f"{a.data}: no episode files (*.npz)")
    samples = [s for f in files for s in load_samples_file(f)[0]]
    if len(samples) < 2:
        raise SystemExit(f"{a.data}: fewer than 2 stored states")
    ck = torch.load(a.policy, map_location="cpu", weights_only=False)
    pcfg = NetConfig(**ck["config"])
    policy = PolicyNet(pcfg)
    policy.load_state_dict(ck["policy"])
    qcfg = NetConfig(feature_dim=pcfg.feature_dim, embed=a.q_embed or pcfg.embed,
                     heads=a.q_heads or pcfg.heads, layers=a.q_layers or pcfg.layers,
                     ff_mult=pcfg.ff_mult)
    nodes = np.array([len(s["x"]) for s in samples])
    ts = step_seconds(samples, policy, qcfg, a.batch, a.reps, a.attention, a.seed)
    print(f"{len(samples)} states from {len(files)} files, nodes median {int(np.median(nodes))}, "
          f"max {nodes.max()}; policy {pcfg.embed}/{pcfg.heads}/{pcfg.layers}, critic "
          f"{qcfg.embed}/{qcfg.heads}/{qcfg.layers} (embed/heads/layers), batch {a.batch}, "
          f"{a.attention} attention, {a.threads} threads")
    print(f"gradient step: {np.mean(ts[1:]):.2f} s mean over {len(ts) - 1} after a warm-up "
          f"({', '.join(f'{t:.2f}' for t in ts)})")


if __name__ == "__main__":
    main()
