"""The graph-attention policy and Q networks of spec §7.1-§7.2 (sizes configurable).

Inputs (batch B, N nodes, F features; the server's §6.3 tensors):

* ``node_inputs`` (B, N, F) float32
* ``node_padding_mask`` (B, 1, N) bool/int, 1 = padding
* ``edge_mask`` (B, N, N) bool/int, 1 = no edge (self is an edge)
* ``current_index`` (B, 1, 1) int64
* ``current_edge`` (B, K, 1) int64, K = 25 slots
* ``edge_padding_mask`` (B, 1, K) bool/int, 1 = invalid slot

Attention over the graph is computed two ways that give the same numbers: ``dense`` (masked
attention over all N keys, what ONNX export uses) and ``gathered`` (each node attends only to the
rows of its neighbour list, built from the edge mask). ``tests/test_policy.py`` checks they agree;
``bench_attention`` measures both.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import torch
from torch import nn

MASK_FILL = -6.0e4  # spec §7.1: masked scores are replaced by -6e4 before the softmax
K_SLOTS = 25
POOL_SCALE = 100.0  # nodes: keeps a sum-pooled embedding of a few hundred nodes near unit scale
POOLS = ("none", "sum")


@dataclass
class NetConfig:
    feature_dim: int = 6
    embed: int = 128
    heads: int = 8
    layers: int = 6
    ff_mult: int = 4
    # Q networks only (not in the paper): "sum" adds the sum over real nodes of the encoder's
    # output, divided by POOL_SCALE, to the Q head's input; "none" is spec §7.2.
    pool: str = "none"

    def to_dict(self) -> dict:
        return asdict(self)


def _uniform_(p: torch.Tensor) -> None:
    b = 1.0 / math.sqrt(p.shape[-1])
    nn.init.uniform_(p, -b, b)


class MultiHeadAttention(nn.Module):
    """Per-head Q/K/V projections and an output projection, all without bias (spec §7.1)."""

    def __init__(self, embed: int, heads: int):
        super().__init__()
        self.heads = heads
        self.dk = embed // heads
        self.w_query = nn.Parameter(torch.empty(heads, embed, self.dk))
        self.w_key = nn.Parameter(torch.empty(heads, embed, self.dk))
        self.w_value = nn.Parameter(torch.empty(heads, embed, self.dk))
        self.w_out = nn.Parameter(torch.empty(heads, self.dk, embed))
        for p in self.parameters():
            _uniform_(p)

    def forward(self, q: torch.Tensor, kv: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        """Dense: q (B, Nq, E), kv (B, Nk, E), mask (B, Nq, Nk) bool, True = masked."""
        Q = torch.einsum("bne,hed->bhnd", q, self.w_query)
        K = torch.einsum("bne,hed->bhnd", kv, self.w_key)
        V = torch.einsum("bne,hed->bhnd", kv, self.w_value)
        s = torch.matmul(Q, K.transpose(-1, -2)) / math.sqrt(self.dk)
        if mask is not None:
            s = s.masked_fill(mask.unsqueeze(1), MASK_FILL)
        a = torch.softmax(s, dim=-1)
        h = torch.matmul(a, V)  # (B, H, Nq, dk)
        return torch.einsum("bhnd,hde->bne", h, self.w_out)

    def forward_gathered(self, x: torch.Tensor, nbr: torch.Tensor, nbr_mask: torch.Tensor) -> torch.Tensor:
        """Sparse: each node attends to its neighbour rows. x (B, N, E); nbr (B, N, D) indices;
        nbr_mask (B, N, D) bool, True = not a neighbour (padding of the list)."""
        B, N, D = nbr.shape
        Q = torch.einsum("bne,hed->bhnd", x, self.w_query)
        K = torch.einsum("bne,hed->bhnd", x, self.w_key)
        V = torch.einsum("bne,hed->bhnd", x, self.w_value)
        idx = nbr.reshape(B, 1, N * D, 1).expand(B, self.heads, N * D, self.dk)
        Kg = torch.gather(K, 2, idx).reshape(B, self.heads, N, D, self.dk)
        Vg = torch.gather(V, 2, idx).reshape(B, self.heads, N, D, self.dk)
        s = torch.einsum("bhnd,bhnkd->bhnk", Q, Kg) / math.sqrt(self.dk)
        s = s.masked_fill(nbr_mask.unsqueeze(1), MASK_FILL)
        a = torch.softmax(s, dim=-1)
        h = torch.einsum("bhnk,bhnkd->bhnd", a, Vg)
        return torch.einsum("bhnd,hde->bne", h, self.w_out)


class Normalization(nn.Module):
    def __init__(self, embed: int):
        super().__init__()
        self.normalizer = nn.LayerNorm(embed)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.normalizer(x)


class Layer(nn.Module):
    """Pre-LN transformer layer: h = x + MHA(LN1(x)); out = h + FF(LN2(h))."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        e = cfg.embed
        self.multiHeadAttention = MultiHeadAttention(e, cfg.heads)
        self.normalization1 = Normalization(e)
        self.feedForward = nn.Sequential(nn.Linear(e, cfg.ff_mult * e), nn.ReLU(), nn.Linear(cfg.ff_mult * e, e))
        self.normalization2 = Normalization(e)

    def forward(self, q: torch.Tensor, kv: torch.Tensor | None, mask: torch.Tensor | None) -> torch.Tensor:
        nq = self.normalization1(q)
        nkv = nq if kv is None else self.normalization1(kv)  # the same LN1 for query and memory
        h = q + self.multiHeadAttention(nq, nkv, mask)
        return h + self.feedForward(self.normalization2(h))

    def forward_gathered(self, x: torch.Tensor, nbr: torch.Tensor, nbr_mask: torch.Tensor) -> torch.Tensor:
        h = x + self.multiHeadAttention.forward_gathered(self.normalization1(x), nbr, nbr_mask)
        return h + self.feedForward(self.normalization2(h))


class Stack(nn.Module):
    def __init__(self, cfg: NetConfig, n: int):
        super().__init__()
        self.layers = nn.ModuleList([Layer(cfg) for _ in range(n)])


def neighbour_lists(edge_mask: torch.Tensor, node_padding_mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, N, D) neighbour indices and their (B, N, D) padding mask from a dense edge mask; D =
    the largest degree in the batch (self included). Rows of padding nodes attend to themselves."""
    B, N, _ = edge_mask.shape
    adj = ~edge_mask.bool()
    pad = node_padding_mask.bool().reshape(B, N)
    eye = torch.eye(N, dtype=torch.bool, device=adj.device).unsqueeze(0)
    adj = adj | (pad.unsqueeze(2) & eye)
    deg = adj.sum(-1)
    D = int(deg.max().item()) if N else 1
    # Sort each row's neighbour flags so that the neighbours come first (stable: by index).
    order = torch.argsort((~adj).to(torch.int8), dim=-1, stable=True)[..., :D]
    valid = torch.arange(D, device=adj.device).view(1, 1, D) < deg.unsqueeze(-1)
    return order, ~valid


class GraphNet(nn.Module):
    """Embedding + encoder + decoder shared by the policy and the Q networks."""

    def __init__(self, cfg: NetConfig):
        super().__init__()
        self.cfg = cfg
        e = cfg.embed
        self.initial_embedding = nn.Linear(cfg.feature_dim, e)
        self.encoder = Stack(cfg, cfg.layers)
        self.decoder = Stack(cfg, 1)

    def encode(self, node_inputs, node_padding_mask, edge_mask, attention: str = "dense",
               nbr: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        """``nbr``: precomputed neighbour lists and their padding mask (gathered attention only)."""
        x = self.initial_embedding(node_inputs)
        if attention == "dense":
            # A score is masked where edge_mask + key padding > 0 (spec §7.1).
            mask = edge_mask.bool() | node_padding_mask.bool()
            for layer in self.encoder.layers:
                x = layer(x, None, mask)
        elif attention == "gathered":
            idx, idx_mask = nbr if nbr is not None else neighbour_lists(edge_mask, node_padding_mask)
            for layer in self.encoder.layers:
                x = layer.forward_gathered(x, idx, idx_mask)
        else:
            raise ValueError(f"attention must be dense or gathered, got {attention!r}")
        return x

    def decode(self, enc, node_padding_mask, current_index):
        """Decoder over the whole graph (only the padding mask), queried by the current node;
        returns (decoder output (B, 1, E), current node encoding (B, 1, E))."""
        B, N, E = enc.shape
        cur = torch.gather(enc, 1, current_index.reshape(B, 1, 1).expand(B, 1, E))
        dec = self.decoder.layers[0](cur, enc, node_padding_mask.bool().reshape(B, 1, N))
        return dec, cur

    @staticmethod
    def gather_slots(enc, current_edge):
        B, N, E = enc.shape
        K = current_edge.shape[1]
        return torch.gather(enc, 1, current_edge.reshape(B, K, 1).expand(B, K, E))


class PolicyNet(GraphNet):
    """Spec §7.1: log-probabilities over the 25 neighbour slots."""

    def __init__(self, cfg: NetConfig, mask_self_slot: bool = False):
        super().__init__(cfg)
        e = cfg.embed
        self.current_embedding = nn.Linear(2 * e, e)
        self.pointer = Pointer(e)
        self.mask_self_slot = mask_self_slot

    def forward(self, node_inputs, node_padding_mask, edge_mask, current_index, current_edge,
                edge_padding_mask, attention: str = "dense", nbr=None):
        enc = self.encode(node_inputs, node_padding_mask, edge_mask, attention, nbr)
        dec, cur = self.decode(enc, node_padding_mask, current_index)
        state = self.current_embedding(torch.cat([dec, cur], dim=-1))  # (B, 1, E)
        nbr = self.gather_slots(enc, current_edge)  # (B, K, E)
        return self.pointer(state, nbr, edge_padding_mask.bool())


class Pointer(nn.Module):
    """U = 10 tanh(Q K^T / sqrt(E)); masked slots -6e4; log-softmax over the slots."""

    def __init__(self, embed: int):
        super().__init__()
        self.w_query = nn.Parameter(torch.empty(embed, embed))
        self.w_key = nn.Parameter(torch.empty(embed, embed))
        for p in self.parameters():
            _uniform_(p)
        self.embed = embed

    def forward(self, state, nbr, mask):
        q = state @ self.w_query  # (B, 1, E)
        k = nbr @ self.w_key  # (B, K, E)
        u = 10.0 * torch.tanh(torch.matmul(q, k.transpose(-1, -2)) / math.sqrt(self.embed))  # (B, 1, K)
        u = u.masked_fill(mask, MASK_FILL)
        return torch.log_softmax(u, dim=-1).squeeze(1)  # (B, K)


class QNet(GraphNet):
    """Spec §7.2: Q per slot from concat(decoder out, current node, neighbour) -> Linear(3E -> 1).

    With ``cfg.pool == "sum"`` (not in the paper) the head also reads the sum of the encoder's
    output over the real nodes / ``POOL_SCALE``: Linear(4E -> 1). The decoder's softmax attention
    is a weighted mean over nodes, so it cannot count how much of the map is left to explore; a
    sum can (the value of exploration grows with that amount)."""

    def __init__(self, cfg: NetConfig):
        super().__init__(cfg)
        if cfg.pool not in POOLS:
            raise ValueError(f"pool must be one of {POOLS}, got {cfg.pool!r}")
        parts = 4 if cfg.pool == "sum" else 3
        self.q_values_layer = nn.Linear(parts * cfg.embed, 1)

    def forward(self, node_inputs, node_padding_mask, edge_mask, current_index, current_edge,
                edge_padding_mask, attention: str = "dense", nbr=None):
        enc = self.encode(node_inputs, node_padding_mask, edge_mask, attention, nbr)
        dec, cur = self.decode(enc, node_padding_mask, current_index)
        nbr = self.gather_slots(enc, current_edge)
        B, K = nbr.shape[0], nbr.shape[1]
        parts = [dec.expand(-1, K, -1), cur.expand(-1, K, -1), nbr]
        if self.cfg.pool == "sum":
            real = (~node_padding_mask.bool()).reshape(B, -1, 1).to(enc.dtype)
            pooled = (enc * real).sum(1, keepdim=True) / POOL_SCALE  # (B, 1, E)
            parts.append(pooled.expand(-1, K, -1))
        return self.q_values_layer(torch.cat(parts, dim=-1)).squeeze(-1)  # (B, K)


def random_batch(B: int, N: int, F: int = 6, seed: int = 0) -> tuple[torch.Tensor, ...]:
    """A random lattice-like batch: nodes on a grid, edges within the 5x5 stencil."""
    g = torch.Generator().manual_seed(seed)
    side = max(1, math.ceil(math.sqrt(N)))
    ij = torch.stack(torch.meshgrid(torch.arange(side), torch.arange(side), indexing="ij"), -1).reshape(-1, 2)[:N]
    near = (ij.unsqueeze(0) - ij.unsqueeze(1)).abs().amax(-1) <= 2
    keep = torch.rand(B, N, N, generator=g) < 0.7
    keep = keep & keep.transpose(1, 2)
    edge = near.unsqueeze(0) & (keep | torch.eye(N, dtype=torch.bool))
    n_real = torch.randint(N // 2, N + 1, (B,), generator=g)
    pad = torch.arange(N).unsqueeze(0) >= n_real.unsqueeze(1)
    edge = edge & ~pad.unsqueeze(1) & ~pad.unsqueeze(2)
    x = torch.randn(B, N, F, generator=g) * (~pad).unsqueeze(-1)
    cur = torch.zeros(B, dtype=torch.long)
    slots = torch.zeros(B, K_SLOTS, dtype=torch.long)
    slot_pad = torch.ones(B, K_SLOTS, dtype=torch.bool)
    for b in range(B):
        nb = torch.nonzero(edge[b, 0]).flatten()[:K_SLOTS]
        slots[b, : len(nb)] = nb
        slot_pad[b, : len(nb)] = nb == 0
    return (x, pad.reshape(B, 1, N), ~edge, cur.reshape(B, 1, 1), slots.reshape(B, K_SLOTS, 1),
            slot_pad.reshape(B, 1, K_SLOTS))


def bench_attention(cfg: NetConfig, sizes=(100, 300, 650), batch: int = 8, reps: int = 3) -> list[dict]:
    """Forward + backward time (ms) of the policy with dense and gathered attention."""
    torch.manual_seed(0)
    net = PolicyNet(cfg)
    rows = []
    for n in sizes:
        b = random_batch(batch, n, cfg.feature_dim)
        row = {"nodes": n, "batch": batch}
        for mode in ("dense", "gathered"):
            times = []
            for _ in range(reps):
                t = time.perf_counter()
                out = net(*b, attention=mode)
                out.sum().backward()
                times.append((time.perf_counter() - t) * 1e3)
            row[mode + "_ms"] = round(min(times), 1)
        rows.append(row)
    return rows


if __name__ == "__main__":
    import json
    import sys

    cfg = NetConfig(**json.loads(sys.argv[1])) if len(sys.argv) > 1 else NetConfig()
    for r in bench_attention(cfg):
        print(json.dumps(r))
