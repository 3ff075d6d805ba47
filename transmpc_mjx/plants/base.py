"""Models, tasks and the plant composed of them: what training, evaluation and IPOPT need to know.

A :class:`Model` is how a system moves: its policy state and actions by name, the input box, the
control period and one step, either analytic (``dynamics`` written once over an
:mod:`transmpc_mjx.ops` namespace, so JAX and CasADi evaluate the same source), an MJCF file
stepped by MuJoCo MJX (differentiable), or a MuJoCo contact twin stepped on the host (numpy;
for validation only). A :class:`Task` is what the system is asked to do: its references, the
policy's features, the cost, resets, validity, and what its studies read (validation paths,
obstacle geometry, the open-loop accuracy state set). A task reads the model only through the
policy state ``x`` and the action ``u``, by name: it runs on every model whose ``state_names``
and ``input_names`` are its own (:func:`compose` checks them), e.g. the vehicle task on the
analytic, the MJX and the contact vehicle.

:func:`compose` builds the :class:`Plant` that training, closed-loop simulation and deployment
consume: one flat object with the model's and the task's attributes, and both parts
(``plant.model``, ``plant.task``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.ops import JAX_OPS

DEFAULT_LIMIT = 1e6  # input magnitude a plant without its own limits accepts in every component
MODEL_KINDS = ("analytic", "mjx", "contact")
# Task kinds: what a task's references are. Path tasks read reference rows [rx, ry, rphi, rv]
# from a path (``reference_from_path``); set-point tasks draw their references from their sampler.
TASK_KINDS = ("path_tracking", "obstacle_avoidance", "setpoint")
PATH_KINDS = ("path_tracking", "obstacle_avoidance")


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


@dataclass(frozen=True)
class Obstacles:
    """The geometry of an obstacle task, which its scenarios, metrics and plots read.

    The task's policy state starts with the robot's position ``[px, py, ..]`` and holds one obstacle.

    Attributes:
      ego_radius: the robot's disc (m); it touches an obstacle of radius r at distance r + ego_radius.
      safety_margin: the margin the cost keeps beyond contact (m); the safety circle has radius
        r + ego_radius + safety_margin.
      reference_speed: the speed of the task's scenario paths (m/s).
      far: the distance (m) of the stand-in obstacle of a state without one (its cost is zero).
      with_obstacle: ``(robot, centre, radius) -> x``, the policy state of the robot beside that
        obstacle (numpy or JAX).
      speed_state / turn_rate_state: the policy-state entries (by name) the metrics report as the
        robot's speed and turn rate.
    """

    ego_radius: float
    safety_margin: float
    reference_speed: float
    far: float
    with_obstacle: Callable[..., Any]
    speed_state: str = "v"
    turn_rate_state: str = "w"


def beside_obstacle(robot, centre, radius):
    """``robot`` (its state, starting ``[px, py, ..]``) followed by an obstacle's offset from it
    and radius, ``[.., ox - px, oy - py, r]``: how obstacle tasks append their one obstacle to the
    policy state (numpy or JAX)."""
    xp = jnp if isinstance(robot, jax.Array) else np
    return xp.concatenate([robot, xp.stack([centre[0] - robot[0], centre[1] - robot[1], radius])])


@dataclass(frozen=True, eq=False)
class Model:
    """How a system moves.

    Attributes:
      name: the model family ("vehicle", "diffdrive", or a spec file's plant name).
      kind: one of :data:`MODEL_KINDS`: "analytic" (``dynamics``), "mjx" (``step`` through MuJoCo
        MJX, differentiable) or "contact" (``step`` by MuJoCo on the host, numpy: no jit, vmap or
        gradient).
      dt: control period in seconds.
      state_names / input_names: the policy state ``x`` and the action ``u``.
      u_low, u_high: the input box.
      dynamics: ``(x, u, ops) -> x_next``, the analytic model (None otherwise).
      step: ``(s, u) -> s_next`` on the simulation state ``s`` (analytic: ``dynamics`` in JAX).
      observe: ``s -> x``, the policy state of a simulation state.
      embed: ``x -> s``, a simulation state whose observation is ``x``.
      state_limits: the controllers' input domain on the state, ``|x_i| <= state_limits[i]``
        (empty: :data:`DEFAULT_LIMIT` for every component).
      info: facts about the model recorded with the plant (MJCF file, sub-steps, MuJoCo model).
      randomize: ``(key, s) -> s`` in JAX, a training episode's simulation state with the model's
        randomised physical parameters drawn (domain randomisation: they ride in ``s``, which the
        policy never sees); None: every episode runs the nominal model. ``embed`` always gives
        the nominal parameters, so closed-loop evaluation, validation and planners run the nominal model.
    """

    name: str
    kind: str
    dt: float
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    u_low: tuple[float, ...]
    u_high: tuple[float, ...]
    dynamics: Callable[..., Any] | None = None
    step: Callable[..., Any] | None = None
    observe: Callable[..., Any] = lambda s: s
    embed: Callable[..., Any] = lambda x: x
    state_limits: tuple[float, ...] = ()
    info: dict = field(default_factory=dict)
    randomize: Callable[..., Any] | None = None

    def __post_init__(self):
        if self.kind not in MODEL_KINDS:
            raise ValueError(f"model {self.name!r}: kind {self.kind!r} is not one of {MODEL_KINDS}")
        if len(self.u_low) != len(self.input_names) or len(self.u_high) != len(self.input_names):
            raise ValueError(f"model {self.name!r}: the input box needs one bound per input {self.input_names}")
        if self.step is None:
            if self.dynamics is None:
                raise ValueError(f"model {self.name!r} needs either dynamics or step")
            dynamics = self.dynamics
            object.__setattr__(self, "step", lambda s, u: dynamics(s, u, JAX_OPS))


def path_as_given(path):
    """The default ``place_path``: the robot tracks the library's path where it lies."""
    return path


@dataclass(frozen=True, eq=False)
class Task:
    """What a system is asked to do.

    A task reads the model's policy state and actions only, by the names it declares
    (``state_names``, ``input_names``), and the control period ``dt`` its references are sampled
    at; it never calls the model's step.

    Attributes:
      name: registry name (the plant's name, e.g. "diffdrive-smooth").
      kind: one of :data:`TASK_KINDS`.
      dt / state_names / input_names: what it reads of the model.
      reference_names: one reference token ``r``.
      stage_cost: ``(x_next, r, u, ops) -> scalar``; each action is charged with the state it
        produces (docs/problem.md#cost-and-horizon).
      features: ``(x, R) -> (state_features, reference_features)`` in JAX; what the policy sees.
      sample_training_reference: ``(key, length) -> (length, n_ref)`` JAX, the training family.
      sample_initial_state: ``(key, table) -> x0`` JAX, the training reset distribution given the
        episode's reference table (rows r_0 ..), so a task can place obstacles along the path.
      initial_state: ``(r0) -> x0`` numpy, the closed-loop start on the reference.
      check_state: ``x -> bool`` JAX, False where the state left the task's validity.
      reference_from_path: ``(path: Path, n_rows) -> (n_rows, n_ref)`` numpy reference table
        (path kinds; None for a set-point task).
      place_path: ``Path -> Path``, the path as this robot tracks it (e.g. scaled and moved to a
        fixed base's reach): the rows ``reference_from_path`` reads and the curve the distance
        metrics measure against. The default leaves the path where it is.
      input_weights: the quadratic weights of the actions in the stage cost (effort metric C).
      mirror: the task's reflection symmetry, if it has one (:class:`Mirror`).
      validation_paths: named reference paths (``references.resolve_path``) on which training
        logs the closed-loop cost of the current policy; empty for tasks without paths.
      reference_limits: the controllers' input domain on the reference (see ``Model.state_limits``).
      obstacles: the geometry of an obstacle task (:class:`Obstacles`), None for other tasks.
      accuracy_set: ``(rng: numpy Generator, n, n_max) -> (states (n, n_x), references
        (n, n_max, n_ref))``, the open-loop accuracy states; None: the accuracy study draws them
        from the reset distribution and the reference sampler.
      options: the cost's options, recorded with the plant (e.g. the collision smoothing).
    """

    name: str
    kind: str
    dt: float
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    reference_names: tuple[str, ...]
    stage_cost: Callable[..., Any]
    features: Callable[..., Any]
    sample_training_reference: Callable[..., Any]
    sample_initial_state: Callable[..., Any]
    initial_state: Callable[..., np.ndarray]
    check_state: Callable[..., Any]
    reference_from_path: Callable[..., np.ndarray] | None = None
    input_weights: tuple[float, ...] = ()
    mirror: Mirror | None = None
    validation_paths: tuple[str, ...] = ()
    reference_limits: tuple[float, ...] = ()
    obstacles: Obstacles | None = None
    accuracy_set: Callable[..., Any] | None = None
    place_path: Callable[..., Any] = path_as_given
    options: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.kind not in TASK_KINDS:
            raise ValueError(f"task {self.name!r}: kind {self.kind!r} is not one of {TASK_KINDS}")
        if (self.kind in PATH_KINDS) != (self.reference_from_path is not None):
            raise ValueError(f"task {self.name!r}: a {self.kind} task {'needs' if self.kind in PATH_KINDS else 'has no'} "
                             "reference_from_path")

    @property
    def tracks_paths(self) -> bool:
        """Whether the task's references come from paths (else it draws set-points)."""
        return self.kind in PATH_KINDS


@dataclass(frozen=True, eq=False)
class Plant:
    """A model running a task: the flat view training, evaluation and IPOPT read.

    Built by :func:`compose`; every attribute is the model's or the task's (see :class:`Model`
    and :class:`Task`), ``name`` is the task's, ``dynamics_kind`` the model's kind and ``extra``
    records the task kind (``"task"``), the cost options and the model's facts. A plant built
    directly from these fields gets its ``model`` and ``task`` from them. ``dataclasses.replace``
    changes the flat view only: to change a part, compose the plant again. ``in_float64``, where
    set (``naming.resolve`` sets it for MJX plants), builds the same plant again in float64.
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
    reference_from_path: Callable[..., np.ndarray] | None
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
    place_path: Callable[..., Any] = path_as_given
    randomize: Callable[..., Any] | None = None
    in_float64: Callable[[], "Plant"] | None = None
    model: Model | None = None
    task: Task | None = None

    def __post_init__(self):
        if self.mirror is not None:
            odd = [i for i, sign in enumerate(self.mirror.action_signs) if sign < 0]
            if len(self.mirror.action_signs) != len(self.input_names) or any(
                    self.u_low[i] != -self.u_high[i] for i in odd):
                raise ValueError(f"plant {self.name!r}: the mirror needs one sign per input and a box "
                                 "symmetric about 0 in every input it negates")
        if self.model is None:
            info = {k: v for k, v in self.extra.items() if k != "task"}
            object.__setattr__(self, "model", Model(
                name=self.name, kind=self.dynamics_kind, dt=self.dt, state_names=self.state_names,
                input_names=self.input_names, u_low=self.u_low, u_high=self.u_high, dynamics=self.dynamics,
                step=self.step, observe=self.observe, embed=self.embed, state_limits=self.state_limits, info=info,
                randomize=self.randomize))
        if self.step is None:
            object.__setattr__(self, "step", self.model.step)
        if self.task is None:
            kind = self.extra.get("task", "path_tracking")
            object.__setattr__(self, "task", Task(
                name=self.name, kind=kind, dt=self.dt, state_names=self.state_names, input_names=self.input_names,
                reference_names=self.reference_names, stage_cost=self.stage_cost, features=self.features,
                sample_training_reference=self.sample_training_reference,
                sample_initial_state=self.sample_initial_state, initial_state=self.initial_state,
                check_state=self.check_state,
                reference_from_path=self.reference_from_path if kind in PATH_KINDS else None,
                input_weights=self.input_weights, mirror=self.mirror, validation_paths=self.validation_paths,
                reference_limits=self.reference_limits, place_path=self.place_path))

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


def compose(model: Model, task: Task) -> Plant:
    """The plant of ``task`` running on ``model``.

    Raises ValueError naming the mismatch where the model does not provide what the task reads:
    its policy state and actions by name, and its control period.
    """
    for what, provided, read in (("states", model.state_names, task.state_names),
                                 ("inputs", model.input_names, task.input_names)):
        if tuple(provided) != tuple(read):
            raise ValueError(f"task {task.name!r} reads the {what} {tuple(read)}, but model {model.name!r} "
                             f"({model.kind}) provides {tuple(provided)}")
    if model.dt != task.dt:
        raise ValueError(f"task {task.name!r} samples its references every {task.dt} s, but model "
                         f"{model.name!r} ({model.kind}) steps every {model.dt} s")
    return Plant(
        name=task.name, dt=model.dt, state_names=model.state_names, input_names=model.input_names,
        reference_names=task.reference_names, u_low=model.u_low, u_high=model.u_high,
        stage_cost=task.stage_cost, features=task.features, reference_from_path=task.reference_from_path,
        sample_training_reference=task.sample_training_reference, sample_initial_state=task.sample_initial_state,
        initial_state=task.initial_state, check_state=task.check_state, dynamics=model.dynamics, step=model.step,
        observe=model.observe, embed=model.embed, input_weights=task.input_weights, dynamics_kind=model.kind,
        extra={"task": task.kind, **task.options, **model.info}, mirror=task.mirror,
        validation_paths=task.validation_paths, state_limits=model.state_limits,
        reference_limits=task.reference_limits, place_path=task.place_path, randomize=model.randomize,
        model=model, task=task)
