"""Array namespaces through which models are written once and evaluated by JAX or CasADi.

A plant's dynamics and stage cost take an ``ops`` argument and use only its functions, so the
same source yields a JAX function (for training the policy) and a CasADi expression (for IPOPT).
Vectors are 1-D: ``x[i]`` reads a component, ``ops.stack([...])`` builds a vector.
"""
from __future__ import annotations

from types import SimpleNamespace

import jax.numpy as jnp


def _jax_fmin(a, b):
    return jnp.minimum(a, b)


JAX_OPS = SimpleNamespace(
    name="jax",
    sin=jnp.sin,
    cos=jnp.cos,
    tan=jnp.tan,
    atan2=jnp.arctan2,
    sqrt=jnp.sqrt,
    fmin=_jax_fmin,
    fmax=jnp.maximum,
    stack=lambda items: jnp.stack(items, axis=-1),
)


def casadi_ops() -> SimpleNamespace:
    """The CasADi twin of :data:`JAX_OPS` (imported lazily: casadi is only needed for IPOPT)."""
    import casadi as ca

    return SimpleNamespace(
        name="casadi",
        sin=ca.sin,
        cos=ca.cos,
        tan=ca.tan,
        atan2=ca.atan2,
        sqrt=ca.sqrt,
        fmin=ca.fmin,
        fmax=ca.fmax,
        stack=lambda items: ca.vertcat(*items),
    )
