"""Behaviour of the inpainting training code (run: pytest training/tests; needs torch)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from PIL import Image  # noqa: E402

from cogniplan_training import inpaint  # noqa: E402


def test_generator_shapes_range_and_size():
    g = inpaint.Generator(16)
    x = torch.randn(2, 1, 64, 96)
    m = (torch.rand(2, 1, 64, 96) > 0.5).float()
    z = torch.tensor([inpaint.Z_VECTORS[1], inpaint.Z_VECTORS[3]])
    y = g(x, m, z)
    assert y.shape == (2, 1, 64, 96)
    assert float(y.min()) >= -1.0 and float(y.max()) <= 1.0
    # The architecture of spec §4.1 at ngf = 16.
    assert sum(p.numel() for p in g.parameters()) == 363393


def test_discriminator_and_gradient_penalty():
    d = inpaint.Discriminator(64, 16)
    real, fake = torch.randn(3, 1, 64, 64), torch.randn(3, 1, 64, 64)
    assert d(real).shape == (3, 1)
    gp = inpaint.gradient_penalty(d, real, fake)
    assert gp.ndim == 0 and float(gp) >= 0


def test_losses():
    gt = torch.ones(1, 1, 8, 8)
    assert float(inpaint.dice_loss(gt, gt)) < 1e-6
    assert float(inpaint.dice_loss(-gt, gt)) > 0.99
    m = torch.zeros(1, 1, 8, 8)
    m[..., 4:, :] = 1
    w = inpaint.discount_weights(m, 0.95)
    assert abs(float(w.sum()) - 10000.0) < 1e-2
    assert float(w[..., :4, :].sum()) == 0.0
    # Cells farther from the known region weigh less.
    assert float(w[0, 0, 4, 0]) > float(w[0, 0, 7, 0])
    # The masked Dice takes those weights as per-cell weights: a perfect prediction scores 0,
    # the inverse 1, and any prediction stays in [0, 1] (weights that are not 0/1 must not square).
    gt8 = torch.where(torch.rand(2, 1, 8, 8, generator=torch.Generator().manual_seed(1)) > 0.5, 1.0, -1.0)
    w2 = torch.cat([w, w])
    assert float(inpaint.masked_dice_loss(gt8, gt8, w2)) < 1e-6
    assert float(inpaint.masked_dice_loss(-gt8, gt8, w2)) > 0.99
    for v in [-1.0, -0.2, 0.5, 1.0]:
        loss = float(inpaint.masked_dice_loss(torch.full_like(gt8, v), gt8, w2))
        assert 0.0 <= loss <= 1.0, (v, loss)
    # Sharpened, values just above the threshold count as free and just below as occupied.
    near_free = torch.where(gt8 > 0, -0.2, -0.4)
    assert float(inpaint.masked_dice_loss(near_free, gt8, w2, 20.0)) < 0.15
    assert float(inpaint.masked_dice_loss(near_free, gt8, w2)) > 0.3


def _tiny_dataset(root: Path) -> None:
    (root / "full").mkdir(parents=True)
    (root / "part").mkdir()
    full = np.full((40, 40), 255, np.uint8)
    full[:, 20] = 1
    part = full.copy()
    part[:, 25:] = 127
    Image.fromarray(full).save(root / "full/m.png")
    Image.fromarray(part).save(root / "part/m_e0_0.png")
    line = {"part": "part/m_e0_0.png", "full": "full/m.png", "class": 1}
    (root / "manifest.jsonl").write_text(json.dumps(line) + "\n")


def test_training_resumes_where_it_stopped(tmp_path):
    _tiny_dataset(tmp_path / "data")
    run = tmp_path / "run"
    args = ["--data", str(tmp_path / "data"), "--run-dir", str(run), "--crop", "32", "--batch-size", "2",
            "--warmup", "2", "--ckpt-every", "2", "--log-every", "1", "--threads", "1"]
    inpaint.main(args + ["--iterations", "4"])
    ck = torch.load(run / "latest.pt", weights_only=False)
    assert ck["iteration"] == 4
    inpaint.main(args + ["--iterations", "6"])
    ck2 = torch.load(run / "latest.pt", weights_only=False)
    assert ck2["iteration"] == 6
    rows = (run / "train.csv").read_text().splitlines()
    assert rows[0].startswith("iteration") and len(rows) == 7
    x, m, gt, z = inpaint.InpaintData(str(tmp_path / "data"), 32, np.random.default_rng(0)).batch(2)
    assert x.shape == (2, 1, 32, 32) and z.shape == (2, 3)
    assert set(np.unique(m.numpy())) <= {0.0, 1.0}


def test_class_probs_sample_classes_in_proportion(tmp_path):
    root = tmp_path / "data"
    _tiny_dataset(root)
    # Add a room sample and an outdoor sample next to the tunnel one.
    lines = [json.loads((root / "manifest.jsonl").read_text())]
    for k, name in [(0, "r"), (2, "o")]:
        Image.open(root / "part/m_e0_0.png").save(root / f"part/{name}_e0_0.png")
        lines.append({"part": f"part/{name}_e0_0.png", "full": "full/m.png", "class": k})
    (root / "manifest.jsonl").write_text("".join(json.dumps(l) + "\n" for l in lines))
    data = inpaint.InpaintData(str(root), 32, np.random.default_rng(0), "0.25,0.5,0.25")
    z = np.concatenate([data.batch(64)[3].numpy() for _ in range(16)])
    share = np.bincount(z.argmax(1), minlength=3) / len(z)
    assert abs(share[1] - 0.5) < 0.05 and abs(share[0] - 0.25) < 0.05, share
    # Uniform over samples without the option; bad specs are clear errors.
    assert inpaint.parse_class_probs("") is None
    for bad in ["1,2", "a,b,c", "-1,1,1", "0,0,0"]:
        with pytest.raises(ValueError, match="class_probs"):
            inpaint.parse_class_probs(bad)
    with pytest.raises(ValueError, match="has no room sample"):
        _tiny_dataset(tmp_path / "only_tunnel")
        inpaint.InpaintData(str(tmp_path / "only_tunnel"), 32, np.random.default_rng(0), "1,1,1")


def test_ema_generator_is_saved_and_snapshotted(tmp_path):
    _tiny_dataset(tmp_path / "data")
    run = tmp_path / "run"
    args = ["--data", str(tmp_path / "data"), "--eval-data", str(tmp_path / "data"), "--run-dir", str(run),
            "--crop", "32", "--batch-size", "2", "--warmup", "2", "--ckpt-every", "2", "--eval-every", "4",
            "--eval-crops", "2", "--threads", "1", "--ema", "0.5", "--lr", "1e-3"]
    inpaint.main(args + ["--iterations", "4"])
    ck = torch.load(run / "latest.pt", weights_only=False)
    snap = torch.load(run / "gen_00000004.pt", weights_only=False)
    key = next(iter(ck["generator"]))
    # The average lags the trained weights; the snapshot holds the average.
    assert not torch.equal(ck["generator_ema"][key], ck["generator"][key])
    assert torch.equal(snap["generator"][key], ck["generator_ema"][key])
    assert ck["opt_g"]["param_groups"][0]["lr"] == 1e-3
