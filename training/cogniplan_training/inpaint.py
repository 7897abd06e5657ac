"""Conditional WGAN-GP layout inpainting (spec §4): generator, discriminator, losses, schedule.

One file, CleanRL style: every hyperparameter in `Config` (the paper's names), data, networks,
losses and the loop read top to bottom. Runs on CPU (2 cores here) and uses a GPU when present.
Resumable: `--run-dir` holds `latest.pt` (weights, optimiser states, iteration, RNG states), which a
new invocation with the same `--run-dir` continues from.

    python -m cogniplan_training.inpaint --data /work/data/inpaint-train \
        --eval-data /work/data/inpaint-eval --run-dir runs/gen1 --iterations 20000

Data: the output of `cogniplan dataset inpaint` (manifest.jsonl, part/*.png beliefs with
255/127/1, full/*.png ground truths with 255/1). Training uses random crops (`crop`, a multiple of
16) around known cells with random 90° rotations; the network is fully convolutional, so the
exported model runs on whole maps.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import random
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
from PIL import Image
from scipy.ndimage import distance_transform_edt

# Conditioning vectors of spec §4.3, in order (room, tunnel, outdoor mixtures).
Z_VECTORS = [
    (0.333, 0.333, 0.333),
    (1.0, 0.0, 0.0),
    (0.0, 1.0, 0.0),
    (0.0, 0.0, 1.0),
    (0.6, 0.2, 0.2),
    (0.2, 0.6, 0.2),
    (0.2, 0.2, 0.6),
]


CLASS_NAMES = ("room", "tunnel", "outdoor")
EVAL_KEYS = ["mae", "iou", "f1", "f1_all_free", "f1_room", "f1_tunnel", "f1_outdoor"]


@dataclass
class Config:
    data: str = "/work/data/inpaint-train"
    eval_data: str = ""
    run_dir: str = "runs/inpaint"
    seed: int = 42
    crop: int = 128  # training window (cells); multiple of 16
    batch_size: int = 16
    iterations: int = 20000
    warmup: int = 2000  # reconstruction-only iterations (paper: 10000 of 500000)
    n_critic: int = 5
    lr: float = 1e-4
    beta1: float = 0.5
    beta2: float = 0.9
    lambda_gp: float = 20.0
    gamma_sd: float = 0.95  # spatial discount of the l1 loss
    w_ae: float = 20.0
    w_l1: float = 0.5
    w_f1: float = 0.2
    w_gan: float = 1e-4
    # Not in the paper: soft Dice of free space over the unknown cells only. With a few thousand
    # CPU iterations instead of 500k, the spec's losses collapse sparse tunnel layouts to "all
    # occupied"; this term rewards continuing free space into the unknown. 0 = the spec's losses.
    w_f1u: float = 0.0
    # Not in the paper: the same Dice with each unknown cell weighted by the l1's discount gamma^d
    # (d = distance to the nearest known cell). The unweighted term lets cells far from the known
    # area, which nothing else constrains, turn free; this one scores where planners look.
    w_f1d: float = 0.0
    # Slope of the smooth step at the binarisation threshold (-0.3, spec §4.4) through which the
    # f1u/f1d Dice terms see the prediction; 0 = the soft value (v+1)/2 as in the spec's Dice.
    dice_sharpness: float = 0.0
    # Not in the paper: exponential moving average of the generator's weights (decay per
    # generator step; 0 = off). Evaluation, snapshots and export use the averaged weights.
    ema: float = 0.0
    # Not in the paper: sampling probability of each class (room, tunnel, outdoor), e.g.
    # "0.25,0.5,0.25"; empty = uniform over samples.
    class_probs: str = ""
    init_from: str = ""  # start a fresh run from another run's latest.pt (weights and optimisers)
    ngf: int = 16  # generator width (paper: 16)
    ndf: int = 16
    threads: int = 2
    log_every: int = 50
    eval_every: int = 1000
    ckpt_every: int = 250
    eval_crops: int = 256
    device: str = "auto"


# ---------------------------------------------------------------- networks (spec §4.1)


class Generator(nn.Module):
    """Dilated-conv inpainting generator: 5 input channels (belief, z x3, mask) -> 1, in [-1, 1]."""

    def __init__(self, ngf: int = 16):
        super().__init__()
        c1, c2, c4 = ngf, 2 * ngf, 4 * ngf

        def conv(i, o, k=3, s=1, d=1):
            return nn.Conv2d(i, o, k, s, padding=d * (k - 1) // 2, dilation=d)

        self.convs = nn.ModuleList(
            [
                conv(5, c1, 5),
                conv(c1, c2, 3, 2),
                conv(c2, c2),
                conv(c2, c4, 3, 2),
                conv(c4, c4),
                conv(c4, c4),
                conv(c4, c4, d=2),
                conv(c4, c4, d=4),
                conv(c4, c4, d=8),
                conv(c4, c4, d=16),
                conv(c4, c4),
                conv(c4, c4),
            ]
        )
        self.up1 = nn.ModuleList([conv(c4, c2), conv(c2, c2)])
        self.up2 = nn.ModuleList([conv(c2, c1), conv(c1, c1 // 2)])
        self.out = conv(c1 // 2, 1)

    def forward(self, x: torch.Tensor, mask: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        b, _, h, w = x.shape
        zmap = z.view(b, 3, 1, 1).expand(b, 3, h, w)
        y = torch.cat([x, zmap, mask], dim=1)
        for c in self.convs:
            y = F.elu(c(y))
        y = F.interpolate(y, scale_factor=2, mode="nearest")
        for c in self.up1:
            y = F.elu(c(y))
        y = F.interpolate(y, scale_factor=2, mode="nearest")
        for c in self.up2:
            y = F.elu(c(y))
        return torch.clamp(self.out(y), -1.0, 1.0)


class Discriminator(nn.Module):
    """4 strided 5x5 convs with LeakyReLU(0.2), then a linear critic (input side `size`)."""

    def __init__(self, size: int, ndf: int = 16):
        super().__init__()
        chans = [1, ndf, 2 * ndf, 4 * ndf, 4 * ndf]
        self.convs = nn.ModuleList(
            [nn.Conv2d(chans[i], chans[i + 1], 5, 2, 2) for i in range(4)]
        )
        self.fc = nn.Linear(4 * ndf * (size // 16) ** 2, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        for c in self.convs:
            x = F.leaky_relu(c(x), 0.2)
        return self.fc(x.flatten(1))


# ---------------------------------------------------------------- data


def normalise(v: np.ndarray) -> np.ndarray:
    """Pixel values 0..255 -> [-1, 1] (free 1.0, unknown -0.0039, occupied -0.992)."""
    return v.astype(np.float32) / 255.0 * 2.0 - 1.0


def parse_class_probs(text: str) -> np.ndarray | None:
    """Parses "a,b,c" into normalised sampling probabilities of (room, tunnel, outdoor); empty -> None."""
    if not text.strip():
        return None
    try:
        p = np.array([float(v) for v in text.split(",")], dtype=np.float64)
    except ValueError as e:
        raise ValueError(f"class_probs {text!r}: expected three numbers, e.g. 0.25,0.5,0.25") from e
    if p.shape != (len(CLASS_NAMES),) or (p < 0).any() or p.sum() <= 0:
        raise ValueError(f"class_probs {text!r}: expected three non-negative numbers with a positive sum")
    return p / p.sum()


def load_grey(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("L"), dtype=np.uint8)


class InpaintData:
    """All samples of one dataset folder in memory, with seeded random crops."""

    def __init__(self, root: str, crop: int, rng: np.random.Generator, class_probs: str = ""):
        self.root = Path(root)
        self.crop = crop
        self.rng = rng
        self.class_probs = parse_class_probs(class_probs)
        lines = (self.root / "manifest.jsonl").read_text().splitlines()
        self.samples = [json.loads(l) for l in lines if l.strip()]
        if not self.samples:
            raise ValueError(f"{root}/manifest.jsonl holds no samples")
        self.full: dict[str, np.ndarray] = {}
        self.part: list[np.ndarray] = []
        for s in self.samples:
            if s["full"] not in self.full:
                self.full[s["full"]] = load_grey(self.root / s["full"])
            self.part.append(load_grey(self.root / s["part"]))
        classes = np.array([int(s["class"]) for s in self.samples])
        self.by_class = [np.flatnonzero(classes == k) for k in range(len(CLASS_NAMES))]
        if self.class_probs is not None:
            for k, p in enumerate(self.class_probs):
                if p > 0 and len(self.by_class[k]) == 0:
                    raise ValueError(f"class_probs gives {CLASS_NAMES[k]} weight {p}, but {root} has no {CLASS_NAMES[k]} sample")

    def __len__(self) -> int:
        return len(self.samples)

    def crop_at(self, i: int, rotate: bool):
        """A crop of sample i centred on a random known free cell; returns x, mask, gt, class."""
        part = self.part[i]
        full = self.full[self.samples[i]["full"]]
        c = self.crop
        pad = c // 2
        known = np.argwhere(part == 255)
        cy, cx = known[self.rng.integers(len(known))] if len(known) else (part.shape[0] // 2, part.shape[1] // 2)
        # Edge-replicate pad so crops near borders stay inside.
        p = np.pad(part, pad, mode="edge")
        f = np.pad(full, pad, mode="edge")
        y0, x0 = cy, cx  # in padded coordinates the crop starts at (cy, cx)
        pc = p[y0 : y0 + c, x0 : x0 + c]
        fc = f[y0 : y0 + c, x0 : x0 + c]
        if rotate:
            k = int(self.rng.integers(4))
            pc, fc = np.rot90(pc, k), np.rot90(fc, k)
        mask = (pc == 127).astype(np.float32)
        x = normalise(pc)
        gt = np.where(fc > 150, 1.0, -0.99216).astype(np.float32)
        return x, mask, gt, int(self.samples[i]["class"])

    def batch(self, n: int, rotate: bool = True):
        if self.class_probs is None:
            idx = self.rng.integers(len(self), size=n)
        else:
            cls = self.rng.choice(len(CLASS_NAMES), size=n, p=self.class_probs)
            idx = [self.by_class[k][self.rng.integers(len(self.by_class[k]))] for k in cls]
        xs, ms, gs, zs = zip(*(self.crop_at(int(i), rotate) for i in idx))
        t = lambda a: torch.from_numpy(np.ascontiguousarray(np.stack(a)))[:, None]
        z = torch.tensor([Z_VECTORS[1 + k] for k in zs], dtype=torch.float32)
        return t(xs), t(ms), t(gs), z


# ---------------------------------------------------------------- losses (spec §4.6)


def discount_weights(mask: torch.Tensor, gamma: float) -> torch.Tensor:
    """gamma^d inside the unknown region, d = distance to the nearest known cell; each image's
    weights rescaled to sum to 10000."""
    out = []
    for m in mask[:, 0].numpy():
        d = distance_transform_edt(m > 0.5)
        w = (gamma**d) * m
        out.append(w / (w.sum() + 1e-8) * 10000.0)
    return torch.from_numpy(np.stack(out).astype(np.float32))[:, None]


def dice_loss(inp: torch.Tensor, gt: torch.Tensor) -> torch.Tensor:
    a, b = (inp + 1) / 2, (gt + 1) / 2
    inter = (a * b).sum(dim=(1, 2, 3))
    dice = (2 * inter + 1e-6) / (a.sum(dim=(1, 2, 3)) + b.sum(dim=(1, 2, 3)) + 1e-6)
    return 1 - dice.mean()


BINARY_THRESHOLD = -0.3  # spec §4.4: a cell is free when the inpainted value exceeds it


def masked_dice_loss(inp: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, sharpness: float = 0.0) -> torch.Tensor:
    """1 - soft Dice of free space over the unknown cells, batch mean. `mask` is 1 on unknown cells
    and 0 elsewhere, or any non-negative per-cell weight (such as the discount weights). With
    `sharpness` k > 0 the prediction enters as sigmoid(k (v + 0.3)), a smooth version of the
    binarised layout the planner uses, instead of (v + 1) / 2."""
    a = torch.sigmoid(sharpness * (inp - BINARY_THRESHOLD)) if sharpness > 0 else (inp + 1) / 2
    b = (gt + 1) / 2
    inter = (mask * a * b).sum(dim=(1, 2, 3))
    dice = (2 * inter + 1e-6) / ((mask * a).sum(dim=(1, 2, 3)) + (mask * b).sum(dim=(1, 2, 3)) + 1e-6)
    return 1 - dice.mean()


def gradient_penalty(d: Discriminator, real: torch.Tensor, fake: torch.Tensor) -> torch.Tensor:
    alpha = torch.rand(real.shape[0], 1, 1, 1, device=real.device)
    mix = (alpha * real + (1 - alpha) * fake).requires_grad_(True)
    g = torch.autograd.grad(d(mix).sum(), mix, create_graph=True)[0]
    return ((g.flatten(1).norm(2, dim=1) - 1) ** 2).mean()


# ---------------------------------------------------------------- evaluation


@torch.no_grad()
def evaluate(g: Generator, data: InpaintData, n: int, crop: int, device) -> dict:
    """MAE, IoU and F1 of free space over the unknown cells of fixed held-out crops, for the
    model (z = the sample's one-hot class) and the trivial predictors."""
    state = data.rng.bit_generator.state
    data.rng = np.random.default_rng(12345)
    tot = {k: 0.0 for k in ["mae", "tp", "fp", "fn", "n", "t_free_tp", "t_free_fp", "t_free_fn"]}
    per_class = np.zeros((3, 3))  # class x (tp, fp, fn)
    for start in range(0, n, 32):
        x, m, gt, z = data.batch(min(32, n - start), rotate=False)
        out = g(x.to(device), m.to(device), z.to(device)).cpu()
        inp = out * m + x * (1 - m)
        sel = m > 0.5
        pf, tf = inp[sel] > BINARY_THRESHOLD, gt[sel] > 0
        tot["mae"] += (inp[sel] - gt[sel]).abs().sum().item()
        tot["n"] += sel.sum().item()
        tot["tp"] += (pf & tf).sum().item()
        tot["fp"] += (pf & ~tf).sum().item()
        tot["fn"] += (~pf & tf).sum().item()
        # "unknown = free" predicts every unknown cell free.
        tot["t_free_tp"] += tf.sum().item()
        tot["t_free_fp"] += (~tf).sum().item()
        for k in range(x.shape[0]):
            s = sel[k]
            pk, tk = inp[k][s] > BINARY_THRESHOLD, gt[k][s] > 0
            c = int(z[k].argmax())
            per_class[c] += [(pk & tk).sum().item(), (pk & ~tk).sum().item(), (~pk & tk).sum().item()]
    data.rng = np.random.default_rng()
    data.rng.bit_generator.state = state
    tp, fp, fn = tot["tp"], tot["fp"], tot["fn"]
    f1 = 2 * tp / max(2 * tp + fp + fn, 1)
    iou = tp / max(tp + fp + fn, 1)
    f1_free = 2 * tot["t_free_tp"] / max(2 * tot["t_free_tp"] + tot["t_free_fp"], 1)
    cls_f1 = {f"f1_{name}": 2 * a / max(2 * a + b + c, 1) for name, (a, b, c) in zip(CLASS_NAMES, per_class)}
    return {"mae": tot["mae"] / max(tot["n"], 1), "iou": iou, "f1": f1, "f1_all_free": f1_free, **cls_f1}


# ---------------------------------------------------------------- training loop


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def save(path: Path, **state) -> None:
    tmp = path.with_suffix(".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def train(cfg: Config) -> None:
    run = Path(cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.threads)
    device = pick_device(cfg.device)
    random.seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    data = InpaintData(cfg.data, cfg.crop, rng, cfg.class_probs)
    eval_data = InpaintData(cfg.eval_data, cfg.crop, np.random.default_rng(0)) if cfg.eval_data else None
    g = Generator(cfg.ngf).to(device)
    d = Discriminator(cfg.crop, cfg.ndf).to(device)
    opt_g = torch.optim.Adam(g.parameters(), lr=cfg.lr, betas=(cfg.beta1, cfg.beta2))
    opt_d = torch.optim.Adam(d.parameters(), lr=cfg.lr, betas=(cfg.beta1, cfg.beta2))
    it, wall = 0, 0.0
    latest = run / "latest.pt"
    source = latest if latest.exists() else (Path(cfg.init_from) if cfg.init_from else None)
    if source is not None:
        ck = torch.load(source, map_location=device, weights_only=False)
        g.load_state_dict(ck["generator"])
        d.load_state_dict(ck["discriminator"])
        opt_g.load_state_dict(ck["opt_g"])
        opt_d.load_state_dict(ck["opt_d"])
        for opt in (opt_g, opt_d):  # a stage may change the learning rate
            for group in opt.param_groups:
                group["lr"] = cfg.lr
        it, wall = ck["iteration"], ck["wall_s"]
        data.rng.bit_generator.state = ck["data_rng"]
        torch.set_rng_state(ck["torch_rng"])
        print(f"resumed {source} at iteration {it} ({wall / 3600:.2f} h so far)")
    if not latest.exists():
        (run / "config.json").write_text(json.dumps(dataclasses.asdict(cfg), indent=2))
    n_params = sum(p.numel() for p in g.parameters())
    g_ema = None
    if cfg.ema > 0:
        g_ema = Generator(cfg.ngf).to(device)
        saved = ck.get("generator_ema") if source is not None else None
        g_ema.load_state_dict(saved if saved is not None else g.state_dict())
        g_ema.eval()
    print(f"generator: {n_params} parameters; {len(data)} training samples; device {device}")
    log = open(run / "train.csv", "a", newline="")
    logw = csv.writer(log)
    if log.tell() == 0:
        logw.writerow(["iteration", "wall_s", "loss_g", "ae", "l1", "f1", "wgan_g", "loss_d", "gp", "f1u", "f1d"])
    evlog = open(run / "eval.csv", "a", newline="")
    evw = csv.writer(evlog)
    if evlog.tell() == 0:
        evw.writerow(["iteration", "wall_s", *EVAL_KEYS])

    def checkpoint():
        save(latest, generator=g.state_dict(), discriminator=d.state_dict(), opt_g=opt_g.state_dict(),
             generator_ema=g_ema.state_dict() if g_ema is not None else None,
             opt_d=opt_d.state_dict(), iteration=it, wall_s=wall, data_rng=data.rng.bit_generator.state,
             torch_rng=torch.get_rng_state(), config=dataclasses.asdict(cfg), n_params=n_params)

    try:
        from tqdm import tqdm
        bar = tqdm(total=cfg.iterations, initial=it, unit="it", dynamic_ncols=True, mininterval=10)
    except ImportError:
        bar = None
    while it < cfg.iterations:
        t0 = time.time()
        x, m, gt, z = (t.to(device) for t in data.batch(cfg.batch_size))
        w = discount_weights(m.cpu(), cfg.gamma_sd).to(device)
        adversarial = it >= cfg.warmup
        loss_d = gp = torch.zeros(())
        out = g(x, m, z)
        inp = out * m + x * (1 - m)
        if adversarial:
            gp = gradient_penalty(d, gt, inp.detach())
            loss_d = d(inp.detach()).mean() - d(gt).mean() + cfg.lambda_gp * gp
            opt_d.zero_grad(set_to_none=True)
            loss_d.backward()
            opt_d.step()
        g_step = (not adversarial) or (it % cfg.n_critic == 0)
        ae = ((out - gt) * (1 - m)).abs().mean()
        l1 = (w * inp - w * gt).abs().mean()
        f1 = dice_loss(inp, gt)
        f1u = masked_dice_loss(inp, gt, m, cfg.dice_sharpness) if cfg.w_f1u > 0 else torch.zeros(())
        f1d = masked_dice_loss(inp, gt, w, cfg.dice_sharpness) if cfg.w_f1d > 0 else torch.zeros(())
        wgan_g = -d(inp).mean() if adversarial else torch.zeros(())
        loss_g = cfg.w_ae * ae + cfg.w_l1 * l1 + cfg.w_f1 * f1 + cfg.w_f1u * f1u + cfg.w_f1d * f1d
        if adversarial:
            loss_g = loss_g + cfg.w_gan * wgan_g
        if g_step:
            opt_g.zero_grad(set_to_none=True)
            loss_g.backward()
            opt_g.step()
            if g_ema is not None:
                with torch.no_grad():
                    for pe, p in zip(g_ema.parameters(), g.parameters()):
                        pe.lerp_(p, 1.0 - cfg.ema)
        it += 1
        wall += time.time() - t0
        if it % cfg.log_every == 0:
            logw.writerow([it, f"{wall:.1f}", f"{loss_g.item():.5f}", f"{ae.item():.5f}", f"{l1.item():.5f}",
                           f"{f1.item():.5f}", f"{float(wgan_g.detach()):.5f}", f"{float(loss_d.detach()):.5f}", f"{float(gp.detach()):.5f}", f"{float(f1u.detach()):.5f}", f"{float(f1d.detach()):.5f}"])
            log.flush()
        if bar:
            bar.update(1)
            bar.set_postfix(g=f"{loss_g.item():.3f}", d=f"{float(loss_d.detach()):.3f}")
        if it % cfg.ckpt_every == 0 or it == cfg.iterations:
            checkpoint()
        if eval_data and (it % cfg.eval_every == 0 or it == cfg.iterations):
            shown = g_ema if g_ema is not None else g
            g.eval()
            r = evaluate(shown, eval_data, cfg.eval_crops, cfg.crop, device)
            g.train()
            evw.writerow([it, f"{wall:.1f}"] + [f"{r[k]:.5f}" for k in EVAL_KEYS])
            evlog.flush()
            # Generator-only snapshot at every evaluation (export.py reads it), so a model can be
            # picked by its monitoring scores after the run has moved on.
            save(run / f"gen_{it:08d}.pt", generator=shown.state_dict(), iteration=it, wall_s=wall,
                 config=dataclasses.asdict(cfg), n_params=n_params, eval=r)
            print(f"\nit {it}: eval {r}")
    if bar:
        bar.close()
    checkpoint()


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    for f in dataclasses.fields(Config):
        ap.add_argument("--" + f.name.replace("_", "-"), type=type(f.default), default=f.default)
    args = ap.parse_args(argv)
    train(Config(**{f.name: getattr(args, f.name) for f in dataclasses.fields(Config)}))


if __name__ == "__main__":
    main()
