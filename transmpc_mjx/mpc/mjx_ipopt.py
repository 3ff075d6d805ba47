"""IPOPT MPC on a plant known only through its JAX ``step`` (MJX physics): the yardstick for any plant.

Single shooting over the N actions: the decision vector is U = [u_0, ..., u_{N-1}] with the input
box as its bounds, and the objective is V(U) = ``transmpc_mjx.cost.rollout_cost`` from
``plant.embed(state)``, the function training minimises. JAX compiles, once per horizon, V alone
(for IPOPT's trial points) and V with dV/dU (at accepted points); CasADi sees them as a
:class:`casadi.Callback` whose reverse sensitivity returns that gradient, and IPOPT runs with a
limited-memory (L-BFGS) Hessian, so no second derivatives of the physics are needed. Warm start,
initial guesses, options and failure handling are those of :class:`~transmpc_mjx.mpc.ipopt.IpoptMPC`.

dV/dU is computed in forward mode (N * n_u tangents through one rollout): for the MJX vehicle on
the CPU at N = 20 it takes 31 ms against 70 ms in reverse mode through MuJoCo's sub-steps.

Precision: float64 when the plant runs in it (MJX plants built inside ``jax.enable_x64(True)``),
else float32, the precision it was built in. In float32 the rounding of V and of its gradient
through MuJoCo's sub-steps (gradient noise ~1e-4 for the vehicle) keeps IPOPT's optimality error
far above the default 1e-8, so the tolerance is raised to at least :data:`FLOAT32_TOL` there.
Measured on the MJX vehicle at N = 5 from five training resets: with tolerance 1e-5, four of five
solves ran to 1000 iterations; with 1e-4 all converged in 12-30 iterations, to plans within 4e-4
of the float64 optimum and V within 2e-8 of it. In float64 the tolerance is at least
:data:`LBFGS_TOL`: with the limited-memory Hessian the optimality error stalls just above 1e-10
(the arm example at N = 4 from its closed-loop start: 1000 iterations at tolerance 1e-10, 79 at
1e-8, V the same to 1e-15), so the accuracy study's tight 1e-10 would only spend iterations.
"""
from __future__ import annotations

from functools import cache

import casadi as ca
import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.mpc.ipopt import IpoptMPC
from transmpc_mjx.plants.base import Plant

FLOAT32_TOL = 1e-4
LBFGS_TOL = 1e-8  # the limited-memory Hessian stalls below it; see the module docstring


def runs_in_float64(plant: Plant) -> bool:
    """Whether the plant's step runs in float64 under ``jax.enable_x64`` (traced, not compiled).

    An MJX plant built in float32 fixes its model's arrays to float32, and its sub-step loop then
    refuses a float64 state; analytic steps follow their inputs' dtype. Raises ValueError if JAX
    cannot trace the step at all (a host-side step, such as a contact twin's).
    """
    def probe():
        return jax.eval_shape(plant.step, plant.embed(jnp.zeros(plant.n_x)), jnp.zeros(plant.n_u))

    with jax.enable_x64(True):
        try:
            return probe().dtype == jnp.float64
        except Exception:  # noqa: BLE001 (whatever fails in float64, the float32 trace decides)
            pass
    try:
        probe()
    except Exception as error:  # noqa: BLE001
        raise ValueError(f"plant {plant.name!r}: JAX cannot trace its step ({type(error).__name__}); IPOPT on a "
                         "plant's step needs a JAX step (analytic or MJX), not a host-side one") from None
    return False


@cache
def compiled_cost(plant: Plant, horizon: int, x64: bool):
    """``(V, V_and_gradient)`` of horizon N, jit-compiled: ``V(w, state, reference)`` with
    w = U flattened (N * n_u,), and ``V_and_gradient`` returning (V, dV/dw). Cached per plant
    object, so every controller on that plant (and its lenient copies) shares one compilation."""
    n_u = plant.n_u

    def cost(w, state, reference):
        return rollout_cost(plant, plant.embed(state), w.reshape(horizon, n_u), reference, horizon)[0]

    def cost_and_gradient(w, state, reference):
        gradient, value = jax.jacfwd(lambda w: (cost(w, state, reference),) * 2, has_aux=True)(w)
        return value, gradient

    with jax.enable_x64(x64):  # compile now, not inside the first timed solve
        functions = jax.jit(cost), jax.jit(cost_and_gradient)
        args = jnp.zeros(horizon * n_u), jnp.zeros(plant.n_x), jnp.zeros((horizon, plant.n_ref))
        for function in functions:
            jax.block_until_ready(function(*args))
    return functions


class CostCallback(ca.Callback):
    """V(U) of one horizon for CasADi, on the problem (state, reference) set by :meth:`pose`,
    with its reverse sensitivity; the last point is cached, since IPOPT asks for V and dV at
    each accepted point.

    Args:
      plant: the model and cost to roll through.
      horizon: N.
      x64: evaluate in float64 (else float32).
    """

    def __init__(self, plant: Plant, horizon: int, x64: bool):
        ca.Callback.__init__(self)
        self.n_w, self.x64 = horizon * plant.n_u, x64
        self._cost, self._cost_and_gradient = compiled_cost(plant, horizon, x64)
        self._problem, self._key, self._cached = None, None, {}
        self._reverse = None
        self.construct(f"mjx_cost_{horizon}", {})

    def pose(self, state, reference) -> None:
        """Set the problem (state (n_x,), reference (N, n_ref)) that V is evaluated on."""
        with jax.enable_x64(self.x64):
            self._problem = (jnp.asarray(state), jnp.asarray(reference))
        self._key, self._cached = None, {}

    def evaluate(self, w, gradient: bool) -> dict:
        """``{"V": V}`` at w, with ``"dV"`` (dV/dw, (n_w,)) if ``gradient``."""
        w = np.asarray(w, float).ravel()
        if self._key is None or not np.array_equal(self._key, w):
            self._key, self._cached = w, {}
        if "V" not in self._cached or (gradient and "dV" not in self._cached):
            with jax.enable_x64(self.x64):
                if gradient:
                    value, dv = self._cost_and_gradient(jnp.asarray(w), *self._problem)
                    self._cached["dV"] = np.asarray(dv, float)
                else:
                    value = self._cost(jnp.asarray(w), *self._problem)
            self._cached["V"] = float(value)
        return self._cached

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.n_w, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def eval(self, args):
        return [self.evaluate(args[0], gradient=False)["V"]]

    def has_reverse(self, nadj):
        return nadj == 1

    def get_reverse(self, nadj, name, inames, onames, opts):
        self._reverse = _CostReverse(name, self, opts)  # CasADi holds no Python reference: keep one
        return self._reverse


class _CostReverse(ca.Callback):
    """Inputs (w, V, adj_V), output adj_V * dV/dw."""

    def __init__(self, name: str, cost: CostCallback, opts: dict):
        ca.Callback.__init__(self)
        self._cost = cost
        self.construct(name, opts)

    def get_n_in(self):
        return 3

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._cost.n_w if i == 0 else 1, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self._cost.n_w, 1)

    def eval(self, args):
        w, _, seed = args
        return [float(seed) * self._cost.evaluate(w, gradient=True)["dV"]]


class MjxIpoptMPC(IpoptMPC):
    """IPOPT MPC on the plant's own JAX ``step`` (single shooting, L-BFGS Hessian), with the
    interface of :class:`IpoptMPC`: ``mpc(state, reference[N rows]) -> (N, n_u)``.

    ``x64`` tells the precision it runs in (:func:`runs_in_float64`).
    """

    def _prepare(self) -> None:
        self.x64 = runs_in_float64(self.plant)

    @property
    def tolerance(self) -> float:
        """``options.tol`` raised to the floor this precision reaches (module docstring)."""
        return max(self.options.tol, LBFGS_TOL if self.x64 else FLOAT32_TOL)

    def cost(self, horizon: int) -> CostCallback:
        """The cost callback of horizon N (built and compiled on first use)."""
        return self._solver(horizon)[3]

    def _solver(self, horizon: int):
        """The cached IPOPT solver of horizon N, its bounds and its cost callback."""
        if horizon not in self._solvers:
            callback = CostCallback(self.plant, horizon, self.x64)
            w = ca.MX.sym("w", callback.n_w)
            settings = self.options.solver_settings()
            settings["ipopt.tol"] = self.tolerance
            settings.update({"ipopt.hessian_approximation": "limited-memory",
                             "ipopt.limited_memory_max_history": callback.n_w})  # 6 by default: 30-50% more iterations
            solver = ca.nlpsol(f"mjx_mpc_{horizon}", "ipopt", {"x": w, "f": callback(w)}, settings)
            self._solvers[horizon] = (solver, np.tile(self._low, horizon), np.tile(self._high, horizon), callback)
        return self._solvers[horizon]

    def _parameters(self, state, reference) -> np.ndarray:
        self.cost(len(reference)).pose(state, reference)
        return np.zeros(0)

    def _pack(self, state, actions) -> np.ndarray:
        return np.asarray(actions, float).ravel()
