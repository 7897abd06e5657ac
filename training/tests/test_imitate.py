"""Imitation data: episode files round-trip (with the actor's slots), and `agreement` counts
the expert's side on the states of a recorded actor."""

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from cogniplan_training.imitate import K_SLOTS, act, agreement, load_samples, load_samples_file, save_episode
from cogniplan_training.policy_net import NetConfig, PolicyNet

TINY = NetConfig(feature_dim=9, embed=16, heads=2, layers=1)


def tiny_policy(seed: int) -> PolicyNet:
    """A small policy in eval mode, its weights drawn after ``torch.manual_seed(seed)``."""
    torch.manual_seed(seed)
    net = PolicyNet(TINY)
    net.eval()
    return net


def sample(n: int, rng: np.random.Generator) -> dict:
    """A small chain graph with the robot at node 0 and its neighbours in the first slots."""
    nbr = np.full((n, K_SLOTS), -1, np.int16)
    for k in range(n):
        row = [k] + [j for j in (k - 1, k + 1) if 0 <= j < n]
        nbr[k, : len(row)] = row
    edge = np.zeros(K_SLOTS, np.int16)
    epm = np.ones(K_SLOTS, np.int8)
    edge[:2], epm[:2] = [0, 1], 0
    return {"x": rng.normal(size=(n, 9)).astype(np.float32), "nbr": nbr, "cur": 0, "edge": edge, "epm": epm}


def test_episode_files_round_trip_with_actor_slots(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    samples = [sample(n, rng) for n in (5, 8, 3)]
    save_episode(tmp_path / "ep0000.npz", samples, [1, 0, 1], {"kind": "room"}, [0, 0, -1])
    save_episode(tmp_path / "ep0001.npz", samples[:1], [0], {"kind": "tunnel"})
    back, labels = load_samples_file(tmp_path / "ep0000.npz")
    assert labels == [1, 0, 1]
    for a, b in zip(samples, back):
        assert all(np.array_equal(a[k], b[k]) for k in ("x", "nbr", "edge", "epm")) and a["cur"] == b["cur"]
    with np.load(tmp_path / "ep0000.npz") as z:
        assert z["actor"].tolist() == [0, 0, -1]
        assert json.loads(str(z["meta"]))["kind"] == "room"
    with np.load(tmp_path / "ep0001.npz") as z:
        assert "actor" not in z
    every, all_labels = load_samples([str(tmp_path)])
    assert len(every) == 4 and all_labels.tolist() == [1, 0, 1, 0]


def test_agreement_counts_the_expert_side(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    net = tiny_policy(0)
    ck = _save(net, tmp_path)
    rng = np.random.default_rng(1)
    samples = [sample(6, rng) for _ in range(6)]
    best = [act(net, s) for s in samples]
    # The expert sides with the policy on the first three states and with the actor on the rest;
    # the actor always takes the other slot of the two.
    actor = [1 - b for b in best]
    labels = best[:3] + actor[3:]
    data = tmp_path / "data"
    data.mkdir()
    save_episode(data / "ep0000.npz", samples, labels, {}, actor)
    agreement(argparse.Namespace(data=str(data), policy=ck, confidence=0.0))
    out = json.loads(capsys.readouterr().out)
    assert out["states"] == 6
    assert out["policy_agrees"] == pytest.approx(0.5) and out["actor_agrees"] == pytest.approx(0.5)
    assert out["confident_disagreements"] == 6
    assert out["there_expert_sides_with_policy"] == 3 and out["there_expert_sides_with_actor"] == 3
    # With slot costs: the policy's slot is the cheap one on the first two states, the actor's on
    # the rest (2 m less).
    for k, smp in enumerate(samples):
        smp["costs"] = np.full(K_SLOTS, -1.0, np.float32)
        smp["costs"][best[k]] = 5.0 if k < 2 else 7.0
        smp["costs"][actor[k]] = 6.0 if k < 2 else 5.0
    save_episode(data / "ep0000.npz", samples, labels, {}, actor)
    agreement(argparse.Namespace(data=str(data), policy=ck, confidence=0.0))
    c = json.loads(capsys.readouterr().out)["costs"]
    assert c["states"] == 6 and c["policy_best_step"] == pytest.approx(2 / 6)
    assert c["actor_best_step"] == pytest.approx(4 / 6) and c["confident_disagreements"] == 6
    assert c["there_policy_mean_excess_m"] == pytest.approx(8 / 6)  # 2 m on 4 states
    assert c["there_actor_mean_excess_m"] == pytest.approx(2 / 6)  # 1 m on 2 states


def test_soft_targets_share_mass_between_equally_short_steps(tmp_path: Path) -> None:
    from cogniplan_training.imitate import near_best, targets

    rng = np.random.default_rng(2)
    s = sample(6, rng)
    s["epm"][:3] = 0  # three valid slots
    s["costs"] = np.full(K_SLOTS, -1.0, np.float32)
    s["costs"][:3] = [10.0, 10.0, 11.0]  # two equally short steps, one a metre longer
    plain = sample(6, rng)  # no costs: the label's one-hot
    q = targets([s, plain], np.array([1, 0]), tau=1.0)
    assert torch.allclose(q.sum(-1), torch.ones(2))
    r = q[0].tolist()
    assert r[0] == pytest.approx(r[1]) and r[2] == pytest.approx(r[0] / np.e, rel=1e-5)
    assert sum(r[3:]) == 0 and q[1].tolist() == np.eye(K_SLOTS)[0].tolist()
    assert targets([s], np.array([1]), tau=0.0)[0].tolist() == np.eye(K_SLOTS)[1].tolist()
    # Either tied step counts as a best step; the longer one does not.
    assert near_best([s, s, s], np.array([1, 1, 1]), torch.tensor([0, 1, 2])).tolist() == [1, 1, 0]
    # Costs survive the episode file.
    save_episode(tmp_path / "ep0000.npz", [s], [1], {"kind": "room"})
    back, _ = load_samples_file(tmp_path / "ep0000.npz")
    assert np.array_equal(back[0]["costs"], s["costs"])


def test_actor_hint_flags_only_the_actors_next_node(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    samples = [sample(n, rng) for n in (5, 4)]
    for s in samples:
        s["x"][:, 5] = 1.0  # a guidepost everywhere, to be replaced
    save_episode(tmp_path / "ep0000.npz", samples, [1, 0], {"kind": "room"}, [1, -1])
    hinted, labels = load_samples_file(tmp_path / "ep0000.npz", actor_hint=True)
    assert labels == [1, 0]
    # Slot 1 holds node 1: only that node is flagged; no actor slot, no flag.
    assert hinted[0]["x"][:, 5].tolist() == [0, 1, 0, 0, 0]
    assert hinted[1]["x"][:, 5].tolist() == [0, 0, 0, 0]
    # The other features are untouched.
    assert np.array_equal(np.delete(hinted[0]["x"], 5, 1), np.delete(samples[0]["x"], 5, 1))
    plain, _ = load_samples_file(tmp_path / "ep0000.npz")
    assert np.array_equal(plain[0]["x"], samples[0]["x"])
    # Episodes without actor slots cannot be hinted.
    (tmp_path / "none").mkdir()
    save_episode(tmp_path / "none" / "ep0000.npz", samples, [1, 0], {"kind": "room"})
    with pytest.raises(SystemExit):
        load_samples([str(tmp_path / "none")], actor_hint=True)


def test_expected_cost_loss_prefers_the_step_cheapest_on_average() -> None:
    """Four states one observation cannot tell apart: slot 0 is 2 m better than slot 1 on three,
    and 50 m worse on the fourth. The soft-target cross-entropy learns the step most often best
    (slot 0); the expected-cost loss learns the step cheapest on average (slot 1: 1.5 m against
    12.5 m of expected extra cost). On one state alone its optimum is the soft target."""
    from cogniplan_training.imitate import cost_loss, excess_cost

    rng = np.random.default_rng(4)
    states = []
    for extra0 in (0.0, 0.0, 0.0, 52.0):
        s = sample(4, rng)
        s["epm"][:3] = 0
        s["costs"] = np.full(K_SLOTS, -1.0, np.float32)
        s["costs"][:3] = [10.0 + extra0, 12.0, 20.0]
        states.append(s)
    labels = np.zeros(4, np.int64)

    def fit(lam: float, batch: list[dict]) -> torch.Tensor:
        torch.manual_seed(0)
        logits = torch.zeros(K_SLOTS, requires_grad=True)
        opt = torch.optim.Adam([logits], lr=0.05)
        mask = torch.from_numpy(batch[0]["epm"].astype(bool))
        for _ in range(1500):
            logp = torch.log_softmax(logits.masked_fill(mask, -6e4), -1).expand(len(batch), K_SLOTS)
            loss = cost_loss(batch, labels[: len(batch)], logp, 0.5, lam, 30.0).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        return torch.softmax(logits.detach().masked_fill(mask, -6e4), -1)

    assert int(fit(0.0, states).argmax()) == 0
    pi = fit(0.5, states)
    assert int(pi.argmax()) == 1
    # The cap: slot 0's 50 m extra counts as 30 m, so its expected extra is 7.5 m, still above 1.5.
    assert float(pi[1]) > 0.9
    # One state: the optimum is softmax(-extra / 0.5) over the valid slots.
    one = fit(0.5, states[:1])
    want = torch.softmax(-torch.tensor([0.0, 2.0, 10.0]) / 0.5, -1)
    assert torch.allclose(one[:3], want, atol=2e-3) and float(one[3:].sum()) < 1e-6
    assert excess_cost(states, torch.tensor([1, 1, 0, 0])) == [2.0, 2.0, 0.0, 50.0]


def test_gated_act_hands_unsure_steps_to_the_fallback() -> None:
    from cogniplan_training.imitate import gated_act, log_probs

    net = tiny_policy(5)
    s = sample(6, np.random.default_rng(5))
    p = log_probs(net, s).exp()
    best = int(p.argmax())
    other = 1 - best
    assert gated_act(net, s, 0.0, other) == best  # no gate: the policy's slot
    assert gated_act(net, s, float(p[best]) + 1e-3, other) == other  # not sure enough: the fallback
    assert gated_act(net, s, float(p[best]) - 1e-3, other) == best


def test_region_only_renormalises_over_the_trust_region(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``restrict_to_region`` keeps the states with two or more region slots and marks the slots
    outside invalid, so the policy's masked softmax is its probabilities renormalised over the
    region (what `cogniplan` reads) and only region slots are scored; the flags survive the file."""
    from cogniplan_training.imitate import log_probs, restrict_to_region

    net = tiny_policy(6)
    rng = np.random.default_rng(6)
    states = []
    for k in range(3):
        s = sample(6, rng)
        s["epm"][:4] = 0  # four valid slots
        s["costs"] = np.full(K_SLOTS, -1.0, np.float32)
        s["costs"][:4] = [20.0, 10.0, 11.0, 13.0]  # slot 1 is the cheapest overall
        s["region"] = np.zeros(K_SLOTS, bool)
        s["region"][[0, 2, 3] if k < 2 else [2]] = True  # the last state: one slot, no choice
        states.append(s)
    save_episode(tmp_path / "ep0000.npz", states, [2, 2, 2], {"kind": "room"}, [1, 3, 2])
    back, labels = load_samples_file(tmp_path / "ep0000.npz")
    assert all(np.array_equal(a["region"], b["region"]) for a, b in zip(states, back))
    kept, kept_labels = restrict_to_region(back, labels)
    assert len(kept) == 2 and kept_labels.tolist() == [2, 2]
    assert kept[0]["epm"].tolist()[:4] == [0, 1, 0, 0] and back[0]["epm"].tolist()[:4] == [0, 0, 0, 0]
    full, region = log_probs(net, back[0]).exp(), log_probs(net, kept[0]).exp()
    inside = [0, 2, 3]
    assert float(region[1]) == 0.0
    assert torch.allclose(region[inside], full[inside] / full[inside].sum(), atol=1e-5)
    # Scored on the region: slot 2 (11 m) is its best step and the label; the actor's slot 3 is
    # 2 m dearer, and its slot 1 on the first state lies outside the region (not scored).
    agreement(argparse.Namespace(data=str(tmp_path), policy=_save(net, tmp_path), confidence=0.0,
                                 region_only=True))
    c = json.loads(capsys.readouterr().out)["costs"]
    assert c["states"] == 2 and c["label_states"] == 2 and c["label_mean_excess_m"] == pytest.approx(0.0)
    assert c["actor_states"] == 1 and c["actor_mean_excess_m"] == pytest.approx(2.0)  # slot 1 is outside


def _save(net: PolicyNet, folder: Path) -> str:
    ck = folder / "policy.pt"
    torch.save({"config": TINY.to_dict(), "policy": net.state_dict()}, ck)
    return str(ck)


def test_region_and_full_trains_on_both_views(tmp_path: Path) -> None:
    """``train --region-and-full``: every sample, plus a region-restricted copy of each state whose
    region leaves a choice; ``--region-only`` keeps just those copies."""
    from cogniplan_training.imitate import TrainConfig, train

    rng = np.random.default_rng(7)
    states = []
    for k in range(4):
        s = sample(6, rng)
        s["epm"][:3] = 0
        s["costs"] = np.full(K_SLOTS, -1.0, np.float32)
        s["costs"][:3] = [10.0, 11.0, 12.0]
        s["region"] = np.zeros(K_SLOTS, bool)
        s["region"][[1, 2] if k < 3 else [1]] = True
        states.append(s)
    data = tmp_path / "data"
    data.mkdir()
    save_episode(data / "ep0000.npz", states, [1, 1, 1, 1], {"kind": "room"})
    counts = {}
    for flag in ("region_only", "region_and_full"):
        cfg = {k: getattr(TrainConfig(), k) for k in TrainConfig.__dataclass_fields__}
        cfg.update(steps=1, batch=2, embed=8, heads=2, layers=1, expected_cost=0.5, log_every=1, **{flag: True})
        run = tmp_path / flag
        train(argparse.Namespace(data=[str(data)], run_dir=str(run), init_from=None, **cfg))
        counts[flag] = torch.load(run / "latest.pt", weights_only=False)["samples"]
    assert counts == {"region_only": 3, "region_and_full": 7}


def test_anchored_renormalises_and_measures_the_drift_from_the_teacher() -> None:
    """``anchored``: the region's log-probabilities are the full ones renormalised over the region
    (as a forward pass on the restricted state gives them), and the KL to the teacher over all
    valid slots is 0 for the teacher itself and positive for another policy."""
    from cogniplan_training.imitate import anchored, log_probs, restrict_to_region

    torch.manual_seed(8)
    teacher, other = PolicyNet(TINY), PolicyNet(TINY)
    teacher.eval()
    other.eval()
    rng = np.random.default_rng(8)
    states = []
    for _ in range(2):
        s = sample(6, rng)
        s["epm"][:4] = 0
        s["region"] = np.zeros(K_SLOTS, bool)
        s["region"][[0, 2, 3]] = True
        states.append(s)
    kept, _ = restrict_to_region(states, [0, 0])
    with torch.no_grad():
        lp, kl = anchored(teacher, teacher, kept, "gathered")
        _, kl_other = anchored(other, teacher, kept, "gathered")
    assert torch.allclose(lp[0].exp(), log_probs(teacher, kept[0]).exp(), atol=1e-5)
    assert float(lp[0].exp()[[0, 2, 3]].sum()) == pytest.approx(1.0, abs=1e-5)
    assert abs(float(kl)) < 1e-6 and float(kl_other) > 1e-4


def test_rollout_costs_replace_the_stored_costs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``collect --rollout`` stores each region slot's rollout cost next to the true cost-to-go;
    ``--rollout-costs`` scores (and trains) on the rollouts, and a state without rollouts has no
    costs then."""
    net = tiny_policy(7)
    rng = np.random.default_rng(7)
    states = []
    for k in range(2):
        s = sample(6, rng)
        s["epm"][:3] = 0
        s["costs"] = np.full(K_SLOTS, -1.0, np.float32)
        s["costs"][:3] = [10.0, 10.0, 12.0]  # by the true shortest cost-to-go slots 0 and 1 tie
        s["region"] = np.zeros(K_SLOTS, bool)
        s["region"][:2] = True
        s["rollout"] = np.full(K_SLOTS, -1.0, np.float32)
        if k == 0:
            s["rollout"][:2] = [14.0, 11.0]  # driven on by the planner, slot 0 costs 3 m more
        states.append(s)
    save_episode(tmp_path / "ep0000.npz", states, [0, 0], {"kind": "room"}, [0, 0])
    back, _ = load_samples_file(tmp_path / "ep0000.npz", rollout_costs=True)
    assert back[0]["costs"].tolist()[:3] == [14.0, 11.0, -1.0] and back[1]["costs"] is None
    plain, _ = load_samples_file(tmp_path / "ep0000.npz")
    assert plain[1]["costs"].tolist()[:3] == [10.0, 10.0, 12.0]
    # The label (slot 0) is a best step by the true cost-to-go and 3 m dearer by the rollouts.
    agreement(argparse.Namespace(data=str(tmp_path), policy=_save(net, tmp_path), confidence=0.0,
                                 region_only=True, rollout_costs=True))
    c = json.loads(capsys.readouterr().out)["costs"]
    assert c["states"] == 1 and c["label_mean_excess_m"] == pytest.approx(3.0)
    save_episode(tmp_path / "ep0001.npz", plain, [0, 0], {"kind": "room"})
    with pytest.raises(SystemExit, match="--rollout"):
        load_samples_file(tmp_path / "ep0001.npz", rollout_costs=True)
