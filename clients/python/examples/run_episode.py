#!/usr/bin/env python3
"""Runs one whole simulated exploration episode through the Gymnasium environment.

    python run_episode.py [--target 127.0.0.1:50051] [--map-kind room] [--seed 1000000]
                          [--policy greedy|random] [--max-steps 0] [--out episode.png]

The policy picks a neighbour slot each step from the observation tensors: ``greedy`` takes the
valid slot whose node has the highest utility feature (ties: the guidepost flag, then the lower
slot), ``random`` a uniformly random valid slot. Prints progress and a summary; --out writes the
final belief with the trajectory (``env.render()``).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from cogniplan_client._images import encode_png
from cogniplan_client.envs import Exploration

UTILITY, GUIDEPOST = 2, 5  # node feature columns


def greedy(obs: dict, mask: np.ndarray) -> int:
    valid = np.flatnonzero(mask)
    nodes = obs["current_edge"][valid]
    feats = obs["node_inputs"][nodes]
    order = np.lexsort((valid, -feats[:, GUIDEPOST], -feats[:, UTILITY]))
    return int(valid[order[0]])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--target", default="127.0.0.1:50051", help="gRPC host:port, or http://host:port")
    ap.add_argument("--map-kind", default="room", choices=["room", "tunnel", "outdoor"])
    ap.add_argument("--seed", type=int, default=1_000_000, help="map seed (>= 1000000: held-out maps)")
    ap.add_argument("--policy", default="greedy", choices=["greedy", "random"])
    ap.add_argument("--max-steps", type=int, default=0, help="0 = the map's default limit")
    ap.add_argument("--out", help="write the final picture here (PNG)")
    a = ap.parse_args()

    env = Exploration(a.target, map_kind=a.map_kind, max_steps=a.max_steps, render_mode="rgb_array")
    rng = np.random.default_rng(a.seed)
    try:
        obs, info = env.reset(seed=a.seed)
        print(f"{a.map_kind} seed {a.seed}: start {info['robot']}, step limit {info['max_steps']}")
        total = 0.0
        terminated = truncated = False
        while not (terminated or truncated):
            mask = env.action_masks()
            action = greedy(obs, mask) if a.policy == "greedy" else int(rng.choice(np.flatnonzero(mask)))
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            if info["steps"] % 25 == 0:
                print(f"  step {info['steps']:4d}: explored {info['explored_rate']:.1%}, travel {info['travel_m']:.1f} m")
        print(
            f"{info['status']} after {info['steps']} steps: explored {info['explored_rate']:.1%}, "
            f"travel {info['travel_m']:.1f} m, return {total:.2f}"
            + (" (truncated)" if truncated else "")
        )
        if a.out:
            img = env.render()
            assert img is not None
            with open(a.out, "wb") as f:
                f.write(encode_png(img))
            print(f"wrote {a.out}")
    finally:
        env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
