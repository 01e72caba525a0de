"""``ar``: autoregressive over discretized continuous actions (a tiny causal transformer).

Each action dimension of each chunk step is binned into B bins and the L = k * Da bins are predicted
one after another, step-major (a[0,0], a[0,1], ..., a[1,0], ...), each conditioned on the observation
features and on every bin before it::

    input   [ go ]  [ b0 ]  [ b1 ] ... [ b(L-2) ]     go = a learned start token
          +  s       s       s    ...    s           s = projected observation features, at every token
    output   b0      b1      b2   ...   b(L-1)       cross-entropy against the data's bins

The conditionals come from a masked MLP (``arch="made"``, the default; MADE, Germain et al. 2015):
one pass gives all L of them, masks keeping token j's logits a function of the features and of tokens
0..j-1 only; sampling takes L passes. ``arch="transformer"`` is a small causal transformer instead
(the diagram above). How the two compare on Fork is in docs/results.md.

A categorical per token can hold any number of modes, and conditioning on the earlier bins keeps a
sampled chunk on one mode. Bins are uniform over the normalized range [-1, 1], or quantiles of the
training actions (``binning="quantile"``, fitted in ``fit_data`` and saved as buffers). Sampling draws
with a temperature (``deterministic``: greedy argmax) and decodes each bin to its centre.

The default temperature is 0.7, not 1: sharpening every conditional a little trims the stray tail
draws that at 1.0 now and then flip a chunk to the other side half-way through a swerve. ``sample`` and the
histograms use the same temperature; ``temperature=1`` is the unsharpened model distribution.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from ilkit.policies import fastpath
from ilkit.policies.heads.base import Head, check_option, fill_padding, masked_mean


class ARHead(Head):
    """Options: ``bins`` (256), ``binning`` (uniform|quantile), ``temperature`` (0.7), ``arch``
    (made|transformer), ``made_hidden`` (512); for the transformer ``d_model`` (128), ``layers`` (2),
    ``n_heads`` (4)."""

    name = "ar"
    has_temperature = True

    def __init__(self, feature_dim: int, action_dim: int, chunk: int, choices: int | None = None, bins: int = 256,
                 binning: str = "uniform", temperature: float = 0.7, arch: str = "made", d_model: int = 128,
                 layers: int = 2, n_heads: int = 4, made_hidden: int = 512) -> None:
        super().__init__(feature_dim, action_dim, chunk, choices)
        check_option(self.name, "bins", bins, isinstance(bins, int) and bins >= 2, "use an integer >= 2")
        check_option(self.name, "binning", binning, binning in ("uniform", "quantile"), "use uniform or quantile")
        check_option(self.name, "temperature", temperature, float(temperature) > 0, "use a number > 0")
        check_option(self.name, "arch", arch, arch in ("made", "transformer"), "use made or transformer")
        check_option(self.name, "d_model", d_model, d_model % n_heads == 0, f"must be divisible by n_heads={n_heads}")
        self.bins, self.binning, self.temperature, self.arch = bins, binning, float(temperature), arch
        self.length = chunk * action_dim
        # Interior edges (Da, B-1) and centres (Da, B); buffers, so quantile bins travel with the weights.
        edges = torch.linspace(-1, 1, bins + 1)
        self.register_buffer("edges", edges[1:-1].repeat(action_dim, 1).contiguous())
        self.register_buffer("centres", ((edges[1:] + edges[:-1]) / 2).repeat(action_dim, 1).contiguous())
        if arch == "made":
            self.made = MADE(feature_dim, self.length, bins, made_hidden)
            return
        self.cond = nn.Linear(feature_dim, d_model)
        self.start = nn.Parameter(0.02 * torch.randn(1, 1, d_model))
        self.tok = nn.Embedding(bins, d_model)
        self.pos = nn.Parameter(0.02 * torch.randn(self.length, d_model))
        layer = nn.TransformerEncoderLayer(d_model, n_heads, 4 * d_model, dropout=0.0, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.blocks = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(d_model)
        self.out = nn.Linear(d_model, bins)
        self.register_buffer("causal", nn.Transformer.generate_square_subsequent_mask(self.length), persistent=False)

    # ---- bins ---------------------------------------------------------------------------------------
    def fit_data(self, actions: torch.Tensor) -> None:
        """Quantile binning: per dim, edges at the i/B quantiles and centres at the (i + 1/2)/B quantiles."""
        if self.binning != "quantile":
            return
        a = actions.float().reshape(-1, self.action_dim).clamp(-1, 1)
        levels = torch.arange(1, 2 * self.bins, dtype=torch.float32) / (2 * self.bins)  # (2B-1,)
        q = torch.quantile(a, levels, dim=0).T  # (Da, 2B-1): centre, edge, centre, ..., centre
        self.edges.copy_(q[:, 1::2])
        self.centres.copy_(q[:, 0::2])

    def encode(self, actions: torch.Tensor) -> torch.Tensor:
        """Normalized actions (B, k, Da) -> bin indices (B, L)."""
        a = actions.clamp(-1, 1)
        idx = torch.stack([torch.bucketize(a[..., d].contiguous(), self.edges[d]) for d in range(self.action_dim)], -1)
        return idx.flatten(1)

    def decode(self, idx: torch.Tensor) -> torch.Tensor:
        """Bin indices (..., L) -> bin centres (..., k, Da)."""
        shape = idx.shape[:-1]
        idx = idx.reshape(-1, self.chunk, self.action_dim)
        out = torch.stack([self.centres[d][idx[..., d]] for d in range(self.action_dim)], -1)
        return out.view(*shape, self.chunk, self.action_dim)

    # ---- network ------------------------------------------------------------------------------------
    def forward(self, features: torch.Tensor, prev: torch.Tensor) -> torch.Tensor:
        """features (B, F), prev bins (B, j) with j < L -> logits (B, j + 1, bins) for tokens 0..j."""
        j = prev.shape[1]
        if self.arch == "made":
            full = torch.cat([prev, prev.new_zeros(prev.shape[0], self.length - j)], 1)  # later tokens are masked out
            return self.made(features, full)[:, : j + 1]
        start = self.start.expand(prev.shape[0], 1, -1)
        # The observation is added to every token, not only read through attention from a prefix token.
        x = torch.cat([start, self.tok(prev)], 1) + self.pos[: j + 1] + self.cond(features).unsqueeze(1)  # (B, j+1, d)
        x = self.blocks(x, mask=self.causal[: j + 1, : j + 1], is_causal=True)
        return self.out(self.norm(x))

    def loss(self, features, actions, is_pad):
        target = self.encode(fill_padding(actions, is_pad))  # (B, L)
        logits = self(features, target[:, :-1])  # (B, L, bins)
        ce = nn.functional.cross_entropy(logits.flatten(0, 1), target.flatten(), reduction="none")
        per_step = ce.view(-1, self.chunk, self.action_dim).mean(-1)  # (B, k)
        loss = masked_mean(per_step, is_pad)
        return loss, {"ce": loss.item()}

    def _draw(self, features: torch.Tensor, generator: torch.Generator | None, greedy: bool) -> torch.Tensor:
        """One chunk of bins per row: (B, L), token by token.

        Each token costs the same whatever its position, so a chunk costs time linear in L = k * Da:
        MADE adds the new token's column block to the first layer's pre-activation instead of re-running
        the whole input, and computes only the next token's logits; the transformer keeps each layer's
        keys and values (a KV cache) and runs only the new token. Both give the same logits as
        ``forward`` on the prefix, so the draws are those of the plain loop over ``forward``.
        """
        step = self.made.decoder(features) if self.arch == "made" else self._transformer_decoder(features)
        B, L = features.shape[0], self.length
        out = torch.empty(B, L, dtype=torch.long, device=features.device)
        if not greedy:
            # torch.multinomial(p, 1) is argmax(p / q) with q ~ Exp(1) drawn into p's shape, and one draw of
            # (L, B, bins) takes the generator's numbers in the order L draws of (B, bins) take them: the
            # same tokens as a multinomial per token, without its per-call checks.
            q = torch.empty(L, B, self.bins, device=features.device).exponential_(generator=generator)
        for j in range(L):
            logits = step(out[:, j - 1] if j else None)  # (B, bins) for token j
            if greedy:
                out[:, j] = logits.argmax(-1)
            else:
                out[:, j] = ((logits / self.temperature).softmax(-1) / q[j]).argmax(-1)
        return out

    def _transformer_decoder(self, features: torch.Tensor) -> Callable[[torch.Tensor | None], torch.Tensor]:
        """The causal transformer one token at a time with a KV cache: step(previous token (B,) or None) -> logits (B, bins)."""
        B, (L, d) = features.shape[0], self.pos.shape
        H = self.blocks.layers[0].self_attn.num_heads
        cond = self.cond(features)  # (B, d)
        cache = [(features.new_empty(B, H, L, d // H), features.new_empty(B, H, L, d // H)) for _ in self.blocks.layers]
        j = 0

        def step(prev: torch.Tensor | None) -> torch.Tensor:
            nonlocal j
            tok = self.start[:, 0].expand(B, -1) if prev is None else self.tok(prev)
            x = tok + self.pos[j] + cond  # (B, d)
            for layer, (keys, values) in zip(self.blocks.layers, cache):
                x = x + _attend_cached(layer, layer.norm1(x), keys, values, j)
                x = x + layer.linear2(layer.activation(layer.linear1(layer.norm2(x))))
            j += 1
            return self.out(self.norm(x))

        return step
    def sample(self, features, n, generator=None):
        B = features.shape[0]
        idx = self._draw(features.repeat_interleave(n, 0), generator, greedy=False)  # (B*n, L)
        return self.decode(idx.view(B, n, self.length))

    def predict(self, features, generator=None):
        return self.decode(self._draw(features, generator, greedy=self.deterministic))


class MaskedLinear(nn.Linear):
    """A linear layer whose weight is multiplied by a fixed 0/1 mask (out_features, in_features)."""

    def __init__(self, mask: torch.Tensor) -> None:
        super().__init__(mask.shape[1], mask.shape[0])
        self.register_buffer("mask", mask.float(), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.linear(x, self.weight * self.mask, self.bias)


class MADE(nn.Module):
    """Two masked hidden layers over [features, embeddings of tokens 0..L-1] -> logits (B, L, bins).

    Degrees: the features 0, token i's embedding i + 1, hidden units 0..L-1 in turn; a unit sees an
    input of degree <= its own, and token j's logits see hidden units of degree <= j, so they depend
    on the features and on tokens < j only.
    """

    def __init__(self, feature_dim: int, length: int, bins: int, hidden: int, embed: int = 32) -> None:
        super().__init__()
        self.length, self.bins = length, bins
        self.tok = nn.Embedding(bins, embed)
        d_in = torch.cat([torch.zeros(feature_dim), torch.arange(1, length + 1).repeat_interleave(embed)])
        d_hid = torch.arange(hidden) % length
        d_out = torch.arange(length).repeat_interleave(bins)
        self.l1 = MaskedLinear(d_hid[:, None] >= d_in[None, :])
        self.l2 = MaskedLinear(d_hid[:, None] >= d_hid[None, :])
        self.out = MaskedLinear(d_out[:, None] >= d_hid[None, :])
        self.act = nn.GELU()

    def forward(self, features: torch.Tensor, tokens: torch.Tensor) -> torch.Tensor:
        x = torch.cat([features, self.tok(tokens).flatten(1)], 1)
        h = self.act(self.l1(x))
        h = h + self.act(self.l2(h))
        return self.out(h).view(-1, self.length, self.bins)

    def decoder(self, features: torch.Tensor) -> Callable[[torch.Tensor | None], torch.Tensor]:
        """Token-by-token logits: step(previous token (B,) or None for the first) -> logits (B, bins) of the
        next token, equal to ``forward``'s for that token.

        Each step adds one token's embedding through its (hidden, embed) column block of the first layer
        and computes one token's (bins, hidden) output rows. Those blocks' masks are constant along a row
        (l1: units of degree >= j + 1) or a column (out: units of degree <= j), so a step masks a (hidden,)
        vector instead of the weights; the features' columns are never masked. Where
        ``ilkit.policies.fastpath.enabled`` holds (inference on the CPU) a step runs in numpy."""
        if fastpath.enabled(self, features):
            return self._decoder_numpy(features)
        F_dim, E = features.shape[1], self.tok.embedding_dim
        degree = torch.arange(self.l2.weight.shape[0], device=features.device) % self.length  # (hidden,) as in __init__
        w2 = self.l2.weight * self.l2.mask  # (hidden, hidden), masked once per chunk
        pre = F.linear(features, self.l1.weight[:, :F_dim], self.l1.bias)  # (B, hidden): the first layer before any token
        j = 0

        def step(prev: torch.Tensor | None) -> torch.Tensor:
            nonlocal pre, j
            if prev is not None:  # token j - 1 (input degree j) enters the units of degree >= j
                cols = slice(F_dim + (j - 1) * E, F_dim + j * E)
                pre = pre + F.linear(self.tok(prev), self.l1.weight[:, cols]) * (degree >= j)
            h = self.act(pre)
            h = h + self.act(F.linear(h, w2, self.l2.bias))
            rows, seen = slice(j * self.bins, (j + 1) * self.bins), degree <= j  # token j reads units of degree <= j
            j += 1
            return F.linear(h * seen, self.out.weight[rows], self.out.bias[rows])  # (B, bins)
        return step

    def _decoder_numpy(self, features: torch.Tensor) -> Callable[[torch.Tensor | None], torch.Tensor]:
        """``decoder`` in numpy, with every step's (hidden,) masks made once per chunk."""
        F_dim, E, L, K = features.shape[1], self.tok.embedding_dim, self.length, self.bins
        v = fastpath.view
        degree = np.arange(self.l2.weight.shape[0]) % L
        enters = (degree[None] >= np.arange(L)[:, None]).astype(np.float32)  # (L, hidden): units token j-1 enters
        seen = (degree[None] <= np.arange(L)[:, None]).astype(np.float32)  # (L, hidden): units token j reads
        w1, tok = v(self.l1.weight), v(self.tok.weight)
        w2, b2 = (v(self.l2.weight) * v(self.l2.mask)).T, v(self.l2.bias)
        w_out, b_out = v(self.out.weight), v(self.out.bias)
        pre = v(features) @ w1[:, :F_dim].T
        pre += v(self.l1.bias)
        j = 0

        def step(prev: torch.Tensor | None) -> torch.Tensor:
            nonlocal pre, j
            if prev is not None:
                add = tok[v(prev)] @ w1[:, F_dim + (j - 1) * E: F_dim + j * E].T  # (B, hidden)
                add *= enters[j]
                pre = pre + add
            h = fastpath.gelu(pre)
            h += fastpath.gelu(h @ w2 + b2)
            h *= seen[j]
            logits = h @ w_out[j * K:(j + 1) * K].T
            logits += b_out[j * K:(j + 1) * K]
            j += 1
            return torch.from_numpy(logits)
        return step


def _attend_cached(layer: nn.TransformerEncoderLayer, x: torch.Tensor, keys: torch.Tensor, values: torch.Tensor,
                   j: int) -> torch.Tensor:
    """Self-attention of token j, x (B, d), over tokens 0..j -> the attention block's output (B, d), as
    ``layer.self_attn`` computes it under the causal mask. Writes token j's key and value into the
    preallocated caches ``keys``/``values`` (B, H, L, d/H), which already hold tokens 0..j-1."""
    attn = layer.self_attn
    B, d = x.shape
    H = attn.num_heads
    q, k, v = F.linear(x, attn.in_proj_weight, attn.in_proj_bias).view(B, 3, H, d // H).unbind(1)  # (B, H, d/H) each
    keys[:, :, j], values[:, :, j] = k, v
    y = F.scaled_dot_product_attention(q.unsqueeze(2), keys[:, :, : j + 1], values[:, :, : j + 1])  # (B, H, 1, d/H)
    return attn.out_proj(y.reshape(B, d))
