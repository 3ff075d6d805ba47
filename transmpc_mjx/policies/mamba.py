"""MPC-Mamba (paper Sec. V-B): bidirectional selective state-space (Mamba / S6) blocks.

Each block projects tokens to an inner width (expand x d_embed) split into a signal x and a gate
z; x runs through one selective SSM per direction (own causal conv 4, input-dependent Δ, B, C,
state dim 32); the two directions are summed, gated by silu(z) and projected back, as in Vision
Mamba's bidirectional block (shared in/out projections).

The recurrence is solved by ``jax.lax.scan`` over the (at most N_max + 1) tokens, carrying the
(d_inner, d_state) state and emitting only y_t = C_t h_t, with the step rematerialised in the
backward pass. ``jax.lax.associative_scan`` (the parallel form) materialises the decay, drive and
state tensors of shape (L, d_inner, d_state) per level and sample: XLA's memory analysis of the
paper-preset learning step (batch 2048) gave 98 GB of temporaries, more than an 80 GB H100 holds;
the sequential form needs only the carried states for the backward pass.
"""
from __future__ import annotations

import math
from functools import partial

import flax.linen as nn
import jax
import jax.numpy as jnp

from transmpc_mjx.policies.bidirectional import CausalConv, bidirectional
from transmpc_mjx.policies.sequence import SequencePolicy


def _dt_bias_init(dt_min=1e-3, dt_max=0.1):
    """Bias whose softplus is log-uniform in [dt_min, dt_max] (Mamba's Δ initialisation)."""
    def init(key, shape, dtype=jnp.float32):
        dt = jnp.exp(jax.random.uniform(key, shape, dtype, math.log(dt_min), math.log(dt_max)))
        return dt + jnp.log(-jnp.expm1(-dt))  # inverse softplus
    return init


def _a_log_init(key, shape, dtype=jnp.float32):
    """S4D-real: A = -(1, 2, .., d_state) for every channel."""
    del key
    return jnp.log(jnp.broadcast_to(jnp.arange(1, shape[1] + 1, dtype=dtype), shape))


class SelectiveSSM(nn.Module):
    """One causal direction of S6 over rows: h_t = exp(Δ_t A) h_{t-1} + Δ_t B_t x_t, y_t = C_t h_t + D x_t."""

    d_state: int
    d_conv: int
    dt_rank: int

    @nn.compact
    def __call__(self, x):
        d_inner = x.shape[-1]
        x = nn.silu(CausalConv(self.d_conv)(x))
        dt, b, c = jnp.split(nn.Dense(self.dt_rank + 2 * self.d_state, use_bias=False, name="x_proj")(x),
                             [self.dt_rank, self.dt_rank + self.d_state], axis=-1)
        dt = nn.softplus(nn.Dense(d_inner, bias_init=_dt_bias_init(), name="dt_proj")(dt))  # (L, d_inner)
        a = -jnp.exp(self.param("A_log", _a_log_init, (d_inner, self.d_state)))

        @jax.checkpoint
        def step(h, inputs):
            dt_t, x_t, b_t, c_t = inputs
            h = jnp.exp(dt_t[:, None] * a) * h + (dt_t * x_t)[:, None] * b_t[None, :]
            return h, h @ c_t

        _, y = jax.lax.scan(step, jnp.zeros((d_inner, self.d_state), x.dtype), (dt, x, b, c))
        return y + self.param("D", nn.initializers.ones, (d_inner,)) * x


class BiMamba(nn.Module):
    d_state: int
    d_conv: int
    expand: int

    @nn.compact
    def __call__(self, tokens, length):
        d_model = tokens.shape[-1]
        d_inner, dt_rank = self.expand * d_model, math.ceil(d_model / 16)
        x, z = jnp.split(nn.Dense(2 * d_inner, use_bias=False, name="in_proj")(tokens), 2, axis=-1)
        y = bidirectional(SelectiveSSM(self.d_state, self.d_conv, dt_rank, name="forward"),
                          SelectiveSSM(self.d_state, self.d_conv, dt_rank, name="backward"), x, length)
        return nn.Dense(d_model, use_bias=False, name="out_proj")(y * nn.silu(z))


def build(plant, n_max, d_embed=256, d_ff=256, mamba_layers=2, d_state=32, d_conv=4, expand=2,
          **_other_architectures):
    """Sizes: ``d_embed``, ``d_ff`` (decoder width), ``mamba_layers``, ``d_state``, ``d_conv``,
    ``expand``; keys of other architectures (n_heads, n_layers, ...) are ignored."""
    del n_max  # no parameter depends on it
    return SequencePolicy(n_u=plant.n_u, u_low=plant.u_low, u_high=plant.u_high, d_embed=d_embed, d_ff=d_ff,
                          n_layers=mamba_layers, mixer=partial(BiMamba, d_state, d_conv, expand))
