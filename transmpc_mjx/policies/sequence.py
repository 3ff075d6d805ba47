"""The body shared by the recurrent baselines (biGRU, Mamba, TTT).

Tokens are laid out as in TransMPC: ``[E_x(x_t), E_r(r_{t+1}) .. E_r(r_{t+N_max})]``, so the
state token comes first and a forward scan carries it into every action. A horizon-N call has
N+1 real tokens; padding reference rows are zeroed before embedding (NaN there cannot leak) and
padding tokens after every block. Each block is a pre-LayerNorm residual bidirectional mixer
(optionally followed by a feed-forward sub-block); a row-wise decoder maps tokens 1..N_max to
actions inside the input box. No positional embedding is needed (scans are order-aware), so no
parameter depends on N_max.
"""
from __future__ import annotations

from typing import Callable, Sequence

import flax.linen as nn
import jax.numpy as jnp

from transmpc_mjx.policies.transmpc import squash_to_box


class FeedForward(nn.Module):
    """Row-wise two-layer GELU network d -> d_hidden -> d_out."""

    d_hidden: int
    d_out: int

    @nn.compact
    def __call__(self, x):
        return nn.Dense(self.d_out)(nn.gelu(nn.Dense(self.d_hidden)(x)))


class SequencePolicy(nn.Module):
    """Embed, ``n_layers`` residual bidirectional blocks, decode; the architecture is its ``mixer``.

    ``mixer(name=...)`` builds a module (e.g. ``functools.partial(BiMamba, 32, 4, 2)``) called as
    ``mixer(tokens (L, d), length) -> (L, d)`` whose outputs at rows < length depend on rows
    < length only (see :mod:`.bidirectional`).
    """

    n_u: int
    u_low: Sequence[float]
    u_high: Sequence[float]
    mixer: Callable[..., nn.Module]
    d_embed: int = 256
    d_ff: int = 256
    n_layers: int = 1
    feed_forward: bool = False

    @nn.compact
    def __call__(self, state_features, reference_features, horizon):
        n_max = reference_features.shape[0]
        length = horizon + 1
        reference_features = jnp.where((jnp.arange(n_max) < horizon)[:, None], reference_features, 0.0)
        tokens = jnp.concatenate([nn.Dense(self.d_embed, name="embed_state")(state_features)[None],
                                  nn.Dense(self.d_embed, name="embed_reference")(reference_features)], axis=0)
        real = (jnp.arange(n_max + 1) < length)[:, None]
        tokens = jnp.where(real, tokens, 0.0)
        for i in range(self.n_layers):
            tokens = tokens + self.mixer(name=f"mixer{i}")(nn.LayerNorm()(tokens), length)
            if self.feed_forward:
                tokens = tokens + FeedForward(self.d_ff, self.d_embed, name=f"feed_forward{i}")(nn.LayerNorm()(tokens))
            tokens = jnp.where(real, tokens, 0.0)
        z = FeedForward(self.d_ff, self.n_u, name="decode")(nn.LayerNorm()(tokens[1:]))
        return squash_to_box(z, self.u_low, self.u_high)
