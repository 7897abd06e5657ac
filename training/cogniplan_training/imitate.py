"""Behaviour cloning / DAgger of the graph-attention policy from the privileged expert.

The expert is the server simulator's ``oracle`` (exploration: a viewpoint set cover of the
ground truth and a short tour through it; navigation: the true shortest path), asked for a label
at every visited state through ``Simulator.Observe(label="oracle")``. Rollouts are driven by the
expert with probability ``beta`` per step and by the current policy otherwise (DAgger), or by a
server planner (``--actor risk+astar``: the states that planner visits, for a policy that is to
improve on it); every visited state is stored with the expert's slot (and the actor's, ``actor``
in the episode file, where an actor was asked). For exploration DAgger, ``--label oracle-fresh``
asks the stateless expert: ``oracle`` keeps driving to the viewpoint it chose, a target that the
observation of a state the policy drove to does not show.

Navigation collections with ``--costs`` also store each slot's privileged cost-to-go (``costs``:
the step plus the true shortest distance on to the goal, metres; -1 = invalid slot). ``train
--soft-tau T`` then fits the soft target ``softmax(-(cost - min cost) / T)`` over the valid slots
instead of the expert's one slot: every equally short step gets the same mass (the lattice has many
ties, which a single label breaks arbitrarily), and a step ``T`` metres longer gets ``1/e`` of it.

    # collect (starts a server from --serve, or uses --target)
    python -m cogniplan_training.imitate collect --serve ../target/release/cogniplan \\
        --out /work/data/bc/round0 --episodes 45 --seed 0 --beta 1.0 --n-predictions 4
    # train (resumable: --run-dir keeps latest.pt; --data may repeat)
    python -m cogniplan_training.imitate train --data /work/data/bc/round0 --run-dir /work/runs/bc \\
        --steps 3000 --seed 0
    # a DAgger round with the policy in the loop
    python -m cogniplan_training.imitate collect --serve ../target/release/cogniplan \\
        --out /work/data/bc/round1 --episodes 30 --seed 100 --beta 0.3 --policy /work/runs/bc/latest.pt

Episode e of a collection uses map kind ``KINDS[e % 3]`` and map seed ``seed + e`` (training maps
are seeds below 1 000 000; evaluation uses seeds from 1 000 000 up).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Iterator

import numpy as np
import torch

from .policy_net import K_SLOTS, NetConfig, PolicyNet

KINDS = ("room", "tunnel", "outdoor")


# ----------------------------------------------------------------------------- server


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def server(binary: str | None, target: str | None, log: Path,
           ort_threads: int | None = None, deadline_ms: int | None = None) -> Iterator[str]:
    """A gRPC target: ``target`` as given, or a server started from ``binary`` on a free port.
    ``ort_threads``: the started server's ONNX Runtime threads per session (its default, the
    number of CPUs, gives one generator session; 1 gives one session per CPU, so several
    simulator sessions predict at once). ``deadline_ms``: its per-request deadline (rollouts
    take longer than its default 30 s)."""
    if target:
        yield target
        return
    if not binary:
        raise SystemExit("give --serve BIN or --target HOST:PORT")
    g, h = _free_port(), _free_port()
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as f:
        cmd = [binary, "serve", "--grpc", f"127.0.0.1:{g}", "--http", f"127.0.0.1:{h}"]
        if ort_threads:
            cmd += ["--ort-threads", str(ort_threads)]
        if deadline_ms:
            cmd += ["--deadline-ms", str(deadline_ms)]
        p = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT)
    try:
        import cogniplan_client as cc

        deadline = time.time() + 30
        while True:
            try:
                with cc.Client(f"127.0.0.1:{g}") as c:
                    c.info()
                break
            except Exception:
                if time.time() > deadline or p.poll() is not None:
                    raise SystemExit(f"server did not start; see {log}")
                time.sleep(0.2)
        yield f"127.0.0.1:{g}"
    finally:
        p.terminate()
        p.wait(10)


# ----------------------------------------------------------------------------- samples


def sparse_sample(p) -> dict:
    """One observation in compact form: real rows only, neighbour lists instead of the dense mask."""
    n = int(p.n_nodes)
    adj = p.edge_mask[:n, :n] == 0
    nbr = np.full((n, K_SLOTS), -1, np.int16)
    for k in range(n):
        idx = np.flatnonzero(adj[k])[:K_SLOTS]
        nbr[k, : len(idx)] = idx
    return {
        "x": p.node_inputs[:n].astype(np.float32),
        "nbr": nbr,
        "cur": int(p.current_index),
        "edge": p.current_edge.astype(np.int16),
        "epm": p.edge_padding_mask.astype(np.int8),
    }


def neighbour_tensors(samples: list[dict]) -> tuple[torch.Tensor, torch.Tensor]:
    """The stored neighbour lists as (B, N, 25) indices and mask (True = padding), for gathered
    attention; padding rows point at themselves."""
    B = len(samples)
    N = max(len(s["x"]) for s in samples)
    idx = torch.arange(N).view(1, N, 1).repeat(B, 1, K_SLOTS)
    mask = torch.ones(B, N, K_SLOTS, dtype=torch.bool)
    mask[:, :, 0] = False
    for b, s in enumerate(samples):
        nbr = torch.from_numpy(s["nbr"].astype(np.int64))
        n = len(nbr)
        ok = nbr >= 0
        idx[b, :n] = torch.where(ok, nbr, torch.arange(n).view(n, 1))
        mask[b, :n] = ~ok
    return idx, mask


def batch_tensors(samples: list[dict]) -> tuple[torch.Tensor, ...]:
    """Pads a list of sparse samples to the largest graph among them (not to 650)."""
    B = len(samples)
    N = max(len(s["x"]) for s in samples)
    F = samples[0]["x"].shape[1]
    x = torch.zeros(B, N, F)
    pad = torch.ones(B, 1, N, dtype=torch.bool)
    edge = torch.ones(B, N, N, dtype=torch.bool)
    cur = torch.zeros(B, 1, 1, dtype=torch.long)
    slots = torch.zeros(B, K_SLOTS, 1, dtype=torch.long)
    epm = torch.ones(B, 1, K_SLOTS, dtype=torch.bool)
    for b, s in enumerate(samples):
        n = len(s["x"])
        x[b, :n] = torch.from_numpy(s["x"])
        pad[b, 0, :n] = False
        nbr = torch.from_numpy(s["nbr"].astype(np.int64))
        rows = torch.arange(n).unsqueeze(1).expand(n, K_SLOTS)
        ok = nbr >= 0
        edge[b, rows[ok], nbr[ok]] = False
        edge[b, torch.arange(n), torch.arange(n)] = False
        cur[b, 0, 0] = s["cur"]
        slots[b, :, 0] = torch.from_numpy(s["edge"].astype(np.int64))
        epm[b, 0] = torch.from_numpy(s["epm"].astype(bool))
    return x, pad, edge, cur, slots, epm


def save_episode(path: Path, samples: list[dict], labels: list[int], meta: dict,
                 actor_slots: list[int] | None = None) -> None:
    offs = np.cumsum([0] + [len(s["x"]) for s in samples])
    extra = {"actor": np.array(actor_slots, np.int8)} if actor_slots else {}
    if samples and all(s.get("costs") is not None for s in samples):
        extra["costs"] = np.stack([s["costs"] for s in samples]).astype(np.float32)
    if samples and all(s.get("region") is not None for s in samples):
        extra["region"] = np.stack([s["region"] for s in samples]).astype(bool)
    if samples and all(s.get("rollout") is not None for s in samples):
        extra["rollout"] = np.stack([s["rollout"] for s in samples]).astype(np.float32)
    np.savez_compressed(
        path,
        **extra,
        x=np.concatenate([s["x"] for s in samples]),
        nbr=np.concatenate([s["nbr"] for s in samples]),
        offsets=offs,
        cur=np.array([s["cur"] for s in samples], np.int32),
        edge=np.stack([s["edge"] for s in samples]),
        epm=np.stack([s["epm"] for s in samples]),
        label=np.array(labels, np.int8),
        meta=json.dumps(meta),
    )


def load_samples(folders: list[str], actor_hint: bool = False,
                 rollout_costs: bool = False) -> tuple[list[dict], np.ndarray]:
    samples, labels = [], []
    for folder in folders:
        for f in sorted(Path(folder).glob("ep*.npz")):
            s, lab = load_samples_file(f, actor_hint, rollout_costs)
            samples += s
            labels += lab
    return samples, np.array(labels, np.int64)


#: The guidepost column of the node features (``FEATURE_NAMES`` in the Rust observation).
GUIDEPOST = 5


def load_samples_file(f: Path, actor_hint: bool = False,
                      rollout_costs: bool = False) -> tuple[list[dict], list[int]]:
    """The samples and labels of one episode file. ``actor_hint``: the guidepost column is
    rewritten to flag only the node of the recorded actor's slot (a probe of a policy that sees
    the classic planner's next step; needs episodes collected with ``--actor``).
    ``rollout_costs``: each sample's slot costs are its rollout costs (``collect --rollout``),
    -1 outside the slots rolled out; samples without a rollout get no costs."""
    with np.load(f) as z:  # each z[key] decompresses the whole array: read each once
        o, x, nbr = z["offsets"], z["x"], z["nbr"]
        cur, edge, epm, label = z["cur"], z["edge"], z["epm"], z["label"]
        costs = z["costs"] if "costs" in z.files else None
        region = z["region"] if "region" in z.files else None
        actor = z["actor"] if "actor" in z.files else None
        rollout = z["rollout"] if "rollout" in z.files else None
    if actor_hint and actor is None:
        raise SystemExit(f"{f}: --actor-hint needs episodes collected with --actor")
    if rollout_costs:
        if rollout is None:
            raise SystemExit(f"{f}: --rollout-costs needs episodes collected with --rollout")
        costs = rollout
    samples = [{"x": x[o[i]:o[i + 1]].copy(), "nbr": nbr[o[i]:o[i + 1]].copy(),
                "cur": int(cur[i]), "edge": edge[i].copy(), "epm": epm[i].copy(),
                "costs": None if costs is None or not (costs[i] >= 0).any() else costs[i].copy(),
                "region": None if region is None else region[i].copy()} for i in range(len(label))]
    if actor_hint and actor is not None:
        for s, a in zip(samples, actor):
            s["x"][:, GUIDEPOST] = 0.0
            if a >= 0:
                s["x"][int(s["edge"][a]), GUIDEPOST] = 1.0
    return samples, [int(v) for v in label]


def region_choice(s: dict) -> bool:
    """Whether a sample's trust region holds two or more valid slots (a choice for the policy)."""
    r = s.get("region")
    return r is not None and int(np.count_nonzero(r & ~s["epm"].astype(bool))) >= 2


def restrict_to_region(samples: list[dict], labels: list[int] | np.ndarray) -> tuple[list[dict], np.ndarray]:
    """The samples whose trust region (``collect --region``) holds two or more slots, with every
    slot outside it marked invalid: the policy's masked softmax is then its probabilities
    renormalised over the region, the distribution `cogniplan` reads in navigation, and the slot
    costs count only the region's slots. A state with one slot in the region leaves the policy no
    choice; samples without a region are dropped."""
    out, keep = [], []
    for s, y in zip(samples, labels):
        r = s.get("region")
        if not region_choice(s):
            continue
        t = dict(s)
        t["epm"] = (s["epm"].astype(bool) | ~r).astype(s["epm"].dtype)
        t["epm_full"] = s["epm"]
        out.append(t)
        keep.append(int(y))
    return out, np.array(keep, np.int64)


# ----------------------------------------------------------------------------- policy


def load_policy(path: str) -> PolicyNet:
    ck = torch.load(path, map_location="cpu", weights_only=False)
    net = PolicyNet(NetConfig(**ck["config"]))
    net.load_state_dict(ck["policy"])
    net.eval()
    return net


def log_probs(net: PolicyNet, sample: dict) -> torch.Tensor:
    """The policy's log-probabilities over the 25 slots of one sample."""
    with torch.no_grad():
        return net(*batch_tensors([sample]), attention="dense")[0]


def act(net: PolicyNet, sample: dict) -> int:
    return int(torch.argmax(log_probs(net, sample)))


# ----------------------------------------------------------------------------- collect


def gated_act(net: PolicyNet, sample: dict, gate: float, fallback: int) -> int:
    """The policy's most likely slot when its probability is at least ``gate``, else ``fallback``
    (the server's confidence gate, `NAV_MIN_CONFIDENCE` in `src/plan/learned.rs`)."""
    logp = log_probs(net, sample)
    best = int(torch.argmax(logp))
    return best if float(logp[best].exp()) >= gate else fallback


def region_rollouts(sim, session: str, planner: str, s: dict, steps: int = 0) -> np.ndarray:
    """The rollout costs (metres; ``Simulator.Observe(rollout=...)``, at most ``steps`` steps of
    the planner when > 0) of the trust region's slots where the region leaves a choice
    (``region_choice``); -1 everywhere else."""
    if not region_choice(s):
        return np.full(K_SLOTS, -1.0, np.float32)
    slots = [int(k) for k in np.flatnonzero(s["region"] & ~s["epm"].astype(bool))]
    return sim.observe(session, rollout=planner, rollout_slots=slots, rollout_steps=steps).rollout_costs


def collect(a: argparse.Namespace) -> None:
    import cogniplan_client as cc

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(a.seed)
    net = load_policy(a.policy) if a.policy else None
    record = {"command": " ".join(sys.argv), "args": vars(a), "episodes": []}
    t0 = time.time()
    if a.rollout and not a.region:
        raise SystemExit("--rollout needs --region (it rolls out the region's slots)")
    # Rollouts run one thread per slot: one ONNX Runtime session per CPU lets them predict at once.
    threads, deadline = (1, 600_000) if a.rollout else (None, None)
    with server(a.serve, a.target, out / "server.log", threads, deadline) as target, cc.Client(target) as c:
        sim = c.simulator
        for e in range(a.episodes):
            path = out / f"ep{e:04d}.npz"
            if path.exists():
                continue  # resumable
            kind = KINDS[e % 3] if a.kind == "all" else a.kind
            seed = a.seed + e
            r = sim.reset(kind, seed=seed, task=a.task, n_predictions=a.n_predictions, max_nodes=a.max_nodes,
                          max_steps=a.max_steps)
            samples, labels, actor_slots, st = [], [], [], r.state
            by_expert = by_policy = 0
            try:
                while not st.done:
                    o = sim.observe(r.session, label=a.label, costs=a.costs, trust_region=a.region)
                    if o.label_slot is None or (a.region and o.trust_region is None):
                        break
                    s = sparse_sample(o.require_policy())
                    s["costs"] = o.slot_costs
                    s["region"] = o.trust_region
                    if a.rollout:
                        s["rollout"] = region_rollouts(sim, r.session, a.rollout, s, a.rollout_steps)
                    samples.append(s)
                    labels.append(o.label_slot)
                    actor_slot = None
                    if a.actor:
                        # The planner's slot at the same state (the observation is cached).
                        actor_slot = sim.observe(r.session, label=a.actor).label_slot
                        actor_slots.append(-1 if actor_slot is None else actor_slot)
                    use_expert = (net is None and not a.actor) or rng.random() < a.beta
                    if use_expert:
                        slot = o.label_slot
                    elif net is not None and a.actor and a.gate > 0:
                        fallback = o.label_slot if actor_slot is None else actor_slot
                        slot = gated_act(net, s, a.gate, fallback)
                        by_policy += int(slot != fallback)
                    elif a.actor:
                        slot = o.label_slot if actor_slot is None else actor_slot
                    else:
                        slot = act(net, s)
                    by_expert += int(use_expert)
                    if s["epm"][slot]:
                        slot = o.label_slot
                    st = sim.step(r.session, slot=slot)
            except cc.CogniplanError as err:  # e.g. a graph beyond max_nodes: keep what we have
                print(f"episode {e}: {err}", file=sys.stderr)
            finally:
                sim.close(r.session)
            meta = {"kind": kind, "seed": seed, "status": st.status, "steps": st.steps,
                    "travel_m": st.travel_m, "explored_rate": st.explored_rate, "by_expert": by_expert}
            if a.actor:
                meta["actor"] = a.actor
            if a.gate > 0:
                meta["policy_overrides"] = by_policy
            if samples:
                save_episode(path, samples, labels, meta, actor_slots)
            record["episodes"].append(meta)
            print(f"[{time.time() - t0:7.0f} s] episode {e + 1}/{a.episodes} {kind}:{seed} {st.status} "
                  f"{st.steps} steps {st.travel_m:.0f} m, {len(samples)} samples", flush=True)
            record["wall_s"] = round(time.time() - t0, 1)
            with open(out / f"record-{int(t0)}.json", "w") as f:  # after every episode: killable
                json.dump(record, f, indent=1)


# ----------------------------------------------------------------------------- train


@dataclass
class TrainConfig:
    steps: int = 3000
    batch: int = 32
    lr: float = 3e-4
    weight_decay: float = 1e-4
    embed: int = 64
    heads: int = 4
    layers: int = 4
    seed: int = 0
    eval_frac: float = 0.05
    log_every: int = 100
    checkpoint_every: int = 250
    attention: str = "gathered"
    #: > 0: fit soft targets from the stored slot costs (metres; samples without costs keep
    #: their one-hot label). 0: the expert's slot.
    soft_tau: float = 0.0
    #: The guidepost column flags only the recorded actor's next node (``load_samples_file``).
    actor_hint: bool = False
    #: > 0: on samples with slot costs, minimise the policy's expected extra cost-to-go minus this
    #: temperature (metres) times its entropy (``cost_loss``) instead of the cross-entropy; samples
    #: without costs keep the cross-entropy on their label. Overrides ``soft_tau`` on costed samples.
    expected_cost: float = 0.0
    #: Extra costs above this many metres count as this many in ``expected_cost`` (a detour's exact
    #: length past some point says little about the step).
    cost_cap: float = 30.0
    #: Train (and score) only on the trust region's slots (``restrict_to_region``): the choice
    #: `cogniplan` leaves the policy in navigation. Needs episodes collected with ``--region``.
    #: Alone it forgets the other slots (on nav-round10r-eval navr1 picked a best step on 12% of
    #: the states when free to pick any slot, as at |Z| = 0); see ``region_and_full``.
    region_only: bool = False
    #: Every sample as it is, plus its region-restricted copy (``restrict_to_region``) where the
    #: region leaves a choice, meant to teach the region's tie-breaks and keep the choice among
    #: all slots (navigation without predictions has no region). navr2 kept neither
    #: (``records/navr2.json``); ``anchor`` did better.
    region_and_full: bool = False
    #: > 0 with ``region_only``: plus this times KL(initial policy ‖ policy) over all valid slots
    #: of each state (one forward pass: the region's distribution is the full one renormalised),
    #: to learn the region's tie-breaks while staying close to the initial policy on all slots
    #: (navr3, ``records/navr3.json``).
    anchor: float = 0.0
    #: The slot costs are the rollout costs of ``collect --rollout`` (the travel of the slot and
    #: then the rollout planner, e.g. ``risk+astar``, to the goal or for ``--rollout-steps``)
    #: instead of the true shortest cost-to-go; samples without rollouts get none. Use with
    #: ``region_only``: the rollouts cover the region's slots.
    rollout_costs: bool = False


def targets(batch: list[dict], labels: np.ndarray, tau: float) -> torch.Tensor:
    """Per-sample target distributions over the 25 slots: one-hot on the label, or (``tau`` > 0
    and the sample has costs) ``softmax(-(cost - min) / tau)`` over the valid slots."""
    q = torch.zeros(len(batch), K_SLOTS)
    q[torch.arange(len(batch)), torch.from_numpy(labels)] = 1.0
    if tau <= 0:
        return q
    for i, s in enumerate(batch):
        v = slot_extra(s)
        if v is None:
            continue
        ok, extra = v
        w = np.where(ok, np.exp(-extra / tau), 0.0)
        q[i] = torch.from_numpy(w / w.sum()).float()
    return q


def slot_extra(s: dict) -> tuple[np.ndarray, np.ndarray] | None:
    """For a sample with slot costs and a valid slot: the valid slots and each slot's extra
    cost-to-go over the cheapest valid one (metres; 0 on invalid slots). Else None."""
    c = s.get("costs")
    if c is None:
        return None
    ok = (c >= 0) & ~s["epm"].astype(bool)
    if not ok.any():
        return None
    return ok, np.where(ok, c - c[ok].min(), 0.0)


def cost_loss(batch: list[dict], labels: np.ndarray, logp: torch.Tensor, tau: float, lam: float,
              cap: float) -> torch.Tensor:
    """Per-sample training loss. ``lam`` > 0, samples with costs: ``(E_pi[min(extra, cap)] -
    lam * H(pi)) / lam``, the policy's expected extra cost-to-go (metres above the cheapest valid
    slot) with an entropy bonus, in units of ``lam``. Per state this is the KL divergence from pi to
    ``softmax(-extra / lam)`` up to a constant, so on one state it has the soft target's optimum;
    across states that one observation cannot tell apart it is minimised by
    ``softmax(-E[extra | observation] / lam)``, the step that is cheapest on average, where the
    cross-entropy to soft targets prefers the step most often best (even if it costs a long detour
    when it is not). Everything else: the cross-entropy to ``targets(batch, labels, tau)``."""
    lp = logp.clamp_min(-1e4)
    out = -(targets(batch, labels, tau) * lp).sum(-1)
    if lam <= 0:
        return out
    for i, s in enumerate(batch):
        v = slot_extra(s)
        if v is None:
            continue
        ok, extra = v
        pi = lp[i].exp() * torch.from_numpy(ok)
        out[i] = (pi * (torch.from_numpy(np.minimum(extra, cap)).float() / lam + lp[i])).sum()
    return out


def excess_cost(batch: list[dict], pick: torch.Tensor) -> list[float]:
    """The extra cost-to-go (metres) of each picked slot over the cheapest valid one, for samples
    with costs (NaN otherwise, or for an invalid pick)."""
    out = []
    for s, k in zip(batch, pick.tolist()):
        v = slot_extra(s)
        out.append(float(v[1][k]) if v is not None and v[0][k] else float("nan"))
    return out


def near_best(batch: list[dict], labels: np.ndarray, pick: torch.Tensor, tol: float = 1e-2) -> torch.Tensor:
    """Whether each picked slot is a best step: within ``tol`` m of the cheapest slot where the
    sample has costs, else the label itself."""
    out = []
    for s, y, k in zip(batch, labels, pick.tolist()):
        c = s.get("costs")
        if c is None:
            out.append(k == int(y))
        else:
            ok = (c >= 0) & ~s["epm"].astype(bool)
            out.append(bool(ok[k]) and c[k] <= c[ok].min() + tol)
    return torch.tensor(out, dtype=torch.float32)


def anchored(net: PolicyNet, teacher: PolicyNet, batch: list[dict], attention: str
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """For region-restricted samples (``restrict_to_region``): the policy's log-probabilities
    renormalised over each state's region, and the mean KL(teacher ‖ policy) over all its valid
    slots, both from one forward pass on the unrestricted states."""
    full = [dict(s, epm=s["epm_full"]) for s in batch]
    tensors = batch_tensors(full)
    nbr = neighbour_tensors(full) if attention == "gathered" else None
    lp_full = net(*tensors, attention=attention, nbr=nbr)
    with torch.no_grad():
        lp_teacher = teacher(*tensors, attention=attention, nbr=nbr)
    valid = ~torch.from_numpy(np.stack([s["epm_full"].astype(bool) for s in batch]))
    inside = ~torch.from_numpy(np.stack([s["epm"].astype(bool) for s in batch]))
    lp_region = torch.log_softmax(lp_full.masked_fill(~inside, -1e9), -1)
    kl = torch.where(valid, lp_teacher.exp() * (lp_teacher - lp_full.clamp_min(-1e4)), torch.zeros(()))
    return lp_region, kl.sum(-1).mean()


def train(a: argparse.Namespace) -> None:
    cfg = TrainConfig(**{k: getattr(a, k) for k in TrainConfig.__dataclass_fields__})
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    run = Path(a.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    if cfg.region_only and cfg.region_and_full:
        raise SystemExit("--region-only and --region-and-full exclude each other")
    if cfg.anchor > 0 and not cfg.region_only:
        raise SystemExit("--anchor needs --region-only")
    samples, labels = load_samples(a.data, cfg.actor_hint, cfg.rollout_costs)
    if cfg.region_only or cfg.region_and_full:
        inside, inside_labels = restrict_to_region(samples, labels)
        if cfg.region_only:
            samples, labels = inside, inside_labels
        else:
            samples, labels = samples + inside, np.concatenate([labels, inside_labels])
    if not samples:
        raise SystemExit(f"no samples in {a.data}" + (" with two or more region slots" if cfg.region_only else ""))
    F = samples[0]["x"].shape[1]
    net_cfg = NetConfig(feature_dim=F, embed=cfg.embed, heads=cfg.heads, layers=cfg.layers)
    net = PolicyNet(net_cfg)
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    step = 0
    latest = run / "latest.pt"
    init = latest if latest.exists() else (Path(a.init_from) if a.init_from else None)
    if init:
        ck = torch.load(init, map_location="cpu", weights_only=False)
        net.load_state_dict(ck["policy"])
        if init == latest:
            opt.load_state_dict(ck["optimizer"])
            step = ck["step"]
        print(f"resumed from {init} at step {step}")
    teacher = None
    if cfg.anchor > 0:
        if not a.init_from:
            raise SystemExit("--anchor needs --init-from (the policy to stay close to)")
        teacher = PolicyNet(net_cfg)
        teacher.load_state_dict(torch.load(a.init_from, map_location="cpu", weights_only=False)["policy"])
        teacher.eval()
    rng = np.random.default_rng(cfg.seed)
    order = rng.permutation(len(samples))
    n_eval = max(1, min(256, int(len(samples) * cfg.eval_frac)))
    held, train_idx = order[:n_eval], order[n_eval:]
    log_path = run / "log.csv"
    new_log = not log_path.exists()
    logf = open(log_path, "a", newline="")
    log = csv.writer(logf)
    if new_log:
        log.writerow(["step", "loss", "acc", "eval_loss", "eval_acc", "wall_s", "samples", "eval_excess_m"])
    t0 = time.time()

    def evaluate() -> tuple[float, float, float]:
        net.eval()
        tot, hit, n = 0.0, 0, 0
        extras: list[float] = []
        with torch.no_grad():
            for i in range(0, len(held), 64):
                idx = held[i:i + 64]
                batch = [samples[j] for j in idx]
                logp = net(*batch_tensors(batch), attention=cfg.attention,
                           nbr=neighbour_tensors(batch) if cfg.attention == "gathered" else None)
                tot += float(cost_loss(batch, labels[idx], logp, cfg.soft_tau, cfg.expected_cost,
                                       cfg.cost_cap).sum())
                hit += int(near_best(batch, labels[idx], logp.argmax(-1)).sum())
                extras += [e for e in excess_cost(batch, logp.argmax(-1)) if e == e]
                n += len(idx)
        net.train()
        return tot / n, hit / n, (float(np.mean(extras)) if extras else float("nan"))

    def checkpoint() -> None:
        tmp = run / "latest.pt.tmp"
        torch.save({"policy": net.state_dict(), "optimizer": opt.state_dict(), "step": step,
                    "config": net_cfg.to_dict(), "train": asdict(cfg), "data": list(a.data),
                    "samples": len(samples)}, tmp)
        os.replace(tmp, latest)

    # Batches of similar graph sizes pad less: sort a shuffled chunk by node count.
    sizes = np.array([len(samples[i]["x"]) for i in train_idx])
    net.train()
    run_loss, run_acc, k = 0.0, 0.0, 0
    while step < cfg.steps:
        chunk = rng.choice(len(train_idx), size=min(len(train_idx), cfg.batch * 16), replace=False)
        chunk = chunk[np.argsort(sizes[chunk], kind="stable")]
        for i in range(0, len(chunk) - cfg.batch + 1, cfg.batch):
            idx = train_idx[chunk[i:i + cfg.batch]]
            batch = [samples[j] for j in idx]
            if teacher is None:
                logp = net(*batch_tensors(batch), attention=cfg.attention,
                           nbr=neighbour_tensors(batch) if cfg.attention == "gathered" else None)
                anchor_kl = torch.zeros(())
            else:
                logp, anchor_kl = anchored(net, teacher, batch, cfg.attention)
            loss = cost_loss(batch, labels[idx], logp, cfg.soft_tau, cfg.expected_cost, cfg.cost_cap).mean()
            loss = loss + cfg.anchor * anchor_kl
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
            opt.step()
            step += 1
            run_loss += float(loss.detach())
            run_acc += float(near_best(batch, labels[idx], logp.argmax(-1)).mean())
            k += 1
            if step % cfg.log_every == 0:
                el, ea, ex = evaluate()
                log.writerow([step, round(run_loss / k, 4), round(run_acc / k, 4), round(el, 4), round(ea, 4),
                              round(time.time() - t0, 1), len(samples), round(ex, 4)])
                logf.flush()
                print(f"step {step}: loss {run_loss / k:.3f} acc {run_acc / k:.3f} | held-out loss {el:.3f} "
                      f"acc {ea:.3f} extra cost {ex:.2f} m | {time.time() - t0:.0f} s", flush=True)
                run_loss, run_acc, k = 0.0, 0.0, 0
            if step % cfg.checkpoint_every == 0:
                checkpoint()
            if step >= cfg.steps:
                break
    checkpoint()
    logf.close()


# ----------------------------------------------------------------------------- agreement


def agreement(a: argparse.Namespace) -> None:
    """How often a policy and the recorded actor pick the expert's slot, on the same states.

    On episodes collected with ``--actor``: the expert (label), the actor and the policy's most
    likely slot at every state; where the policy is at least ``--confidence`` sure and disagrees
    with the actor, which of the two the expert sides with (what a confidence gate would gain).
    On episodes collected with ``--costs``: how often the policy's most likely slot is a best step
    (within 1 cm of the cheapest slot) and the mean extra cost-to-go of its picks (metres), on all
    states and on those where it is at least ``--confidence`` sure; with an actor too, the same for
    the actor, and for both sides where the confident policy disagrees with it.
    """
    net = load_policy(a.policy)
    n = actor_ok = policy_ok = sure = sure_policy = sure_actor = 0
    costed = {"states": 0, "best": 0, "excess_m": 0.0, "sure": 0, "sure_best": 0, "sure_excess_m": 0.0,
              "actor_states": 0, "actor_best": 0, "actor_excess_m": 0.0, "disagree": 0,
              "disagree_policy_best": 0, "disagree_actor_best": 0, "disagree_policy_excess_m": 0.0,
              "disagree_actor_excess_m": 0.0, "label_states": 0, "label_excess_m": 0.0}
    for f in sorted(Path(a.data).glob("ep*.npz")):
        with np.load(f) as z:
            actor = z["actor"] if "actor" in z.files else None
        samples, labels = load_samples_file(f, getattr(a, "actor_hint", False),
                                            getattr(a, "rollout_costs", False))
        if getattr(a, "region_only", False):
            has = [i for i, s in enumerate(samples) if region_choice(s)]
            samples, lab_arr = restrict_to_region(samples, labels)
            labels = lab_arr.tolist()
            actor = None if actor is None else actor[has]
        for i, (s, lab) in enumerate(zip(samples, labels)):
            logp = log_probs(net, s)
            best = int(torch.argmax(logp))
            confident = float(logp[best].exp()) >= a.confidence
            if s.get("costs") is not None:
                c = s["costs"]
                ok = (c >= 0) & ~s["epm"].astype(bool)

                def excess(k: int) -> float:
                    return float(c[k] - c[ok].min()) if 0 <= k < K_SLOTS and ok[k] else float("nan")

                extra = excess(best)
                good = int(extra <= 1e-2)
                costed["states"] += 1
                costed["best"] += good
                costed["excess_m"] += extra
                if confident:
                    costed["sure"] += 1
                    costed["sure_best"] += good
                    costed["sure_excess_m"] += extra
                costed["label_excess_m"] += excess(lab) if ok[lab] else 0.0
                costed["label_states"] += int(ok[lab])
                if actor is not None and 0 <= actor[i] < K_SLOTS and ok[actor[i]]:
                    a_extra = excess(int(actor[i]))
                    costed["actor_states"] += 1
                    costed["actor_best"] += int(a_extra <= 1e-2)
                    costed["actor_excess_m"] += a_extra
                    if confident and best != actor[i]:
                        costed["disagree"] += 1
                        costed["disagree_policy_best"] += good
                        costed["disagree_actor_best"] += int(a_extra <= 1e-2)
                        costed["disagree_policy_excess_m"] += extra
                        costed["disagree_actor_excess_m"] += a_extra
            if actor is None:
                continue
            act_slot = actor[i]
            n += 1
            actor_ok += int(act_slot == lab)
            policy_ok += int(best == lab)
            if confident and best != act_slot:
                sure += 1
                sure_policy += int(best == lab)
                sure_actor += int(act_slot == lab)
    out: dict = {}
    if n:
        out.update({"states": n, "actor_agrees": actor_ok / n, "policy_agrees": policy_ok / n,
                    "confident_disagreements": sure, "there_expert_sides_with_policy": sure_policy,
                    "there_expert_sides_with_actor": sure_actor})
    if costed["states"]:
        k, m = costed["states"], max(costed["sure"], 1)
        out["costs"] = {"states": k, "policy_best_step": costed["best"] / k,
                        "policy_mean_excess_m": costed["excess_m"] / k, "confident_states": costed["sure"],
                        "confident_best_step": costed["sure_best"] / m,
                        "confident_mean_excess_m": costed["sure_excess_m"] / m,
                        "label_states": costed["label_states"],
                        "label_mean_excess_m": costed["label_excess_m"] / max(costed["label_states"], 1)}
        if costed["actor_states"]:
            na, nd = costed["actor_states"], max(costed["disagree"], 1)
            out["costs"].update({
                "actor_states": na, "actor_best_step": costed["actor_best"] / na,
                "actor_mean_excess_m": costed["actor_excess_m"] / na,
                "confident_disagreements": costed["disagree"],
                "there_policy_best_step": costed["disagree_policy_best"] / nd,
                "there_actor_best_step": costed["disagree_actor_best"] / nd,
                "there_policy_mean_excess_m": costed["disagree_policy_excess_m"] / nd,
                "there_actor_mean_excess_m": costed["disagree_actor_excess_m"] / nd})
    print(json.dumps(out, indent=1))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect", help="expert-labelled rollouts")
    c.add_argument("--out", required=True)
    c.add_argument("--serve", help="server binary to start")
    c.add_argument("--target", help="a running server's gRPC address")
    c.add_argument("--episodes", type=int, default=30)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--kind", default="all")
    c.add_argument("--task", default="explore")
    c.add_argument("--beta", type=float, default=1.0, help="probability of the expert acting")
    c.add_argument("--policy", help="checkpoint of the policy acting otherwise")
    c.add_argument("--actor", help="a server planner acting otherwise instead of a policy (e.g. risk+astar)")
    c.add_argument("--gate", type=float, default=0.0,
                   help="with --policy and --actor: the policy acts where it is at least this sure, the "
                        "actor elsewhere (as `cogniplan` does behind its confidence gate)")
    c.add_argument("--label", default="oracle",
                   help="the expert: oracle, or oracle-fresh (exploration: no commitment to a viewpoint "
                        "between steps, so a label depends on the state alone; for DAgger)")
    c.add_argument("--n-predictions", type=int, default=4)
    c.add_argument("--max-nodes", type=int, default=1024)
    c.add_argument("--max-steps", type=int, default=0, help="step limit per episode (0 = the map's default)")
    c.add_argument("--region", action="store_true",
                   help="navigation with predictions: also store each slot's trust-region flag (the slots "
                        "`cogniplan` lets its policy choose among), for `train --region-only`")
    c.add_argument("--costs", action="store_true",
                   help="navigation: also store each slot's privileged cost-to-go (for train --soft-tau)")
    c.add_argument("--rollout", default="",
                   help="with --region: also store, where the region leaves a choice, each region slot's "
                        "rollout cost under this planner (the travel of the slot and then the planner to "
                        "the goal, e.g. risk+astar), for train --rollout-costs")
    c.add_argument("--rollout-steps", type=int, default=0,
                   help="with --rollout: the most steps of the planner after the slot, then the true "
                        "distance left is added (0: to the goal)")
    t = sub.add_parser("train", help="behaviour cloning on collected samples")
    t.add_argument("--data", action="append", required=True)
    t.add_argument("--run-dir", required=True)
    t.add_argument("--init-from")
    for f in TrainConfig.__dataclass_fields__.values():
        if isinstance(f.default, bool):
            t.add_argument("--" + f.name.replace("_", "-"), action="store_true")
        else:
            t.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
    g = sub.add_parser("agreement", help="policy and actor against the expert on --actor episodes")
    g.add_argument("--data", required=True)
    g.add_argument("--policy", required=True)
    g.add_argument("--confidence", type=float, default=0.8)
    g.add_argument("--actor-hint", action="store_true",
                   help="score a policy trained with --actor-hint (guidepost = the actor's next node)")
    g.add_argument("--region-only", action="store_true",
                   help="score only states with two or more trust-region slots, and only those slots "
                        "(episodes collected with --region)")
    g.add_argument("--rollout-costs", action="store_true",
                   help="score on the rollout costs (episodes collected with --rollout)")
    a = ap.parse_args(argv)
    {"collect": collect, "train": train, "agreement": agreement}[a.cmd](a)


if __name__ == "__main__":
    main()
