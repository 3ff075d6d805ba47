"""Policy registry: every architecture maps (state, padded reference, horizon) to N_max actions.

A :class:`Policy` pairs a Flax module with the plant's feature map, so every policy has the same
pure call ``policy.apply(params, x, reference, horizon) -> (n_max, n_u)`` (rows >= horizon are
padding). Architectures register a builder; the CLIs and tests enumerate :func:`list_policies`.

``mirror=True`` (the config's ``model["mirror"]``) makes any architecture exactly equivariant under
the plant's reflection symmetry (:class:`~transmpc_mjx.plants.base.Mirror`) by canonicalising:
a state on the negative side is reflected, planned for and its plan reflected back. Where a task
has two mirror-image optima (an obstacle on the path: pass left or right) a smooth policy must
blend between them and hedges: the blend is a plan that drives at the obstacle. Canonicalising
puts the switch between the two at the symmetric state itself, so the network never has to.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any, Callable

import jax
import jax.numpy as jnp

from transmpc_mjx.plants.base import Plant
from transmpc_mjx.refine import gauss_newton

_BUILDERS: dict[str, Callable[..., Any]] = {}


def register_policy(name: str, builder: Callable[..., Any]) -> None:
    """``builder(plant, n_max, **sizes) -> flax module`` called as module(state_f, ref_f, horizon)."""
    _BUILDERS[name] = builder


def list_policies() -> list[str]:
    _register_builtin()
    return sorted(_BUILDERS)


def model_keys() -> set[str]:
    """The config's ``model`` keys some registered architecture takes (its builder's keyword
    arguments), and ``mirror``. One model dict serves every architecture, each taking its own."""
    _register_builtin()
    named = (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)
    return {"mirror"} | {parameter.name for builder in _BUILDERS.values()
                         for parameter in list(inspect.signature(builder).parameters.values())[2:]
                         if parameter.kind in named}


@dataclass(frozen=True, eq=False)
class Policy:
    """A policy architecture bound to a plant and a maximum horizon."""

    name: str
    plant: Plant
    n_max: int
    module: Any
    fixed_horizon: int | None = None  # set for architectures that only serve one N (MPC-MLP)
    mirrored: bool = False            # canonicalise under the plant's reflection (module docstring)
    refine_steps: int = 0             # Gauss-Newton steps on V after the network (transmpc_mjx.refine)

    def init(self, key):
        x = jnp.zeros(self.plant.n_x)
        reference = jnp.zeros((self.n_max, self.plant.n_ref))
        return self.module.init(key, *self.plant.features(x, reference), self.n_max)

    def apply(self, params, x, reference, horizon):
        """Actions (n_max, n_u) for policy state ``x`` and padded reference (n_max, n_ref): the
        network's plan, followed by ``refine_steps`` Gauss-Newton steps on V where set."""
        actions = self._network(params, x, reference, horizon)
        if not self.refine_steps:
            return actions
        return gauss_newton(self.plant, x, actions, reference, horizon, self.refine_steps)

    def require_network_only(self, purpose: str) -> None:
        """Refuse a refined policy where only the network can go (the exporters)."""
        if self.refine_steps:
            raise ValueError(f"{purpose} takes the network alone: load the controller without refine_steps "
                             f"(this one adds {self.refine_steps} Gauss-Newton step(s))")

    def _network(self, params, x, reference, horizon):
        """The network's plan (the mirror's canonicalisation included)."""
        state_features, reference_features = self.plant.features(x, reference)
        if not self.mirrored:
            return self.module.apply(params, state_features, reference_features, horizon)
        mirror = self.plant.mirror
        flip = mirror.side(x, reference, horizon) < 0
        signs = lambda s: jnp.where(flip, jnp.asarray(s, state_features.dtype), 1.0)
        actions = self.module.apply(params, state_features * signs(mirror.state_signs),
                                    reference_features * signs(mirror.reference_signs), horizon)
        return actions * signs(mirror.action_signs)


def make_policy(name: str, plant: Plant, n_max: int, mirror: bool = False, **sizes) -> Policy:
    """Build the registered architecture ``name`` for ``plant`` (sizes from the config);
    ``mirror``: canonicalise under the plant's reflection symmetry (module docstring)."""
    _register_builtin()
    if name not in _BUILDERS:
        raise ValueError(f"unknown policy {name!r}; registered: {', '.join(sorted(_BUILDERS))}")
    unknown = set(sizes) - model_keys()
    if unknown:
        raise ValueError(f"unknown model key(s) {sorted(unknown)}: no architecture takes them; "
                         f"known keys: {', '.join(sorted(model_keys()))}")
    if mirror and plant.mirror is None:
        raise ValueError(f"mirror=True, but plant {plant.name!r} declares no reflection symmetry")
    module = _BUILDERS[name](plant, n_max, **sizes)
    return Policy(name=name, plant=plant, n_max=n_max, module=module,
                  fixed_horizon=getattr(module, "fixed_horizon", None), mirrored=bool(mirror))


def count_parameters(params) -> int:
    return int(sum(x.size for x in jax.tree.leaves(params)))


_BUILTIN_DONE = False


def _register_builtin() -> None:
    global _BUILTIN_DONE
    if _BUILTIN_DONE:
        return
    _BUILTIN_DONE = True
    from transmpc_mjx.policies import bigru, mamba, mlp, ttt
    from transmpc_mjx.policies.transmpc import TransMPC

    register_policy("transmpc", lambda plant, n_max, d_embed=256, n_heads=4, d_ff=256, n_layers=3,
                    dtype="float32", **_: TransMPC(
        n_u=plant.n_u, n_max=n_max, u_low=plant.u_low, u_high=plant.u_high,
        d_embed=d_embed, n_heads=n_heads, d_ff=d_ff, n_layers=n_layers, dtype=jnp.dtype(dtype)))
    register_policy("mlp", mlp.build)
    register_policy("bigru", bigru.build)
    register_policy("mamba", mamba.build)
    register_policy("ttt", ttt.build)
