"""TransMPC (paper Sec. III-A): an encoder-only Transformer from (x_t, r_{t+1..t+N}) to u_{t..t+N-1}.

Tokens: E_x(state) and E_r(r_i) plus learned positional embeddings; pre-LayerNorm bidirectional
encoder blocks; a row-wise decoder D_u bounded to the input box with tanh. Inputs are padded to
N_max and the padding is masked out of attention and zeroed before embedding, so the actions for
horizon N do not depend on what the padding holds.
"""
from __future__ import annotations

from typing import Any, Sequence

import flax.linen as nn
import jax.numpy as jnp


def squash_to_box(z, u_low: Sequence[float], u_high: Sequence[float]):
    """Map unbounded decoder outputs into the box [u_low, u_high] with tanh."""
    low, high = jnp.asarray(u_low), jnp.asarray(u_high)
    return 0.5 * (high + low) + 0.5 * (high - low) * jnp.tanh(z)


class EncoderBlock(nn.Module):
    d_embed: int
    n_heads: int
    d_ff: int
    dtype: Any = jnp.float32  # matmul precision; parameters, LayerNorm and the residual stay float32

    @nn.compact
    def __call__(self, tokens, mask):
        h = nn.LayerNorm()(tokens)
        tokens = tokens + nn.MultiHeadDotProductAttention(num_heads=self.n_heads, qkv_features=self.d_embed,
                                                          dtype=self.dtype, force_fp32_for_softmax=True)(
            h, h, mask=mask).astype(tokens.dtype)
        h = nn.LayerNorm()(tokens)
        h = nn.Dense(self.d_embed, dtype=self.dtype)(nn.gelu(nn.Dense(self.d_ff, dtype=self.dtype)(h)))
        return tokens + h.astype(tokens.dtype)


class TransMPC(nn.Module):
    """Encoder-only Transformer policy; ``__call__(state_features, reference_features, horizon)``."""

    n_u: int
    n_max: int
    u_low: Sequence[float]
    u_high: Sequence[float]
    d_embed: int = 256
    n_heads: int = 4
    d_ff: int = 256
    n_layers: int = 3
    dtype: Any = jnp.float32  # compute dtype of the encoder's matmuls (bfloat16: mixed precision)

    @nn.compact
    def __call__(self, state_features, reference_features, horizon):
        valid = jnp.arange(self.n_max) < horizon
        reference_features = jnp.where(valid[:, None], reference_features, 0.0)
        tokens = jnp.concatenate([nn.Dense(self.d_embed, name="embed_state")(state_features)[None],
                                  nn.Dense(self.d_embed, name="embed_reference")(reference_features)], axis=0)
        tokens = tokens + self.param("position", nn.initializers.normal(0.02), (self.n_max + 1, self.d_embed))
        key_valid = jnp.concatenate([jnp.ones(1, bool), valid])
        mask = jnp.broadcast_to(key_valid[None, None, :], (1, self.n_max + 1, self.n_max + 1))
        for i in range(self.n_layers):
            tokens = EncoderBlock(self.d_embed, self.n_heads, self.d_ff, self.dtype, name=f"block{i}")(tokens, mask)
        z = nn.LayerNorm()(tokens[1:])
        z = nn.Dense(self.n_u, name="decode_out")(nn.gelu(nn.Dense(self.d_ff, name="decode_hidden")(z)))
        return squash_to_box(z, self.u_low, self.u_high)
