"""The sum-pooled Q head and the offline critic fit (``critic_fit.py``) on hand-made episodes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from cogniplan_training.critic_fit import (geometry_features, global_features, linear_baseline, load_episodes, main,
                                           split, steps_left_yardstick)
from cogniplan_training.imitate import batch_tensors, neighbour_tensors
from cogniplan_training.policy_net import K_SLOTS, NetConfig, QNet
from cogniplan_training.sac import Transition, dump_episode, returns_to_go


def lattice_sample(n: int, unexplored: int, seed: int) -> dict:
    """A path graph of n nodes; the last ``unexplored`` ones are unexplored ground-truth nodes
    (u = −1, s = 0) and the others explored (s = 1, u ≥ 0). Robot at node 0, slots 1 and 2."""
    rng = np.random.default_rng(seed)
    nbr = np.full((n, K_SLOTS), -1, np.int16)
    for k in range(n):
        ids = [m for m in (k - 1, k, k + 1) if 0 <= m < n]
        nbr[k, : len(ids)] = ids
    x = np.zeros((n, 6), np.float32)
    x[:, 0] = np.arange(n) / 40.0
    x[:, 1] = rng.normal(scale=0.01, size=n)
    x[:, 3] = 1.0
    x[: n - unexplored, 2] = rng.uniform(0, 0.2, size=n - unexplored)
    x[: n - unexplored, 4] = 1.0
    x[n - unexplored:, 2] = -1.0
    edge = np.zeros(K_SLOTS, np.int16)
    epm = np.ones(K_SLOTS, np.int8)
    edge[1], edge[2] = 1, 2
    epm[1] = epm[2] = 0
    return {"x": x, "nbr": nbr, "cur": 0, "edge": edge, "epm": epm}


def episode(seed: int, kind: str) -> list[Transition]:
    """An episode whose reward is −1 per unexplored node seen gone, so that the return-to-go is
    −(unexplored nodes)/100 at every step: a count, on graphs of varying size."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(20, 60))
    left = [int(v) for v in sorted(rng.choice(n - 4, size=6, replace=False) + 1, reverse=True)] + [0]
    cs = [lattice_sample(n, u, seed * 10 + i) for i, u in enumerate(left)]
    rs = [-(left[i] - left[i + 1]) / 100.0 for i in range(len(left) - 1)]
    traj = [Transition(cs[i], cs[i], 1, rs[i], i == len(rs) - 1, cs[i + 1], cs[i + 1]) for i in range(len(rs))]
    for t, g in zip(traj, returns_to_go(rs, 1.0)):
        t.g = g
    return traj


@pytest.fixture()
def data(tmp_path: Path) -> Path:
    d = tmp_path / "eps"
    for i in range(12):
        dump_episode(d, ("room", "tunnel", "outdoor")[i % 3], 500 + i, episode(500 + i, "room"), 0.01)
    return d


def test_sum_pool_counts_nodes_and_ignores_padding() -> None:
    torch.manual_seed(0)
    net = QNet(NetConfig(feature_dim=6, embed=16, heads=2, layers=1, pool="sum"))
    a, b = lattice_sample(10, 3, 0), lattice_sample(25, 3, 1)
    # Q of the small graph alone and padded to the larger one in a batch: the same numbers.
    alone = net(*batch_tensors([a]), attention="dense")
    both = net(*batch_tensors([a, b]), attention="dense")
    assert torch.allclose(alone[0], both[0], atol=1e-5)
    # Dense and gathered attention agree with the pooled head too.
    gath = net(*batch_tensors([a, b]), attention="gathered", nbr=neighbour_tensors([a, b]))
    assert torch.allclose(both, gath, atol=1e-4)
    assert net.q_values_layer.in_features == 4 * 16
    assert QNet(NetConfig(feature_dim=6, embed=16, heads=2, layers=1)).q_values_layer.in_features == 3 * 16
    with pytest.raises(ValueError, match="pool"):
        QNet(NetConfig(feature_dim=6, embed=16, heads=2, layers=1, pool="max"))


def test_dumped_episodes_round_trip_and_split_by_episode(data: Path) -> None:
    eps = load_episodes(data)
    assert [e["seed"] for e in eps] == list(range(500, 512))
    assert eps[0]["reward_scale"] == 0.01 and len(eps[0]["c"]) == len(eps[0]["g"]) == 6
    fit, test = split(eps, 4)
    assert [e["seed"] for e in test] == [500, 504, 508]
    assert not {e["seed"] for e in fit} & {e["seed"] for e in test}
    # A missing seed (an episode cut off) moves no other episode between the sets.
    fit2, test2 = split([e for e in eps if e["seed"] != 502], 4)
    assert [e["seed"] for e in test2] == [500, 504, 508] and len(fit2) == len(fit) - 1
    with pytest.raises(ValueError):
        split(eps, 1)
    with pytest.raises(FileNotFoundError):
        load_episodes(data / "missing")


def test_linear_baseline_recovers_a_count_return(data: Path) -> None:
    eps = load_episodes(data)
    c = eps[0]["c"][0]
    assert global_features(c)[0] == pytest.approx((c["x"][:, 4] < 0.5).sum() / 100.0)
    fit, test = split(eps, 4)
    res = linear_baseline(fit, test)
    # The return-to-go is −(unexplored nodes)/100 exactly: weight −1 on the first feature.
    assert res["weights"][0] == pytest.approx(-1.0, abs=1e-6)
    assert res["r2_pooled"] == pytest.approx(1.0, abs=1e-9)
    assert res["rmse"] < 1e-8



def test_geometry_features_measure_the_unexplored_nodes_spread() -> None:
    c = lattice_sample(30, 10, 1)  # unexplored: nodes 20..29, at x = k/40 (scaled by 156.8 m)
    f = geometry_features(c)
    assert len(f) == 10 and np.allclose(f[:4], global_features(c))
    x = np.arange(20, 30) / 40.0 * 156.8 / 100.0
    assert f[5] == pytest.approx(np.sqrt(x ** 2 + (c["x"][20:, 1] * 1.568) ** 2).max(), rel=1e-5)
    assert f[8] == pytest.approx(x[-1] - x[0] + np.ptp(c["x"][20:, 1] * 1.568), rel=1e-5)
    assert np.all(geometry_features(lattice_sample(30, 0, 1))[4:] == 0)


def test_steps_left_yardstick_is_exact_on_a_straight_return() -> None:
    ep = {"kind": "room", "g": list(-0.5 * (1.0 - np.arange(8) / 8)), "c": [], "a": []}
    bent = {"kind": "tunnel", "g": [-0.5, -0.1, -0.05, 0.0], "c": [], "a": []}
    assert steps_left_yardstick([ep])["r2_pooled"] == pytest.approx(1.0)
    assert steps_left_yardstick([ep, bent])["rmse_tunnel"] > 0.1

def test_offline_fit_runs_logs_and_scores(data: Path, tmp_path: Path) -> None:
    out = tmp_path / "fit"
    s = main(["--data", str(data), "--out", str(out), "--pool", "sum", "--steps", "40", "--eval-every", "20",
              "--embed", "16", "--heads", "2", "--layers", "1", "--seed", "3"])
    rows = (out / "log.csv").read_text().splitlines()
    assert rows[0].startswith("step,fit_loss,r2_episode_median,r2_pooled,rmse")
    assert [r.split(",")[0] for r in rows[1:]] == ["20", "40"]
    saved = json.loads((out / "summary.json").read_text())
    assert saved["final"]["step"] == 40 and math.isfinite(saved["final"]["r2_pooled"])
    assert saved["episodes_test"] == [500, 504, 508]
    # The count return is linear in the first feature, so the geometry fit is exact as well.
    assert saved["linear_geometry"]["r2_pooled"] == pytest.approx(1.0, abs=1e-6)
    assert math.isfinite(saved["steps_left_yardstick"]["r2_episode_median"])
    ck = torch.load(out / "critic.pt", weights_only=False)
    assert ck["q_config"]["pool"] == "sum" and ck["step"] == 40
    assert s["final"]["rmse"] == saved["final"]["rmse"]


def test_sac_trainer_builds_saves_and_resumes_a_pooled_critic(tmp_path: Path) -> None:
    from cogniplan_training.sac import SacConfig, Trainer

    cfg = SacConfig(embed=16, heads=2, layers=1, critic_pool="sum", seed=4)
    tr = Trainer(cfg, tmp_path, None)
    assert tr.nets.q1.q_values_layer.in_features == 4 * 16
    assert tr.nets.q2_t.cfg.pool == "sum" and tr.nets.policy.cfg.pool == "none"
    tr.save()
    again = Trainer(cfg, tmp_path, None)  # resumes from latest.pt
    assert again.qcfg.pool == "sum"
    for a, b in zip(tr.nets.q1.parameters(), again.nets.q1.parameters()):
        assert torch.equal(a, b)


def test_sac_trainer_starts_both_critics_from_an_offline_fit(data: Path, tmp_path: Path) -> None:
    from cogniplan_training.sac import SacConfig, Trainer

    out = tmp_path / "fit"
    main(["--data", str(data), "--out", str(out), "--pool", "sum", "--steps", "2", "--eval-every", "2",
          "--embed", "8", "--heads", "2", "--layers", "1"])
    fitted = torch.load(out / "critic.pt", weights_only=False)["q"]
    # The run's own --embed (16) is overridden by the fitted critic's size (8).
    tr = Trainer(SacConfig(embed=16, heads=2, layers=1, seed=5), tmp_path / "run", None, str(out / "critic.pt"))
    assert tr.qcfg.embed == 8 and tr.qcfg.pool == "sum"
    for net in (tr.nets.q1, tr.nets.q2, tr.nets.q1_t, tr.nets.q2_t):
        for k, v in net.state_dict().items():
            assert torch.equal(v, fitted[k]), k
    # A critic of undiscounted returns does not seed a discounted run.
    with pytest.raises(ValueError, match="discounted by 1.0"):
        Trainer(SacConfig(embed=16, heads=2, layers=1, seed=5, gamma=0.97), tmp_path / "run2", None,
                str(out / "critic.pt"))


def test_the_moving_average_is_what_is_scored_and_saved(data: Path, tmp_path: Path) -> None:
    args = ["--data", str(data), "--pool", "none", "--steps", "6", "--eval-every", "6", "--embed", "8",
            "--heads", "2", "--layers", "1", "--seed", "1", "--lr", "0.01"]
    raw = main(args + ["--out", str(tmp_path / "raw")])
    ema = main(args + ["--out", str(tmp_path / "ema"), "--ema", "0.9"])
    ck = torch.load(tmp_path / "ema" / "critic.pt", weights_only=False)
    # Same seed, same batches: the raw weights agree; the averaged ones lag behind them.
    ck_raw = torch.load(tmp_path / "raw" / "critic.pt", weights_only=False)
    for k, v in ck["q_raw"].items():
        assert torch.allclose(v, ck_raw["q"][k]), k
    assert any(not torch.allclose(ck["q"][k], ck["q_raw"][k]) for k in ck["q"])
    assert ema["final"]["rmse"] != raw["final"]["rmse"]


def test_a_stopped_fit_resumes_to_the_same_weights(data: Path, tmp_path: Path) -> None:
    args = ["--data", str(data), "--pool", "sum", "--eval-every", "3", "--embed", "8", "--heads", "2",
            "--layers", "1", "--seed", "2", "--ema", "0.9"]
    main(args + ["--out", str(tmp_path / "straight"), "--steps", "6"])
    main(args + ["--out", str(tmp_path / "stopped"), "--steps", "3"])
    resumed = main(args + ["--out", str(tmp_path / "stopped"), "--steps", "6"])
    a = torch.load(tmp_path / "straight" / "critic.pt", weights_only=False)
    b = torch.load(tmp_path / "stopped" / "critic.pt", weights_only=False)
    assert a["step"] == b["step"] == 6
    for key in ("q", "q_raw"):
        for k, v in a[key].items():
            assert torch.equal(v, b[key][k]), (key, k)
    assert resumed["final"]["step"] == 6
    assert [ln.split(",")[0] for ln in (tmp_path / "stopped" / "log.csv").read_text().splitlines()[1:]] == ["3", "6"]
    # Another network in the same directory is refused, not silently mixed.
    with pytest.raises(ValueError, match="another --out"):
        main(args[:3] + ["none"] + args[4:] + ["--out", str(tmp_path / "stopped"), "--steps", "9"])


def test_a_discounted_fit_scores_discounted_returns_and_keeps_its_gamma(data: Path, tmp_path: Path) -> None:
    args = ["--data", str(data), "--pool", "sum", "--steps", "2", "--eval-every", "2", "--embed", "8",
            "--heads", "2", "--layers", "1", "--out", str(tmp_path / "g")]
    s = main(args + ["--gamma", "0.5"])
    # Counts stop being exact once the per-step losses are discounted: the linear fit loses its R² of 1.
    assert s["linear"]["r2_pooled"] < 0.999
    assert torch.load(tmp_path / "g" / "critic.pt", weights_only=False)["gamma"] == 0.5
    with pytest.raises(ValueError, match="another --out"):
        main(args + ["--steps", "4"])  # gamma 1 on a gamma-0.5 fit
    with pytest.raises(ValueError, match="gamma"):
        main(args[:-1] + [str(tmp_path / "bad"), "--gamma", "1.5"])
