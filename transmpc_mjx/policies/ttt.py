"""MPC-TTT (paper Sec. V-B): bidirectional test-time-training layers (TTT-Linear, Sun et al. 2024).

The hidden state of a TTT layer is itself a model: per head, f(u; W, b) = u + LN(u W + b). At
token t it takes one gradient step on the self-supervised reconstruction loss
½‖f(k_t) - v_t‖² (k, v: learned training and label views of the token, k after a causal conv 4),
with step size inner_lr · sigmoid(θ_lr x_t) (inner_lr 1e-3, the paper's "core test-time learning
rate aligned with the baseline learning rate"), then answers the test view: z_t = f(q_t; W_t).
The update is an online ``lax.scan`` over tokens with ``jax.grad`` inside, its step
rematerialised (``benchmarks/policy_memory.py``: the paper-batch gradient needs 15.7 GB instead of
39.7 GB, with the same actions and gradients equal to float32 rounding); each direction has its
own views and initial model (W_0, b_0); the summed directions are gated and projected as in the
TTT paper's Mamba-style backbone.
"""
from __future__ import annotations

from functools import partial

import flax.linen as nn
import jax
import jax.numpy as jnp

from transmpc_mjx.policies.bidirectional import CausalConv, bidirectional
from transmpc_mjx.policies.sequence import SequencePolicy


def _layer_norm(y, scale, bias, eps=1e-6):
    mean = y.mean(-1, keepdims=True)
    return (y - mean) * jax.lax.rsqrt(((y - mean) ** 2).mean(-1, keepdims=True) + eps) * scale + bias


class TTTLinear(nn.Module):
    """One causal direction of TTT-Linear over rows (``n_heads`` inner linear models)."""

    n_heads: int
    d_conv: int
    inner_lr: float

    @nn.compact
    def __call__(self, x):
        length, d = x.shape
        d_head = d // self.n_heads
        heads = lambda y: y.reshape(length, self.n_heads, d_head)
        xc = CausalConv(self.d_conv)(x)
        q, k = heads(nn.Dense(d, name="query")(xc)), heads(nn.Dense(d, name="key")(xc))
        v = heads(nn.Dense(d, name="value")(x))
        eta = self.inner_lr * nn.sigmoid(nn.Dense(self.n_heads, name="inner_lr_gate")(x))  # (L, H)
        model0 = (self.param("W0", nn.initializers.normal(0.02), (self.n_heads, d_head, d_head)),
                  self.param("b0", nn.initializers.zeros, (self.n_heads, d_head)))
        ln_scale = self.param("ln_scale", nn.initializers.ones, (self.n_heads, d_head))
        ln_bias = self.param("ln_bias", nn.initializers.zeros, (self.n_heads, d_head))

        def inner_model(model, u, scale, bias):
            w, b = model
            return u + _layer_norm(u @ w + b, scale, bias)

        def reconstruction_loss(model, k_t, v_t, scale, bias):
            return 0.5 * jnp.sum((inner_model(model, k_t, scale, bias) - v_t) ** 2)

        grad_per_head = jax.vmap(jax.grad(reconstruction_loss))
        apply_per_head = jax.vmap(inner_model)

        @jax.checkpoint  # the backward pass keeps only each token's inner model: 40 -> 16 GB at the paper batch
        def step(model, token):
            q_t, k_t, v_t, eta_t = token
            grads = grad_per_head(model, k_t, v_t, ln_scale, ln_bias)
            model = jax.tree.map(lambda p, g: p - eta_t.reshape((-1,) + (1,) * (p.ndim - 1)) * g, model, grads)
            return model, apply_per_head(model, q_t, ln_scale, ln_bias)

        _, z = jax.lax.scan(step, model0, (q, k, v, eta))
        return z.reshape(length, d)


class BiTTT(nn.Module):
    n_heads: int
    d_conv: int
    inner_lr: float

    @nn.compact
    def __call__(self, tokens, length):
        d = tokens.shape[-1]
        direction = lambda name: TTTLinear(self.n_heads, self.d_conv, self.inner_lr, name=name)
        z = bidirectional(direction("forward"), direction("backward"), tokens, length)
        gate = nn.gelu(nn.Dense(d, name="gate")(tokens))
        return nn.Dense(d, name="out_proj")(nn.LayerNorm()(z) * gate)


def build(plant, n_max, d_embed=256, d_ff=256, ttt_layers=2, n_heads=4, d_conv=4, inner_lr=1e-3,
          **_other_architectures):
    """Sizes: ``d_embed``, ``d_ff`` (decoder width), ``ttt_layers``, ``n_heads`` (inner models;
    d_embed must divide by it), ``d_conv``, ``inner_lr``; other keys (n_layers, ...) are ignored."""
    del n_max  # no parameter depends on it
    if d_embed % n_heads:
        raise ValueError(f"ttt: d_embed ({d_embed}) must be a multiple of n_heads ({n_heads})")
    return SequencePolicy(n_u=plant.n_u, u_low=plant.u_low, u_high=plant.u_high, d_embed=d_embed, d_ff=d_ff,
                          n_layers=ttt_layers, mixer=partial(BiTTT, n_heads, d_conv, inner_lr))
