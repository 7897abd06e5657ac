"""The policy networks: dense and gathered attention agree; masks and shapes behave."""

import torch

from cogniplan_training.policy_net import NetConfig, PolicyNet, QNet, random_batch


def small() -> NetConfig:
    return NetConfig(feature_dim=6, embed=32, heads=4, layers=2)


def test_dense_and_gathered_attention_agree() -> None:
    torch.manual_seed(0)
    for net in (PolicyNet(small()), QNet(small())):
        net.eval()
        b = random_batch(3, 40, 6, seed=1)
        with torch.no_grad():
            d = net(*b, attention="dense")
            g = net(*b, attention="gathered")
        valid = ~b[5].reshape(3, 25)
        assert torch.allclose(d[valid], g[valid], atol=1e-5), (d - g).abs().max()


def test_policy_is_a_distribution_over_valid_slots() -> None:
    torch.manual_seed(0)
    net = PolicyNet(small())
    b = random_batch(4, 30, 6, seed=2)
    logp = net(*b)
    assert logp.shape == (4, 25)
    p = logp.exp()
    assert torch.allclose(p.sum(-1), torch.ones(4), atol=1e-5)
    invalid = b[5].reshape(4, 25)
    assert (p[invalid] < 1e-6).all()


def test_padding_does_not_change_the_output() -> None:
    torch.manual_seed(0)
    net = PolicyNet(small())
    net.eval()
    x, pad, edge, cur, slots, slot_pad = random_batch(1, 30, 6, seed=3)
    n = int((~pad).sum())
    with torch.no_grad():
        full = net(x, pad, edge, cur, slots, slot_pad)
        cut = net(x[:, :n], pad[:, :, :n], edge[:, :n, :n], cur, slots, slot_pad)
    assert torch.allclose(full, cut, atol=1e-5)


def test_an_ensemble_is_the_mean_of_its_members_probabilities() -> None:
    from cogniplan_training.export_policy import Ensemble, Exported

    torch.manual_seed(0)
    a, b = PolicyNet(small()).eval(), PolicyNet(small()).eval()
    x, pad, edge, cur, slots, slot_pad = random_batch(1, 30, 6, seed=4)
    inputs = (x, pad.to(torch.uint8), edge.to(torch.uint8), cur, slots, slot_pad.to(torch.uint8))
    with torch.no_grad():
        pa, pb = Exported(a)(*inputs).exp(), Exported(b)(*inputs).exp()
        both = Ensemble([a, b])(*inputs)
        twice = Ensemble([a, a])(*inputs)
    valid = ~slot_pad.reshape(1, 25)
    assert torch.allclose(both.exp()[valid], ((pa + pb) / 2)[valid], atol=1e-6)
    assert torch.allclose(both.exp().sum(-1), torch.ones(1), atol=1e-5)
    assert torch.isfinite(both).all()  # masked slots stay finite (no log(0))
    assert torch.allclose(twice[valid], Exported(a)(*inputs)[valid], atol=1e-6)
