"""MPC-MLP (the FHADP scheme, paper Sec. V-B): one MLP per fixed horizon N.

The input is the state features and the N reference tokens flattened into one vector, the
output all N actions at once; the horizon is part of the architecture, so a different N needs a
different (retrained) network. ``fixed_horizon`` tells the trainer to always sample that N.
Rows >= N of the output are padding (the box centre). Tokens at or beyond the call's horizon are
zeroed before use, so the output never depends on padding content.
"""
from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp

from transmpc_mjx.policies.transmpc import squash_to_box


class MPCMLP(nn.Module):
    """``n_layers`` GELU layers of width ``d_hidden`` from (x, r_1..r_N) to u_0..u_{N-1}."""

    n_u: int
    n_max: int
    fixed_horizon: int
    u_low: Sequence[float]
    u_high: Sequence[float]
    d_hidden: int = 256
    n_layers: int = 3

    @nn.compact
    def __call__(self, state_features, reference_features, horizon):
        n = self.fixed_horizon
        window = jnp.where((jnp.arange(n) < horizon)[:, None], reference_features[:n], 0.0)
        h = jnp.concatenate([state_features, window.reshape(-1)])
        for _ in range(self.n_layers):
            h = nn.gelu(nn.Dense(self.d_hidden)(h))
        z = nn.Dense(n * self.n_u, name="decode_out")(h).reshape(n, self.n_u)
        z = jnp.pad(z, ((0, self.n_max - n), (0, 0)))
        return squash_to_box(z, self.u_low, self.u_high)


def build(plant, n_max, horizon=None, d_embed=256, mlp_layers=3, **_other_architectures):
    """Sizes: ``horizon`` (the one N it serves, default n_max), ``d_embed`` (layer width),
    ``mlp_layers``; keys of other architectures (n_heads, d_ff, n_layers, ...) are ignored."""
    horizon = n_max if horizon is None else int(horizon)
    if not 1 <= horizon <= n_max:
        raise ValueError(f"mlp: horizon must be in 1..n_max={n_max} (got {horizon})")
    return MPCMLP(n_u=plant.n_u, n_max=n_max, fixed_horizon=horizon, u_low=plant.u_low, u_high=plant.u_high,
                  d_hidden=d_embed, n_layers=mlp_layers)
