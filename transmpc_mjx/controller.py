"""Controllers: one call ``ctrl(state, reference) -> (N, n_u)`` for learned policies (and IPOPT).

``load_controller(path)`` reads a run folder (config.json + policy/) and returns a
:class:`Controller` that validates its inputs on the host, pads the reference to N_max, and runs
one jit-compiled function for every horizon. A folder holding a horizon set (one fixed-horizon
network per N, as MPC-MLP needs; see :mod:`transmpc_mjx.training.horizon_set`) loads as a
:class:`HorizonSet`, which serves each of its horizons with the network trained for it.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import jax
import numpy as np

from transmpc_mjx.deploy.transmpc_onnx import check_inputs  # one copy, shared with the standalone loader
from transmpc_mjx.plants import resolve
from transmpc_mjx.policies import Policy, make_policy


def check_domain(state: np.ndarray, reference: np.ndarray, plant) -> None:
    """Refuse finite inputs outside the plant's input domain (``Plant.input_domain``), where
    float32 arithmetic could overflow to NaN actions; inside it actions stay in the box.

    Raises ValueError naming the first component outside and its limit.
    """
    state_limits, reference_limits = plant.input_domain
    for values, limits, names, what in ((state[None], state_limits, plant.state_names, "state"),
                                        (reference, reference_limits, plant.reference_names, "reference")):
        outside = np.abs(values) > limits
        if outside.any():
            row, col = np.argwhere(outside)[0]
            where = "" if what == "state" else f" (row {row})"
            raise ValueError(f"{what} {names[col]} = {values[row, col]:.6g}{where} is outside the controller's input "
                             f"domain |{names[col]}| <= {limits[col]:.6g} (docs/problem.md#input-domain)")


class InputCheck:
    """:func:`check_inputs` and :func:`check_domain` for one plant and N_max, fast on valid inputs.

    A control loop calls this every step, so valid inputs take one quick test (shapes, horizon,
    and |value| <= limit, which NaN and inf fail too: about 3 µs instead of 10); anything else
    runs the two checks for their messages. Returns the inputs as float64 arrays.
    """

    def __init__(self, plant, n_max: int, fixed_horizon: int | None = None):
        self.plant, self.n_max, self.fixed_horizon = plant, n_max, fixed_horizon
        self.shapes = (plant.n_x, plant.n_ref)
        self.state_limits, self.reference_limits = plant.input_domain

    def __call__(self, state, reference):
        state = np.asarray(state, dtype=float)
        reference = np.asarray(reference, dtype=float)
        n_x, n_ref = self.shapes
        if (state.shape == (n_x,) and reference.ndim == 2 and reference.shape[1] == n_ref
                and 1 <= len(reference) <= self.n_max and self.fixed_horizon in (None, len(reference))
                and (np.abs(state) <= self.state_limits).all() and (np.abs(reference) <= self.reference_limits).all()):
            return state, reference
        state, reference = check_inputs(state, reference, n_x, n_ref, self.n_max, self.fixed_horizon)
        check_domain(state, reference, self.plant)
        return state, reference


class Controller:
    """A learned explicit MPC controller: state and N reference rows in, N actions out."""

    def __init__(self, policy: Policy, params, name: str = "policy"):
        self.policy, self.params, self.name = policy, params, name
        self.plant = policy.plant
        self.n_max = policy.n_max
        self.check = InputCheck(self.plant, self.n_max, policy.fixed_horizon)
        # Parameters are closed over, so they are compiled in as constants: a call then only
        # transfers the state, the reference and N (no parameter pytree to flatten per call).
        self._apply = jax.jit(lambda x, reference, horizon: policy.apply(params, x, reference, horizon))

    def __call__(self, state, reference) -> np.ndarray:
        state, reference = self.check(state, reference)
        horizon = reference.shape[0]
        padded = np.concatenate([reference, np.repeat(reference[-1:], self.n_max - horizon, axis=0)], axis=0)
        actions = self._apply(state.astype(np.float32), padded.astype(np.float32), np.int32(horizon))
        return np.asarray(actions)[:horizon].astype(float)

    def serves(self, horizon: int) -> bool:
        """Whether this controller produces sequences of length ``horizon``."""
        fixed = self.policy.fixed_horizon
        return 1 <= horizon <= self.n_max and (fixed is None or fixed == horizon)

    def at(self, horizon: int) -> "Controller":
        """The controller that serves ``horizon`` (this one)."""
        return self


class HorizonSet:
    """Fixed-horizon controllers under one name: the member trained for N serves horizon N."""

    def __init__(self, members: dict[int, Controller], name: str):
        if not members:
            raise ValueError(f"horizon set {name!r} has no members")
        shapes = {(m.plant.name, m.n_max) for m in members.values()}
        if len(shapes) != 1:
            raise ValueError(f"horizon set {name!r} mixes plants or N_max: {sorted(shapes)}")
        self.members, self.name = dict(sorted(members.items())), name
        self.plant = next(iter(members.values())).plant
        self.horizons = list(self.members)
        self.n_max = next(iter(members.values())).n_max  # the width references are padded to

    def serves(self, horizon: int) -> bool:
        return horizon in self.members

    def at(self, horizon: int) -> Controller:
        if horizon not in self.members:
            raise ValueError(f"{self.name}: trained for horizons {self.horizons} only, got N = {horizon}")
        return self.members[horizon]

    def __call__(self, state, reference) -> np.ndarray:
        if np.ndim(reference) != 2:  # any member names the shape problem
            return self.members[self.horizons[0]](state, reference)
        return self.at(np.shape(reference)[0])(state, reference)


LEARNED = (Controller, HorizonSet)


def load_controller(path: str | Path, backend: str = "jax", refine_steps: int = 0, threads: int = 1,
                    spin: bool = False, quantize: str | None = None) -> Controller | HorizonSet:
    """The controller trained in run folder ``path`` (``checkpoints/<plant>-<policy>-<preset>``).

    ``backend="onnxruntime"``: the same controller run by ONNX Runtime, from a run folder or an
    ONNX export (``transmpc_mjx.deploy.runtime``).
    ``refine_steps``: Gauss-Newton steps on the MPC problem after the network (``transmpc_mjx.refine``;
    JAX backend only); the controller is then named ``<run>+gn<steps>``.
    ``threads``, ``spin``: ONNX Runtime's intra-op threads and whether they busy-wait
    (``transmpc_mjx.deploy.transmpc_onnx.session_options``; onnxruntime backend only: JAX's threads
    are a process-wide XLA setting).
    ``quantize="int8"``: a run folder exported with its wide products in int8
    (``transmpc_mjx.deploy.quantize``; onnxruntime backend only).
    """
    if isinstance(refine_steps, bool) or not isinstance(refine_steps, int) or refine_steps < 0:
        raise ValueError(f"refine_steps must be a whole number >= 0, got {refine_steps!r}")
    if refine_steps and backend != "jax":
        raise ValueError(f"refine_steps runs in JAX: backend {backend!r} serves the network alone")
    if backend == "onnxruntime":
        from transmpc_mjx.deploy.runtime import load_onnx_controller

        return load_onnx_controller(path, threads=threads, spin=spin, quantize=quantize)
    if backend != "jax":
        raise ValueError(f"backend must be 'jax' or 'onnxruntime', got {backend!r}")
    if (threads, spin) != (1, False):
        raise ValueError("threads and spin set ONNX Runtime's thread pool: backend 'jax' takes its threads from XLA_FLAGS")
    if quantize is not None:
        raise ValueError(f"quantize={quantize!r} sets the ONNX export's precision: use backend='onnxruntime'")
    from transmpc_mjx.training import checkpoint, horizon_set, run_folder

    path = Path(path)
    if not path.is_dir():
        raise ValueError(f"checkpoint folder {path} does not exist")
    if (path / horizon_set.MANIFEST).is_file():
        members = {n: load_controller(folder, refine_steps=refine_steps)
                   for n, folder in horizon_set.member_folders(path).items()}
        return HorizonSet(members, name=refined_name(path.name, refine_steps))
    config = run_folder.load_config(path)
    try:
        plant = resolve(config.plant, config.dynamics)
        policy = make_policy(config.policy, plant, config.n_max, **config.model)
        template = jax.eval_shape(policy.init, jax.random.PRNGKey(0))
    except Exception as error:  # an edited config: unknown names, or sizes Flax cannot build
        raise ValueError(f"{path / run_folder.CONFIG_FILE} does not describe a policy: {error}") from None
    params = checkpoint.load_policy_params(path, template)
    return Controller(dataclasses.replace(policy, refine_steps=refine_steps), params,
                      name=refined_name(path.name, refine_steps))


def refined_name(name: str, refine_steps: int) -> str:
    """A controller's name with its Gauss-Newton steps: ``run`` or ``run+gn2``."""
    return f"{name}+gn{refine_steps}" if refine_steps else name
