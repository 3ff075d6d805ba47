"""The plant interface: what training, evaluation and IPOPT need to know about a controlled system.

A plant couples a model (how the simulation state evolves) with a tracking task (cost, reference
tokens, reset distribution). Analytic plants write ``dynamics`` and ``stage_cost`` once over an
:mod:`transmpc_mjx.ops` namespace, so JAX and CasADi evaluate the same source. MJX plants replace
``step`` by MuJoCo physics and keep the same task.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import jax.numpy as jnp
import numpy as np

from transmpc_mjx.ops import JAX_OPS

DEFAULT_LIMIT = 1e6  # input magnitude a plant without its own limits accepts in every component


@dataclass(frozen=True)
class Mirror:
    """A reflection symmetry of a task, written on the policy's features and actions.

    Reflecting the world maps the features and actions by the signs given here (+1 even, -1 odd)
    and leaves the cost unchanged, so the reflected optimal plan is the reflected plan. A policy
    built with ``mirror`` (``make_policy``) reflects every state whose ``side`` is negative and
    reflects its plan back: it only ever sees one side and is exactly equivariant.

    Attributes:
      side: ``(x, reference, horizon) -> scalar`` in JAX, odd under the reflection, reading only
        the first ``horizon`` reference rows; its sign chooses between a state and its reflection.
      state_signs / reference_signs / action_signs: the reflection on each state feature, each
        reference-token feature and each action.
    """

    side: Callable[..., Any]
    state_signs: tuple[float, ...]
    reference_signs: tuple[float, ...]
    action_signs: tuple[float, ...]

    def __post_init__(self):
        for name in ("state_signs", "reference_signs", "action_signs"):
            if any(sign not in (-1.0, 1.0) for sign in getattr(self, name)):
                raise ValueError(f"Mirror.{name} must hold only +1 and -1 (got {getattr(self, name)})")


@dataclass(frozen=True, eq=False)
class Plant:
    """A controlled system with its tracking task.

    Attributes:
      name: registry name.
      dt: control period in seconds.
      state_names / input_names / reference_names: meaning of the policy state ``x``, the
        action ``u`` and one reference token ``r``.
      u_low, u_high: the input box.
      stage_cost: ``(x_next, r, u, ops) -> scalar``; each action is charged with the state it
        produces (docs/problem.md#cost-and-horizon).
      features: ``(x, R) -> (state_features, reference_features)`` in JAX; what the policy sees.
      reference_from_path: ``(path: Path, n_rows) -> (n_rows, n_ref)`` numpy reference table.
      sample_training_reference: ``(key, length) -> (length, n_ref)`` JAX, the training family.
      sample_initial_state: ``(key, table) -> x0`` JAX, the training reset distribution given the
        episode's reference table (rows r_0 ..), so a task can place obstacles along the path.
      initial_state: ``(r0) -> x0`` numpy, the closed-loop start on the reference.
      dynamics: ``(x, u, ops) -> x_next`` analytic model, or None for a physics-only plant.
      step: ``(s, u) -> s_next`` in JAX on the simulation state ``s``.
      observe: ``s -> x``, the policy state of a simulation state.
      embed: ``x -> s``, a simulation state whose observation is ``x`` (resets, closed loop).
      check_state: ``x -> bool`` JAX, False where the state left the model's validity.
      input_weights: the quadratic weights of the actions in the stage cost (effort metric C).
      mirror: the task's reflection symmetry, if it has one (:class:`Mirror`).
      validation_paths: named reference paths (``references.resolve_path``) on which training
        logs the closed-loop cost of the current policy; empty for tasks without paths.
      state_limits / reference_limits: the controllers' input domain, ``|x_i| <= state_limits[i]``
        and ``|r_j| <= reference_limits[j]`` (empty: :data:`DEFAULT_LIMIT` for every component).
        Far wider than training, it is where float32 keeps the policy's arithmetic finite, so a
        learned controller returns actions inside the box; it refuses inputs outside it.
    """

    name: str
    dt: float
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    reference_names: tuple[str, ...]
    u_low: tuple[float, ...]
    u_high: tuple[float, ...]
    stage_cost: Callable[..., Any]
    features: Callable[..., Any]
    reference_from_path: Callable[..., np.ndarray]
    sample_training_reference: Callable[..., Any]
    sample_initial_state: Callable[..., Any]
    initial_state: Callable[..., np.ndarray]
    check_state: Callable[..., Any]
    dynamics: Callable[..., Any] | None = None
    step: Callable[..., Any] | None = None
    observe: Callable[..., Any] = lambda s: s
    embed: Callable[..., Any] = lambda x: x
    input_weights: tuple[float, ...] = ()
    dynamics_kind: str = "analytic"
    extra: dict = field(default_factory=dict)
    mirror: Mirror | None = None
    validation_paths: tuple[str, ...] = ()
    state_limits: tuple[float, ...] = ()
    reference_limits: tuple[float, ...] = ()

    def __post_init__(self):
        if self.mirror is not None:
            odd = [i for i, sign in enumerate(self.mirror.action_signs) if sign < 0]
            if len(self.mirror.action_signs) != len(self.input_names) or any(
                    self.u_low[i] != -self.u_high[i] for i in odd):
                raise ValueError(f"plant {self.name!r}: the mirror needs one sign per input and a box "
                                 "symmetric about 0 in every input it negates")
        if self.step is None:
            if self.dynamics is None:
                raise ValueError(f"plant {self.name!r} needs either dynamics or step")
            dynamics = self.dynamics
            object.__setattr__(self, "step", lambda s, u: dynamics(s, u, JAX_OPS))

    @property
    def n_x(self) -> int:
        return len(self.state_names)

    @property
    def n_u(self) -> int:
        return len(self.input_names)

    @property
    def n_ref(self) -> int:
        return len(self.reference_names)

    @property
    def input_domain(self) -> tuple[np.ndarray, np.ndarray]:
        """(state limits (n_x,), reference limits (n_ref,)): the magnitudes a controller accepts."""
        return (np.asarray(self.state_limits or (DEFAULT_LIMIT,) * self.n_x, float),
                np.asarray(self.reference_limits or (DEFAULT_LIMIT,) * self.n_ref, float))

    def jax_cost(self, x_next, r, u):
        """Stage cost evaluated by JAX."""
        return self.stage_cost(x_next, r, u, JAX_OPS)

    def clip_action(self, u):
        return jnp.clip(u, jnp.asarray(self.u_low), jnp.asarray(self.u_high))
