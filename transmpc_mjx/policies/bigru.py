"""MPC-biGRU (biRMPC, paper Sec. V-B): bidirectional GRU, hidden 256, one action per reference token.

The state enters as the first token (not as the initial hidden state), so both the Transformer
and the recurrent baselines see the same token sequence. Each direction is a GRU over the tokens
followed by a projection back to d_embed; the directions are summed (a projection of their
concatenation). At paper size one such layer plus a feed-forward sub-block (like the
Transformer's encoder block) matches the Transformer's parameter count.
"""
from __future__ import annotations

from functools import partial

import flax.linen as nn

from transmpc_mjx.policies.bidirectional import bidirectional
from transmpc_mjx.policies.sequence import SequencePolicy


class GRU(nn.Module):
    """One direction: a GRU scan (lax.scan via nn.RNN) and a projection to the token width."""

    hidden: int

    @nn.compact
    def __call__(self, x):
        return nn.Dense(x.shape[-1])(nn.RNN(nn.GRUCell(self.hidden))(x))


class BiGRU(nn.Module):
    hidden: int

    @nn.compact
    def __call__(self, tokens, length):
        return bidirectional(GRU(self.hidden, name="forward"), GRU(self.hidden, name="backward"), tokens, length)


def build(plant, n_max, d_embed=256, d_ff=256, gru_layers=1, **_other_architectures):
    """Sizes: ``d_embed`` (token width and GRU hidden size), ``d_ff`` (feed-forward and decoder
    width), ``gru_layers``; keys of other architectures (n_heads, n_layers, ...) are ignored."""
    del n_max  # no parameter depends on it
    return SequencePolicy(n_u=plant.n_u, u_low=plant.u_low, u_high=plant.u_high, d_embed=d_embed, d_ff=d_ff,
                          n_layers=gru_layers, feed_forward=True, mixer=partial(BiGRU, d_embed))
