"""Bidirectional causal layers over padded sequences whose first ``length`` rows are real.

A padded sequence keeps its real rows first and its padding after them. Reversing the whole
array would make the backward direction start in the padding; :func:`reverse_valid` reverses
only the real rows, so a causal layer run on that order reads, at every real row, real rows only.
Causal layers (scans, :class:`CausalConv`) therefore never see the padding in either direction,
and the outputs at real rows are independent of whatever the padding rows hold.
"""
from __future__ import annotations

from typing import Callable

import flax.linen as nn
import jax.numpy as jnp


def reverse_valid(x, length):
    """``x`` with rows ``0 .. length-1`` reversed and the padding rows in place (an involution)."""
    i = jnp.arange(x.shape[0])
    return x[jnp.where(i < length, length - 1 - i, i)]


def bidirectional(forward: Callable, backward: Callable, x, length):
    """``forward(x)`` plus ``backward`` run from the last real row to the first, in ``x``'s order.

    Both callables must be causal along axis 0 (row t depends on rows <= t only).
    """
    return forward(x) + reverse_valid(backward(reverse_valid(x, length)), length)


class CausalConv(nn.Module):
    """Depthwise convolution along rows that reads rows t-k+1 .. t only (zeros before row 0)."""

    kernel_size: int = 4

    @nn.compact
    def __call__(self, x):
        channels = x.shape[-1]
        return nn.Conv(channels, (self.kernel_size,), padding=[(self.kernel_size - 1, 0)],
                       feature_group_count=channels)(x)
