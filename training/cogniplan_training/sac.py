"""Discrete SAC with the privileged critic (spec §7.3), driving the Rust simulator over gRPC.

The policy sees the policy observation (the prediction-augmented belief graph); the twin Q
networks and their targets see the critic observation (the same slots on the ground-truth graph).
Navigation (spec §7.4) has no privileged critic: its Qs see the policy observation.

    python -m cogniplan_training.sac --serve ../target/release/cogniplan --run-dir /work/runs/sac1 \\
        --init-policy /work/runs/bc2/latest.pt --episodes 200 --envs 4 --seed 0

* **Rollouts:** ``--envs`` simulator sessions step in lock step; their observations are batched
  through one policy forward pass and actions are sampled (stochastic, as in training). Server
  calls run on a thread pool, so the server works on several sessions at once.
* **Updates:** after each finished episode, once the buffer holds ``min_buffer`` transitions: keep
  the newest ``buffer`` transitions and do ``updates_per_episode`` gradient steps of batch ``batch``
  (policy, then Q1, Q2, then α; targets copied every ``target_every`` gradient steps, or moved
  by ``tau`` each step when ``tau`` > 0: Polyak averaging, not in the paper).
* **Critic warm-up** (not in the paper; for starting from a cloned policy): the first
  ``critic_warmup`` gradient steps update only the Qs and α, so an untrained critic does not undo
  the cloned policy.
* **Monte-Carlo critic fit** (not in the paper): the first ``mc_steps`` gradient steps regress Q1
  and Q2 at the taken slot onto the transition's return-to-go (the scaled rewards summed to the end
  of an episode that terminated; cut or dropped episodes have none), so the critic starts from
  the cloned policy's value instead of a bootstrap that carries the return back one target copy at
  a time. The targets are then copied from the fitted critics and TD learning goes on. A step
  with no such transition in the buffer is a TD step. Before a finished episode enters the
  buffer, the critic is scored on it (``critic_r2``: 1 − MSE / variance of its returns-to-go,
  out of sample) so the log shows whether the critic knows the value.
* **Reward scale** (not in the paper): rewards are multiplied by ``reward_scale`` before they are
  stored, so that returns of −400 … +20 stay within the reach of a small critic at Adam's step
  sizes. The logged return is the unscaled one.
* **Critic pool** (``--critic-pool sum``, not in the paper): the Q head also reads a sum over the
  nodes of the encoder's output (``policy_net.QNet``), so it can count what is left to explore.
* **Offline critic** (``--init-critic``, not in the paper): both Qs and their targets start from a
  ``critic_fit.py`` fit on dumped episodes (``--dump-dir``); its size replaces ``--embed`` etc.
* **Resume:** ``run-dir/latest.pt`` holds every network, target, optimiser, log α and counters
  (the replay buffer is not saved: a resumed run refills it). ``log.csv`` has one row per episode.
* Episode *e* uses map kind ``KINDS[e % 3]`` and map seed ``seed + e`` (training maps are seeds
  below 1 000 000). An episode cut by ``max_steps`` (status STEP_LIMIT) is not terminal: its last
  transition bootstraps. Every env's actions are drawn from one generator, one batch at a time,
  so an episode's actions also depend on which episodes share its batches. The same command
  gives the same episodes, but another ``--envs`` can change every episode, and another
  ``--episodes`` can change those still running once the last episode has started (a slot with
  no episode to start stays empty). To repeat a run that was stopped by hand, rerun it with its
  own ``--episodes`` and stop it once the episodes wanted have finished.

The checkpoint keeps the ``policy`` and ``config`` keys of the imitation checkpoints, so
``export_policy.py`` exports it as it is.
"""

from __future__ import annotations

import argparse
import copy
import csv
import json
import math
import os
import sys
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from .imitate import KINDS, batch_tensors, neighbour_tensors, server, sparse_sample
from .policy_net import K_SLOTS, NetConfig, PolicyNet, QNet


@dataclass
class SacConfig:
    episodes: int = 200
    envs: int = 4
    batch: int = 16
    buffer: int = 10000
    min_buffer: int = 2000
    updates_per_episode: int = 8
    target_every: int = 64
    gamma: float = 1.0
    lr_policy: float = 1e-5
    lr_q: float = 1e-5
    lr_alpha: float = 1e-4
    log_alpha0: float = -2.0
    target_entropy_frac: float = 0.05
    clip_policy: float = 100.0
    clip_q: float = 20000.0
    critic_warmup: int = 0
    mc_steps: int = 0
    tau: float = 0.0
    reward_scale: float = 1.0
    critic_pool: str = "none"
    embed: int = 64
    heads: int = 4
    layers: int = 4
    seed: int = 0
    task: str = "explore"
    kind: str = "all"
    n_predictions: int = 4
    max_steps: int = 0
    max_nodes: int = 1024
    checkpoint_every: int = 4
    attention: str = "gathered"


@dataclass
class Transition:
    s: dict
    c: dict
    a: int
    r: float
    done: bool
    s2: dict
    c2: dict
    g: float = math.nan  # return-to-go (scaled), NaN when the episode did not terminate


def returns_to_go(rewards: list[float], gamma: float) -> list[float]:
    """G_t = r_t + γ·G_{t+1} with G after the last reward 0 (an episode that terminated)."""
    out, acc = [0.0] * len(rewards), 0.0
    for t in range(len(rewards) - 1, -1, -1):
        acc = rewards[t] + gamma * acc
        out[t] = acc
    return out


def polyak(target: torch.nn.Module, online: torch.nn.Module, tau: float) -> None:
    """θ_target ← (1 − τ)·θ_target + τ·θ_online."""
    with torch.no_grad():
        for pt, p in zip(target.parameters(), online.parameters()):
            pt.mul_(1.0 - tau).add_(p, alpha=tau)


# ----------------------------------------------------------------------------- losses


def _forward(net: torch.nn.Module, samples: list[dict], attention: str) -> torch.Tensor:
    nbr = neighbour_tensors(samples) if attention == "gathered" else None
    return net(*batch_tensors(samples), attention=attention, nbr=nbr)


@dataclass
class Nets:
    policy: PolicyNet
    q1: QNet
    q2: QNet
    q1_t: QNet
    q2_t: QNet
    log_alpha: torch.Tensor


def sac_losses(n: Nets, batch: list[Transition], target_entropy: float, gamma: float,
               attention: str = "gathered") -> dict[str, torch.Tensor]:
    """Spec §7.3 losses of one batch: policy, Q1, Q2 and α, plus the policy's entropy."""
    alpha = n.log_alpha.exp().detach()
    a = torch.tensor([t.a for t in batch]).view(-1, 1)
    r = torch.tensor([t.r for t in batch], dtype=torch.float32)
    done = torch.tensor([float(t.done) for t in batch])
    crit = [t.c for t in batch]
    logp = _forward(n.policy, [t.s for t in batch], attention)  # (B, K)
    p = logp.exp()
    q1 = _forward(n.q1, crit, attention)
    q2 = _forward(n.q2, crit, attention)
    q_min = torch.min(q1, q2).detach()
    policy_loss = (p * (alpha * logp - q_min)).sum(-1).mean()
    with torch.no_grad():
        logp2 = _forward(n.policy, [t.s2 for t in batch], attention)
        p2 = logp2.exp()
        crit2 = [t.c2 for t in batch]
        qt = torch.min(_forward(n.q1_t, crit2, attention), _forward(n.q2_t, crit2, attention))
        v2 = (p2 * (qt - alpha * logp2)).sum(-1)
        y = r + gamma * (1.0 - done) * v2
    q1_loss = F.mse_loss(q1.gather(1, a).squeeze(1), y)
    q2_loss = F.mse_loss(q2.gather(1, a).squeeze(1), y)
    neg_entropy = (p * logp).sum(-1).detach()
    alpha_loss = -(n.log_alpha * (neg_entropy + target_entropy)).mean()
    return {"policy": policy_loss, "q1": q1_loss, "q2": q2_loss, "alpha": alpha_loss,
            "entropy": -neg_entropy.mean(), "q_mean": q_min.gather(1, a).mean()}


def _q_taken(n: Nets, batch: list[Transition], attention: str) -> tuple[torch.Tensor, torch.Tensor]:
    """Q1 and Q2 on the critic observations at the taken slots, each (B,)."""
    a = torch.tensor([t.a for t in batch]).view(-1, 1)
    crit = [t.c for t in batch]
    return (_forward(n.q1, crit, attention).gather(1, a).squeeze(1),
            _forward(n.q2, crit, attention).gather(1, a).squeeze(1))


def mc_losses(n: Nets, batch: list[Transition], attention: str = "gathered") -> dict[str, torch.Tensor]:
    """Q1 and Q2 at the taken slot regressed onto the return-to-go (no target pass)."""
    g = torch.tensor([t.g for t in batch], dtype=torch.float32)
    q1, q2 = _q_taken(n, batch, attention)
    return {"q1": F.mse_loss(q1, g), "q2": F.mse_loss(q2, g),
            "q_mean": torch.min(q1, q2).detach().mean()}


def critic_r2(n: Nets, episode: list[Transition], attention: str = "gathered",
              chunk: int = 32) -> float:
    """1 − MSE / Var of min(Q1, Q2) at the taken slots against the returns-to-go of one episode."""
    if len(episode) < 2:
        return math.nan
    q = []
    with torch.no_grad():
        for i in range(0, len(episode), chunk):
            q.append(torch.min(*_q_taken(n, episode[i:i + chunk], attention)))
    qv = torch.cat(q).double()
    g = torch.tensor([t.g for t in episode], dtype=torch.float64)
    var = float(g.var(unbiased=False))
    return 1.0 - float((qv - g).pow(2).mean()) / var if var > 0 else math.nan


# ----------------------------------------------------------------------------- trainer


class Trainer:
    def __init__(self, cfg: SacConfig, run: Path, init_policy: str | None, init_critic: str | None = None):
        self.cfg, self.run = cfg, run
        torch.manual_seed(cfg.seed)
        F_dim = 9 if cfg.task == "navigate" else 6
        pcfg = NetConfig(feature_dim=F_dim, embed=cfg.embed, heads=cfg.heads, layers=cfg.layers)
        qcfg = NetConfig(feature_dim=F_dim, embed=cfg.embed, heads=cfg.heads, layers=cfg.layers,
                         pool=cfg.critic_pool)
        latest = run / "latest.pt"
        init = None
        if init_policy and not latest.exists():
            init = torch.load(init_policy, map_location="cpu", weights_only=False)
            pcfg = NetConfig(**init["config"])
        critic = None
        if init_critic and not latest.exists():
            critic = torch.load(init_critic, map_location="cpu", weights_only=False)
            qcfg = NetConfig(**critic["q_config"])
            fit_gamma = critic.get("gamma", 1.0)  # fits saved before --gamma are undiscounted
            if fit_gamma != cfg.gamma:  # its values are of another return
                raise ValueError(f"{init_critic} was fitted to returns discounted by {fit_gamma}; "
                                 f"this run has gamma {cfg.gamma}")
        self.pcfg, self.qcfg = pcfg, qcfg
        policy = PolicyNet(pcfg)  # the observation already masks the robot's own slot
        q1, q2 = QNet(qcfg), QNet(qcfg)
        if critic is not None:  # both critics (and so both targets) start from the offline fit
            q1.load_state_dict(critic["q"])
            q2.load_state_dict(critic["q"])
            print(f"critics initialised from {init_critic}")
        self.nets = Nets(policy, q1, q2, copy.deepcopy(q1), copy.deepcopy(q2),
                         torch.tensor(cfg.log_alpha0, requires_grad=True))
        self.opt_p = torch.optim.Adam(policy.parameters(), lr=cfg.lr_policy)
        self.opt_q1 = torch.optim.Adam(q1.parameters(), lr=cfg.lr_q)
        self.opt_q2 = torch.optim.Adam(q2.parameters(), lr=cfg.lr_q)
        self.opt_a = torch.optim.Adam([self.nets.log_alpha], lr=cfg.lr_alpha)
        self.episode, self.grad_steps, self.since_target = 0, 0, 0
        self.target_entropy = cfg.target_entropy_frac * math.log(K_SLOTS)
        if latest.exists():
            self.load(latest)
            print(f"resumed from {latest}: episode {self.episode}, {self.grad_steps} gradient steps")
        elif init is not None:
            policy.load_state_dict(init["policy"])
            print(f"policy initialised from {init_policy}")

    def save(self) -> None:
        n = self.nets
        tmp = self.run / "latest.pt.tmp"
        torch.save({"policy": n.policy.state_dict(), "q1": n.q1.state_dict(), "q2": n.q2.state_dict(),
                    "q1_target": n.q1_t.state_dict(), "q2_target": n.q2_t.state_dict(),
                    "log_alpha": n.log_alpha.detach().clone(),
                    "opt_policy": self.opt_p.state_dict(), "opt_q1": self.opt_q1.state_dict(),
                    "opt_q2": self.opt_q2.state_dict(), "opt_alpha": self.opt_a.state_dict(),
                    "episode": self.episode, "grad_steps": self.grad_steps,
                    "since_target": self.since_target, "config": self.pcfg.to_dict(),
                    "q_config": self.qcfg.to_dict(), "sac": asdict(self.cfg)}, tmp)
        os.replace(tmp, self.run / "latest.pt")

    def load(self, path: Path) -> None:
        ck = torch.load(path, map_location="cpu", weights_only=False)
        self.pcfg, self.qcfg = NetConfig(**ck["config"]), NetConfig(**ck["q_config"])
        n = self.nets
        n.policy = PolicyNet(self.pcfg)
        n.q1, n.q2, n.q1_t, n.q2_t = (QNet(self.qcfg) for _ in range(4))
        for net, key in ((n.policy, "policy"), (n.q1, "q1"), (n.q2, "q2"), (n.q1_t, "q1_target"),
                         (n.q2_t, "q2_target")):
            net.load_state_dict(ck[key])
        n.log_alpha = ck["log_alpha"].clone().requires_grad_(True)
        self.opt_p = torch.optim.Adam(n.policy.parameters(), lr=self.cfg.lr_policy)
        self.opt_q1 = torch.optim.Adam(n.q1.parameters(), lr=self.cfg.lr_q)
        self.opt_q2 = torch.optim.Adam(n.q2.parameters(), lr=self.cfg.lr_q)
        self.opt_a = torch.optim.Adam([n.log_alpha], lr=self.cfg.lr_alpha)
        for opt, key in ((self.opt_p, "opt_policy"), (self.opt_q1, "opt_q1"), (self.opt_q2, "opt_q2"),
                         (self.opt_a, "opt_alpha")):
            opt.load_state_dict(ck[key])
        self.episode, self.grad_steps = ck["episode"], ck["grad_steps"]
        self.since_target = ck["since_target"]

    def in_mc_phase(self) -> bool:
        return self.grad_steps < self.cfg.mc_steps

    def update(self, batch: list[Transition]) -> dict[str, float]:
        """One gradient step: Monte-Carlo on Q1, Q2 in the MC phase (if every transition of
        ``batch`` has a return-to-go), else the SAC step of spec §7.3."""
        cfg, n = self.cfg, self.nets
        mc = self.in_mc_phase() and all(math.isfinite(t.g) for t in batch)
        if mc:
            L = mc_losses(n, batch, cfg.attention)
        else:
            L = sac_losses(n, batch, self.target_entropy, cfg.gamma, cfg.attention)
        if not mc and self.grad_steps >= max(cfg.critic_warmup, cfg.mc_steps):
            self.opt_p.zero_grad()
            L["policy"].backward()
            torch.nn.utils.clip_grad_norm_(n.policy.parameters(), cfg.clip_policy)
            self.opt_p.step()
        for opt, net, key in ((self.opt_q1, n.q1, "q1"), (self.opt_q2, n.q2, "q2")):
            opt.zero_grad()
            L[key].backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.clip_q)
            opt.step()
        if not mc:
            self.opt_a.zero_grad()
            L["alpha"].backward()
            self.opt_a.step()
        self.grad_steps += 1
        self.since_target += 1
        if self.grad_steps == cfg.mc_steps or (cfg.tau <= 0 and self.since_target >= cfg.target_every):
            # After the Monte-Carlo fit the targets start from the fitted critics.
            n.q1_t.load_state_dict(n.q1.state_dict())
            n.q2_t.load_state_dict(n.q2.state_dict())
            self.since_target = 0
        elif cfg.tau > 0:
            polyak(n.q1_t, n.q1, cfg.tau)
            polyak(n.q2_t, n.q2, cfg.tau)
        out = {k: float(v.detach()) for k, v in L.items()}
        out["mc"] = float(mc)
        return out

    def sample(self, buf: "deque[Transition]", rng: np.random.Generator) -> list[Transition]:
        """A batch without replacement; in the MC phase from the transitions with a return-to-go."""
        pool = range(len(buf))
        if self.in_mc_phase():
            known = [j for j in pool if math.isfinite(buf[j].g)]
            if known:
                pool = known
        idx = rng.choice(len(pool), size=min(self.cfg.batch, len(pool)), replace=False)
        return [buf[pool[j]] for j in idx]


def dump_episode(out: Path, kind: str, seed: int, traj: list[Transition], reward_scale: float) -> Path:
    """Writes a terminated episode's critic observations, taken slots, rewards and returns-to-go
    (both scaled) to ``out/<kind>_<seed>.pt``, for fitting critics offline (``critic_fit.py``)."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{kind}_{seed}.pt"
    tmp = path.with_suffix(".pt.tmp")
    torch.save({"kind": kind, "seed": seed, "reward_scale": reward_scale, "c": [t.c for t in traj],
                "a": [t.a for t in traj], "r": [t.r for t in traj], "g": [t.g for t in traj]}, tmp)
    os.replace(tmp, path)
    return path


def act(policy: PolicyNet, samples: list[dict], gen: torch.Generator) -> list[int]:
    """Sampled slots of a batch of policy observations."""
    with torch.no_grad():
        logp = _forward(policy, samples, "dense")
    return [int(a) for a in torch.multinomial(logp.exp(), 1, generator=gen).squeeze(1)]


def train(a: argparse.Namespace) -> None:
    import cogniplan_client as cc

    cfg = SacConfig(**{k: getattr(a, k) for k in SacConfig.__dataclass_fields__})
    run = Path(a.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(max(1, os.cpu_count() or 1))
    tr = Trainer(cfg, run, a.init_policy, getattr(a, "init_critic", None))
    privileged = cfg.task == "explore"
    rng = np.random.default_rng(cfg.seed + tr.episode)
    gen = torch.Generator().manual_seed(cfg.seed + tr.episode)
    buf: deque[Transition] = deque(maxlen=cfg.buffer)
    log_path = run / "log.csv"
    new_log = not log_path.exists()
    logf = open(log_path, "a", newline="")
    log = csv.writer(logf)
    if new_log:
        log.writerow(["episode", "kind", "seed", "status", "steps", "return", "travel_m", "explored",
                      "grad_steps", "alpha", "entropy", "policy_loss", "q1_loss", "q2_loss", "q_mean",
                      "critic_r2", "buffer", "wall_s"])
    with open(run / "command.txt", "a") as f:
        f.write(" ".join(sys.argv) + "\n")
    t0 = time.time()
    pool = ThreadPoolExecutor(max_workers=cfg.envs)

    def observe(sim, sid):
        o = sim.observe(sid, critic=privileged)
        s = sparse_sample(o.require_policy())
        return s, (sparse_sample(o.critic) if privileged else s)

    # Several envs step at once: the started server splits the CPUs between generator sessions
    # (CPUs / envs ONNX Runtime threads each), so their predictions run side by side in its session
    # pool. On 2 CPUs this is about as fast as one 2-thread session (README, "The service").
    threads = max(1, (os.cpu_count() or 1) // cfg.envs) if cfg.envs > 1 else None
    with server(a.serve, a.target, run / "server.log", threads) as target, cc.Client(target) as client:
        sim = client.simulator
        slots: list[dict | None] = [None] * cfg.envs
        next_episode = tr.episode

        def start(i: int) -> None:
            nonlocal next_episode
            if next_episode >= cfg.episodes:
                slots[i] = None
                return
            e = next_episode
            next_episode += 1
            kind = KINDS[e % 3] if cfg.kind == "all" else cfg.kind
            r = sim.reset(kind, seed=cfg.seed + e, task=cfg.task, n_predictions=cfg.n_predictions,
                          max_nodes=cfg.max_nodes, max_steps=cfg.max_steps)
            s, c = observe(sim, r.state.session)
            slots[i] = {"e": e, "kind": kind, "sid": r.state.session, "s": s, "c": c, "ret": 0.0,
                        "traj": []}

        for i in range(cfg.envs):
            start(i)
        last: dict[str, float] = {}
        while any(slots):
            live = [i for i in range(cfg.envs) if slots[i] is not None]
            actions = act(tr.nets.policy, [slots[i]["s"] for i in live], gen)

            def advance(i: int, slot: int):
                env = slots[i]
                try:
                    st = sim.step(env["sid"], slot=slot)
                    # A terminal next state is never used (1 - done = 0); a truncated one bootstraps.
                    terminal = st.done and not st.truncated
                    nxt = (env["s"], env["c"]) if terminal else observe(sim, env["sid"])
                    return st, nxt
                except cc.CogniplanError as err:  # e.g. a graph beyond max_nodes: drop the episode
                    return err, None

            results = list(pool.map(lambda ia: advance(*ia), zip(live, actions)))
            for i, slot, (st, nxt) in zip(live, actions, results):
                env = slots[i]
                if nxt is None:
                    print(f"episode {env['e']}: {st}; dropped", file=sys.stderr, flush=True)
                    buf.extend(env["traj"])  # no return-to-go: TD only
                    sim.close(env["sid"])
                    start(i)
                    continue
                s2, c2 = nxt
                terminal = st.done and not st.truncated
                r = float(st.reward) * cfg.reward_scale
                env["traj"].append(Transition(env["s"], env["c"], slot, r, terminal, s2, c2))
                env["ret"] += float(st.reward)
                env["s"], env["c"] = s2, c2
                if not st.done:
                    continue
                sim.close(env["sid"])
                traj, r2 = env["traj"], math.nan
                if terminal:
                    for t, g in zip(traj, returns_to_go([t.r for t in traj], cfg.gamma)):
                        t.g = g
                    if len(buf) >= cfg.min_buffer:
                        r2 = critic_r2(tr.nets, traj, cfg.attention)
                if getattr(a, "dump_dir", None) and terminal:
                    dump_episode(Path(a.dump_dir), env["kind"], cfg.seed + env["e"], traj, cfg.reward_scale)
                buf.extend(traj)
                tr.episode += 1
                if len(buf) >= cfg.min_buffer:
                    for _ in range(cfg.updates_per_episode):
                        last = tr.update(tr.sample(buf, rng))
                log.writerow([env["e"], env["kind"], cfg.seed + env["e"], st.status, st.steps,
                              round(env["ret"], 3), round(st.travel_m, 1), round(st.explored_rate, 4),
                              tr.grad_steps, round(float(tr.nets.log_alpha.detach().exp()), 5),
                              *(round(last[k], 5) if k in last else "" for k in
                                ("entropy", "policy", "q1", "q2", "q_mean")),
                              "" if math.isnan(r2) else round(r2, 4), len(buf),
                              round(time.time() - t0, 1)])
                logf.flush()
                print(f"[{time.time() - t0:7.0f} s] episode {tr.episode}/{cfg.episodes} {env['kind']}:"
                      f"{cfg.seed + env['e']} {st.status} {st.steps} steps {st.travel_m:.0f} m "
                      f"return {env['ret']:.2f} | buffer {len(buf)}, {tr.grad_steps} gradient steps"
                      + (f", {'MC' if last['mc'] else 'TD'} q1 loss {last['q1']:.3f}" if last else "")
                      + ("" if math.isnan(r2) else f", critic R² {r2:.3f}"),
                      flush=True)
                if tr.episode % cfg.checkpoint_every == 0:
                    tr.save()
                start(i)
    tr.save()
    logf.close()
    pool.shutdown()
    (run / "summary.json").write_text(json.dumps({"episode": tr.episode, "grad_steps": tr.grad_steps,
                                                  "wall_s": round(time.time() - t0, 1)}, indent=1))


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run-dir", required=True)
    ap.add_argument("--serve", help="server binary to start")
    ap.add_argument("--target", help="a running server's gRPC address")
    ap.add_argument("--init-policy", help="an imitation checkpoint to start the policy from")
    ap.add_argument("--init-critic", help="a critic_fit.py critic.pt to start both Q networks from")
    ap.add_argument("--dump-dir", help="also write every terminated episode's critic data here")
    for f in SacConfig.__dataclass_fields__.values():
        ap.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
    train(ap.parse_args(argv))


if __name__ == "__main__":
    main()
