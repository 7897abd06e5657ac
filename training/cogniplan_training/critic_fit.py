"""Offline critic fit: can a Q network learn the value of exploration from recorded episodes?

``sac.py --dump-dir DIR`` writes each terminated episode's critic observations, taken slots and
returns-to-go. This script splits those episodes into a fit set and a test set (by episode: every
``test_every``-th seed from the smallest is a test episode), regresses one ``QNet`` at the taken slot onto
the return-to-go (the Monte-Carlo loss of ``sac.py --mc-steps``) and scores it (or, with
``--ema D``, a moving average of its weights) on the test episodes:

* ``r2_episode_median``: the median over test episodes of 1 − MSE / Var of that episode's
  returns-to-go (``sac.critic_r2``'s score, which a per-map offset fails);
* ``r2_pooled``: the same over all test transitions together;
* ``rmse`` overall and per kind.

The fit saves ``OUT/critic.pt`` (weights, moving average, Adam and sampler states, the log so
far) at every evaluation and resumes from it when started again with the same ``--out``.

For reference it also fits, by least squares on the fit set, linear models of hand-made global
features of the critic observation (the number of unexplored ground-truth nodes, the summed
positive utility, the node count and a constant; then also the spread of the unexplored nodes)
and scores them the same way, with a yardstick that is told each test episode's total.

    python -m cogniplan_training.critic_fit --data /work/data/critic19200 --out /work/runs/cfit-sum \\
        --pool sum --steps 1500 --embed 32 --heads 4 --layers 2 --seed 0
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import os
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from .policy_net import NetConfig, QNet
from .sac import _forward, polyak, returns_to_go


def load_episodes(data: Path) -> list[dict]:
    """Every ``*.pt`` episode of ``sac.dump_episode`` under ``data``, sorted by seed."""
    eps = [torch.load(p, map_location="cpu", weights_only=False) for p in sorted(data.glob("*.pt"))]
    if not eps:
        raise FileNotFoundError(f"no episode files (*.pt) under {data}")
    return sorted(eps, key=lambda e: e["seed"])


def split(eps: list[dict], test_every: int) -> tuple[list[dict], list[dict]]:
    """An episode is a test episode when (its seed − the smallest seed) % test_every == 0, so a
    gap in the seeds (an episode cut off) does not move the others between the sets."""
    if test_every < 2:
        raise ValueError("test_every must be at least 2")
    s0 = min(e["seed"] for e in eps)
    test = [e for e in eps if (e["seed"] - s0) % test_every == 0]
    fit = [e for e in eps if (e["seed"] - s0) % test_every != 0]
    return fit, test


def global_features(c: dict) -> np.ndarray:
    """[unexplored ground-truth nodes / 100, summed positive utility, nodes / 100, 1] of one critic
    observation (features of spec §6.2: column 2 is u/62, column 4 the explored flag s)."""
    x = c["x"]
    return np.array([(x[:, 4] < 0.5).sum() / 100.0, np.clip(x[:, 2], 0, None).sum(), len(x) / 100.0, 1.0])


def scores(pred: list[np.ndarray], eps: list[dict]) -> dict:
    """R² per episode (median), R² pooled, RMSE overall and per kind."""
    per_ep, kinds = [], {}
    all_p, all_g = [], []
    for p, e in zip(pred, eps):
        g = np.asarray(e["g"], dtype=np.float64)
        var = g.var()
        if len(g) >= 2 and var > 0:
            per_ep.append(1.0 - ((p - g) ** 2).mean() / var)
        kinds.setdefault(e["kind"], []).append((p - g) ** 2)
        all_p.append(p)
        all_g.append(g)
    p, g = np.concatenate(all_p), np.concatenate(all_g)
    return {"r2_episode_median": float(np.median(per_ep)) if per_ep else math.nan,
            "r2_pooled": float(1.0 - ((p - g) ** 2).mean() / g.var()),
            "rmse": float(np.sqrt(((p - g) ** 2).mean())),
            **{f"rmse_{k}": float(np.sqrt(np.concatenate(v).mean())) for k, v in sorted(kinds.items())}}


def geometry_features(c: dict) -> np.ndarray:
    """``global_features`` plus the spread of the unexplored ground-truth nodes around the robot
    (positions in hundreds of metres): summed, largest and smallest distance, sqrt(count × bounding
    box area) (a tour-length scale), bounding box width + height, and the positions' standard
    deviation (x + y). All zero when no node is unexplored."""
    x = c["x"]
    un = x[:, 4] < 0.5
    if not un.any():
        return np.concatenate([global_features(c), np.zeros(6)])
    p = x[un, :2].astype(np.float64) * 156.8 / 100.0  # spec §6.1: coordinates / 156.8 m
    d = np.sqrt((p ** 2).sum(1))
    box = p.max(0) - p.min(0)
    return np.concatenate([global_features(c), [d.sum() / 100.0, d.max(), d.min(),
                                                np.sqrt(un.sum() / 100.0 * box[0] * box[1]),
                                                box.sum(), p.std(0).sum()]])


def linear_baseline(fit: list[dict], test: list[dict], features=global_features) -> dict:
    """Least squares of the return-to-go on ``features`` (fit set), scored on the test set."""
    X = np.stack([features(c) for e in fit for c in e["c"]])
    y = np.concatenate([np.asarray(e["g"], dtype=np.float64) for e in fit])
    w, *_ = np.linalg.lstsq(X, y, rcond=None)
    pred = [np.stack([features(c) for c in e["c"]]) @ w for e in test]
    return {"weights": [float(v) for v in w], **scores(pred, test)}


def steps_left_yardstick(test: list[dict]) -> dict:
    """Not a critic: each test episode's own first return-to-go times the share of its steps
    still to come. It knows what no observation shows (the episode's total and length), so it
    measures how much of the scores a critic could reach by getting only each map's total right."""
    pred = [np.asarray(e["g"], dtype=np.float64)[0] * (1.0 - np.arange(len(e["g"])) / len(e["g"]))
            for e in test]
    return scores(pred, test)


def q_taken(net: QNet, cs: list[dict], a: list[int]) -> torch.Tensor:
    q = _forward(net, cs, "gathered")
    return q.gather(1, torch.tensor(a).view(-1, 1)).squeeze(1)


def predict(net: QNet, eps: list[dict], chunk: int = 32) -> list[np.ndarray]:
    out = []
    with torch.no_grad():
        for e in eps:
            q = [q_taken(net, e["c"][i:i + chunk], e["a"][i:i + chunk]) for i in range(0, len(e["c"]), chunk)]
            out.append(torch.cat(q).double().numpy())
    return out


def run(a: argparse.Namespace) -> dict:
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)
    torch.set_num_threads(a.threads)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    eps = load_episodes(Path(a.data))
    if not 0.0 < a.gamma <= 1.0:
        raise ValueError(f"--gamma must be in (0, 1], got {a.gamma}")
    if a.gamma < 1.0:  # the dumped returns are undiscounted (spec §7.3, γ = 1): discount the rewards
        for e in eps:
            e["g"] = returns_to_go([float(r) for r in e["r"]], a.gamma)
    fit, test = split(eps, a.test_every)
    items = [(c, act, g) for e in fit for c, act, g in zip(e["c"], e["a"], e["g"])]
    print(f"{len(eps)} episodes: {len(fit)} fit ({len(items)} transitions), {len(test)} test "
          f"({sum(len(e['g']) for e in test)} transitions)", flush=True)
    summary: dict = {"args": vars(a), "episodes_fit": [e["seed"] for e in fit],
                     "episodes_test": [e["seed"] for e in test], "linear": linear_baseline(fit, test),
                     "linear_geometry": linear_baseline(fit, test, geometry_features),
                     "steps_left_yardstick": steps_left_yardstick(test)}
    for key, name in [("linear", "linear baseline"), ("linear_geometry", "linear, counts + geometry"),
                      ("steps_left_yardstick", "yardstick (true total x steps left; not a critic)")]:
        print(f"{name}: {json.dumps({k: round(v, 4) for k, v in summary[key].items() if k != 'weights'})}",
              flush=True)
    cfg = NetConfig(feature_dim=eps[0]["c"][0]["x"].shape[1], embed=a.embed, heads=a.heads,
                    layers=a.layers, pool=a.pool)
    net = QNet(cfg)
    opt = torch.optim.Adam(net.parameters(), lr=a.lr)
    # With --ema the scores are those of an exponential moving average of the weights (decay
    # a.ema per step), which does not swing with the last few batches as the raw weights do.
    avg = copy.deepcopy(net) if a.ema > 0 else net
    rows, t0, running, start, wall0 = [], time.time(), [], 1, 0.0
    ck_path = out / "critic.pt"
    if ck_path.exists():
        ck = torch.load(ck_path, map_location="cpu", weights_only=False)
        ck_gamma = ck.get("gamma", 1.0)  # fits saved before --gamma are undiscounted
        if ck["q_config"] != cfg.to_dict() or ck["ema"] != a.ema or ck_gamma != a.gamma:
            raise ValueError(f"{ck_path} holds a fit with q_config {ck['q_config']}, ema {ck['ema']} and gamma "
                             f"{ck_gamma}; this run asks for {cfg.to_dict()}, ema {a.ema} and gamma "
                             f"{a.gamma}: use another --out")
        net.load_state_dict(ck["q_raw"])
        avg.load_state_dict(ck["q"])
        opt.load_state_dict(ck["opt"])
        rng.bit_generator.state = ck["rng"]
        rows, start, wall0 = ck["rows"], ck["step"] + 1, ck["wall_s"]
        print(f"resumed from {ck_path} at step {ck['step']}", flush=True)

    def save(step: int) -> None:
        tmp = ck_path.with_suffix(".pt.tmp")
        torch.save({"q": avg.state_dict(), "q_raw": net.state_dict(), "q_config": cfg.to_dict(),
                    "opt": opt.state_dict(), "step": step, "ema": a.ema, "gamma": a.gamma,
                    "rng": rng.bit_generator.state, "rows": rows, "wall_s": wall0 + time.time() - t0}, tmp)
        os.replace(tmp, ck_path)

    for step in range(start, a.steps + 1):
        idx = rng.choice(len(items), size=min(a.batch, len(items)), replace=False)
        b = [items[j] for j in idx]
        q = q_taken(net, [t[0] for t in b], [t[1] for t in b])
        loss = F.mse_loss(q, torch.tensor([t[2] for t in b], dtype=torch.float32))
        opt.zero_grad()
        loss.backward()
        opt.step()
        if a.ema > 0:
            polyak(avg, net, 1.0 - a.ema)
        running.append(float(loss.detach()))
        if step % a.eval_every == 0 or step == a.steps:
            row = {"step": step, "fit_loss": float(np.mean(running)), **scores(predict(avg, test), test),
                   "wall_s": round(wall0 + time.time() - t0, 1)}
            running = []
            rows.append(row)
            save(step)  # a checkpoint at every evaluation: a stopped fit resumes from here
            print(f"[{row['wall_s']:7.0f} s] step {step}/{a.steps} fit loss {row['fit_loss']:.4f} | test R² "
                  f"episode median {row['r2_episode_median']:.3f}, pooled {row['r2_pooled']:.3f}, "
                  f"rmse {row['rmse']:.4f}", flush=True)
    if not rows:
        raise ValueError("no evaluation ran: --steps must be at least 1")
    with open(out / "log.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    summary["final"] = rows[-1]
    summary["parameters"] = sum(p.numel() for p in net.parameters())
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True, help="a --dump-dir of sac.py")
    ap.add_argument("--out", required=True)
    ap.add_argument("--pool", default="none", choices=["none", "sum"])
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--lr", type=float, default=3e-4)
    ap.add_argument("--embed", type=int, default=32)
    ap.add_argument("--heads", type=int, default=4)
    ap.add_argument("--layers", type=int, default=2)
    ap.add_argument("--ema", type=float, default=0.0, help="score a moving average of the weights (decay)")
    ap.add_argument("--gamma", type=float, default=1.0,
                    help="fit the returns discounted by this factor (recomputed from the dumped rewards)")
    ap.add_argument("--test-every", type=int, default=4)
    ap.add_argument("--eval-every", type=int, default=250)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    return run(ap.parse_args(argv))


if __name__ == "__main__":
    main()
