"""Discrete SAC (spec §7.3): the losses on hand-made transitions, and a tiny run against the real
server that checkpoints and resumes."""

from __future__ import annotations

import copy
import csv
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from cogniplan_training.policy_net import K_SLOTS, NetConfig, PolicyNet, QNet
from cogniplan_training.sac import (
    Nets,
    SacConfig,
    Trainer,
    Transition,
    critic_r2,
    main,
    polyak,
    returns_to_go,
    sac_losses,
)


def line_sample(n: int, seed: int) -> dict:
    """A path graph of n nodes, the robot at node 0 with neighbour slots 1..2."""
    rng = np.random.default_rng(seed)
    nbr = np.full((n, K_SLOTS), -1, np.int16)
    for k in range(n):
        ids = [m for m in (k - 1, k, k + 1) if 0 <= m < n]
        nbr[k, : len(ids)] = ids
    edge = np.zeros(K_SLOTS, np.int16)
    epm = np.ones(K_SLOTS, np.int8)
    edge[1], edge[2] = 1, 2
    epm[1] = epm[2] = 0
    return {"x": rng.normal(size=(n, 6)).astype(np.float32), "nbr": nbr, "cur": 0, "edge": edge,
            "epm": epm}


def tiny_nets(seed: int = 0) -> Nets:
    torch.manual_seed(seed)
    cfg = NetConfig(feature_dim=6, embed=16, heads=2, layers=1)
    q1, q2 = QNet(cfg), QNet(cfg)
    return Nets(PolicyNet(cfg), q1, q2, copy.deepcopy(q1), copy.deepcopy(q2),
                torch.tensor(-2.0, requires_grad=True))


def test_terminal_targets_are_the_reward_and_losses_are_finite() -> None:
    n = tiny_nets()
    batch = [Transition(line_sample(5, i), line_sample(5, 10 + i), 1 + i % 2, float(i), True,
                        line_sample(5, 20 + i), line_sample(5, 30 + i)) for i in range(4)]
    L = sac_losses(n, batch, target_entropy=0.16, gamma=1.0, attention="dense")
    assert all(torch.isfinite(v) for v in L.values())
    with torch.no_grad():
        from cogniplan_training.sac import _forward
        q1 = _forward(n.q1, [t.c for t in batch], "dense")
        want = torch.stack([q1[b, t.a] - t.r for b, t in enumerate(batch)]).pow(2).mean()
    assert torch.allclose(L["q1"], want, atol=1e-6), (L["q1"], want)
    # Two valid slots: the entropy is at most ln 2; policy mass sits on valid slots only.
    assert 0.0 <= float(L["entropy"]) <= float(np.log(2)) + 1e-5
    # Dense and gathered attention give the same losses.
    G = sac_losses(n, batch, target_entropy=0.16, gamma=1.0, attention="gathered")
    for k in L:
        assert torch.allclose(L[k], G[k], atol=1e-4), k


def test_alpha_rises_when_entropy_is_below_target_and_policy_follows_q() -> None:
    n = tiny_nets(1)
    batch = [Transition(line_sample(4, i), line_sample(4, i), 1, 0.0, True, line_sample(4, i),
                        line_sample(4, i)) for i in range(3)]
    # Target entropy above the maximum possible (ln 2): the α loss must push log α up.
    L = sac_losses(n, batch, target_entropy=5.0, gamma=1.0, attention="dense")
    L["alpha"].backward()
    assert n.log_alpha.grad is not None and float(n.log_alpha.grad) < 0
    # A critic that prefers slot 2 by a wide margin: policy gradient steps raise π(slot 2).
    with torch.no_grad():
        for q in (n.q1, n.q2):
            q.q_values_layer.weight.zero_()
            q.q_values_layer.bias.zero_()
    from cogniplan_training.sac import _forward

    def p2() -> float:
        with torch.no_grad():
            return float(_forward(n.policy, [t.s for t in batch], "dense").exp()[:, 2].mean())

    class Biased(torch.nn.Module):
        def __init__(self, inner: QNet):
            super().__init__()
            self.inner = inner

        def forward(self, *args, **kw):
            out = self.inner(*args, **kw)
            bonus = torch.zeros_like(out)
            bonus[:, 2] = 10.0
            return out + bonus

    n.q1, n.q2 = Biased(n.q1), Biased(n.q2)
    before = p2()
    opt = torch.optim.Adam(n.policy.parameters(), lr=1e-2)
    for _ in range(20):
        L = sac_losses(n, batch, target_entropy=0.16, gamma=1.0, attention="dense")
        opt.zero_grad()
        L["policy"].backward()
        opt.step()
    assert p2() > max(before, 0.9), (before, p2())


def test_returns_to_go_sum_the_rewards_to_the_end() -> None:
    assert returns_to_go([1.0, 2.0, 3.0], 1.0) == [6.0, 5.0, 3.0]
    assert returns_to_go([1.0, 2.0, 3.0], 0.5) == [2.75, 3.5, 3.0]
    assert returns_to_go([], 1.0) == []


def test_polyak_moves_the_target_by_tau() -> None:
    torch.manual_seed(3)
    online, target = torch.nn.Linear(3, 2), torch.nn.Linear(3, 2)
    pairs = zip(target.parameters(), online.parameters())
    want = [0.75 * t.detach() + 0.25 * o.detach() for t, o in pairs]
    polyak(target, online, 0.25)
    for w, t in zip(want, target.parameters()):
        assert torch.allclose(w, t)


def test_the_monte_carlo_phase_fits_the_critic_and_then_hands_over_to_td(tmp_path: Path) -> None:
    cfg = SacConfig(embed=16, heads=2, layers=1, batch=4, mc_steps=40, lr_q=1e-2, tau=0.1, seed=2)
    tr = Trainer(cfg, tmp_path, None)
    n = tr.nets
    # Two episodes of four steps; returns-to-go of -3 … -0.5 that depend on the critic's input.
    buf = []
    for e in range(2):
        traj = [Transition(line_sample(5, 10 * e + t), line_sample(5, 100 + 10 * e + t), 1 + t % 2,
                           -0.5 - 0.25 * e, t == 3, line_sample(5, 10 * e + t + 1),
                           line_sample(5, 100 + 10 * e + t + 1)) for t in range(4)]
        for t, g in zip(traj, returns_to_go([t.r for t in traj], 1.0)):
            t.g = g
        buf.extend(traj)
    policy_before = [p.detach().clone() for p in n.policy.parameters()]
    r2_before = critic_r2(n, buf, "dense")
    rng = np.random.default_rng(0)
    first = tr.update(tr.sample(buf, rng))
    assert first["mc"] == 1.0 and "policy" not in first
    for _ in range(cfg.mc_steps - 1):
        last = tr.update(tr.sample(buf, rng))
    assert last["q1"] < first["q1"], (first, last)
    r2_after = critic_r2(n, buf, "dense")
    assert r2_after > max(r2_before, 0.5), (r2_before, r2_after)
    # The policy and α did not move; the targets are the fitted critics.
    assert all(torch.equal(a, b) for a, b in zip(policy_before, n.policy.parameters()))
    assert float(n.log_alpha.detach()) == -2.0
    for t, o in ((n.q1_t, n.q1), (n.q2_t, n.q2)):
        assert all(torch.equal(a, b) for a, b in zip(t.parameters(), o.parameters()))
    # The next step is a SAC step: the policy moves, and the targets follow by τ only.
    nxt = tr.update(tr.sample(buf, rng))
    assert nxt["mc"] == 0.0 and "policy" in nxt
    assert any(not torch.equal(a, b) for a, b in zip(policy_before, n.policy.parameters()))
    assert not all(torch.equal(a, b) for a, b in zip(n.q1_t.parameters(), n.q1.parameters()))


def test_a_batch_without_returns_to_go_is_a_td_step(tmp_path: Path) -> None:
    tr = Trainer(SacConfig(embed=16, heads=2, layers=1, batch=2, mc_steps=5, seed=1), tmp_path, None)
    buf = [Transition(line_sample(4, i), line_sample(4, i), 1, -0.1, False, line_sample(4, i + 1),
                      line_sample(4, i + 1)) for i in range(3)]  # a cut episode: no g
    before = [p.detach().clone() for p in tr.nets.policy.parameters()]
    out = tr.update(tr.sample(buf, np.random.default_rng(0)))
    assert out["mc"] == 0.0 and np.isfinite(out["q1"])
    # Still inside the MC phase by count, so the policy is held.
    assert tr.grad_steps == 1 and tr.in_mc_phase()
    assert all(torch.equal(a, b) for a, b in zip(before, tr.nets.policy.parameters()))


def server_binary() -> str | None:
    env = os.environ.get("COGNIPLAN_BIN")
    if env and Path(env).exists():
        return env
    root = Path(__file__).resolve().parents[2]
    for p in (root / "target/release/cogniplan", root / "target/debug/cogniplan"):
        if p.exists():
            return str(p)
    return shutil.which("cogniplan")


@pytest.mark.skipif(server_binary() is None, reason="no cogniplan server binary built")
def test_a_tiny_run_trains_checkpoints_and_resumes(tmp_path: Path) -> None:
    args = ["--serve", server_binary(), "--run-dir", str(tmp_path), "--envs", "2", "--kind", "tunnel",
            "--max-steps", "4", "--min-buffer", "4", "--batch", "4", "--updates-per-episode", "2",
            "--embed", "16", "--heads", "2", "--layers", "1", "--n-predictions", "0", "--target-every", "3",
            "--checkpoint-every", "1", "--seed", "7"]
    main(args + ["--episodes", "2"])
    ck = torch.load(tmp_path / "latest.pt", weights_only=False)
    assert ck["episode"] == 2 and ck["grad_steps"] == 4  # 8 transitions: both episodes train
    main(args + ["--episodes", "3"])
    ck = torch.load(tmp_path / "latest.pt", weights_only=False)
    assert ck["episode"] == 3 and ck["grad_steps"] == 6
    with open(tmp_path / "log.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3
    assert all(r["status"] == "STEP_LIMIT" and int(r["steps"]) == 4 for r in rows)
    assert all(np.isfinite(float(r["q1_loss"])) for r in rows)
    assert float(rows[-1]["alpha"]) != pytest.approx(np.exp(-2.0), abs=0.0)  # α is learned
    # With 2 envs the started server gives each generator session half the CPUs, so the two
    # episodes' predictions can run side by side; its log is plain text (no colour codes).
    log = (tmp_path / "server.log").read_text()
    threads = max(1, (os.cpu_count() or 1) // 2)
    assert f"ort_threads={threads} " in log and "\x1b[" not in log, log


def test_step_cost_runs_real_gradient_steps() -> None:
    from cogniplan_training.sac_cost import step_seconds

    torch.manual_seed(0)
    cfg = NetConfig(feature_dim=6, embed=16, heads=2, layers=1)
    policy = PolicyNet(cfg)
    before = [p.detach().clone() for p in policy.parameters()]
    samples = [line_sample(6 + k % 3, k) for k in range(8)]
    ts = step_seconds(samples, policy, cfg, batch=4, reps=3, attention="gathered", seed=0)
    assert len(ts) == 3 and all(t > 0 for t in ts)
    # The policy was trained: Adam moved its weights.
    assert any(not torch.equal(a, b.detach()) for a, b in zip(before, policy.parameters()))
