"""IPOPT MPC on a plant known only through its JAX ``step`` (MJX physics): the yardstick for any plant.

Single shooting over the N actions: the decision vector is U = [u_0, ..., u_{N-1}] with the input
box as its bounds, and the objective is V(U) = ``transmpc_mjx.cost.rollout_cost`` from
``plant.embed(state)``, the function training minimises. JAX computes V and dV/d(U, p) in one
compiled ``value_and_grad`` per horizon (p = [state, reference rows], the NLP's parameters);
CasADi sees it as a :class:`casadi.Callback` whose reverse sensitivity returns that gradient, and
IPOPT runs with a limited-memory (L-BFGS) Hessian, so no second derivatives of the physics are
needed. Warm start, initial guesses, options and failure handling are those of
:class:`~transmpc_mjx.mpc.ipopt.IpoptMPC`.

Precision: float64 when the plant runs in it (MJX plants built inside ``jax.enable_x64(True)``),
else float32, the precision it was built in. In float32 the rounding of V (relative ~1e-7 over a
sum of N stage costs) leaves IPOPT's scaled optimality error stuck near 1e-6, so the tolerance is
raised to at least :data:`FLOAT32_TOL` there.
"""
from __future__ import annotations

import casadi as ca
import jax
import jax.numpy as jnp
import numpy as np

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.mpc.ipopt import IpoptMPC
from transmpc_mjx.plants.base import Plant

FLOAT32_TOL = 1e-5


def runs_in_float64(plant: Plant) -> bool:
    """Whether the plant's step runs in float64 under ``jax.enable_x64`` (traced, not compiled).

    An MJX plant built in float32 fixes its model's arrays to float32, and its sub-step loop then
    refuses a float64 state (TypeError); analytic steps follow their inputs' dtype.
    """
    with jax.enable_x64(True):
        try:
            out = jax.eval_shape(plant.step, plant.embed(jnp.zeros(plant.n_x)), jnp.zeros(plant.n_u))
        except TypeError:
            return False
    return out.dtype == jnp.float64


class CostCallback(ca.Callback):
    """V(U, p) of one horizon for CasADi, with its reverse sensitivity, both from one JAX
    ``value_and_grad`` (the last point is cached: IPOPT asks for V and dV at the same U)."""

    def __init__(self, name: str, value_and_grad, n_w: int, n_p: int, x64: bool):
        ca.Callback.__init__(self)
        self._value_and_grad, self._sizes, self._x64 = value_and_grad, (n_w, n_p), x64
        self._cached = (None, None)
        self._reverse = None
        self.construct(name, {})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._sizes[i], 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(1, 1)

    def evaluate(self, w, p) -> tuple[float, np.ndarray, np.ndarray]:
        """(V, dV/dw, dV/dp) at a point, from the cache when it is the last one asked for."""
        key = np.concatenate([np.asarray(w, float).ravel(), np.asarray(p, float).ravel()])
        if self._cached[0] is None or not np.array_equal(self._cached[0], key):
            with jax.enable_x64(self._x64):
                value, (dw, dp) = self._value_and_grad(jnp.asarray(key[:self._sizes[0]]),
                                                       jnp.asarray(key[self._sizes[0]:]))
            self._cached = (key, (float(value), np.asarray(dw, float), np.asarray(dp, float)))
        return self._cached[1]

    def eval(self, args):
        return [self.evaluate(*args)[0]]

    def has_reverse(self, nadj):
        return nadj == 1

    def get_reverse(self, nadj, name, inames, onames, opts):
        self._reverse = _CostReverse(name, self, opts)  # CasADi holds no Python reference: keep one
        return self._reverse


class _CostReverse(ca.Callback):
    """Inputs (w, p, V, adj_V), outputs (adj_V dV/dw, adj_V dV/dp)."""

    def __init__(self, name: str, cost: CostCallback, opts: dict):
        ca.Callback.__init__(self)
        self._cost = cost
        self.construct(name, opts)

    def get_n_in(self):
        return 4

    def get_n_out(self):
        return 2

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self._cost._sizes[i], 1) if i < 2 else ca.Sparsity.dense(1, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self._cost._sizes[i], 1)

    def eval(self, args):
        w, p, _, seed = args
        _, dw, dp = self._cost.evaluate(w, p)
        seed = float(seed)
        return [seed * dw, seed * dp]


class MjxIpoptMPC(IpoptMPC):
    """IPOPT MPC on the plant's own JAX ``step`` (single shooting, L-BFGS Hessian), with the
    interface of :class:`IpoptMPC`: ``mpc(state, reference[N rows]) -> (N, n_u)``.

    ``x64`` tells the precision it runs in (:func:`runs_in_float64`).
    """

    def _prepare(self) -> None:
        self.x64 = runs_in_float64(self.plant)

    def value_and_grad(self, horizon: int):
        """The compiled ``(U (N*n_u,), p) -> (V, (dV/dU, dV/dp))`` of horizon N (built on first use)."""
        return self._solver(horizon)[3]

    def _solver(self, horizon: int):
        """The cached IPOPT solver of horizon N, its bounds, and its JAX cost with gradient."""
        if horizon not in self._solvers:
            plant, n_u, n_x = self.plant, self.plant.n_u, self.plant.n_x

            def cost(w, p):
                reference = p[n_x:].reshape(horizon, plant.n_ref)
                return rollout_cost(plant, plant.embed(p[:n_x]), w.reshape(horizon, n_u), reference, horizon)[0]

            value_and_grad = jax.jit(jax.value_and_grad(cost, argnums=(0, 1)))
            n_w, n_p = horizon * n_u, n_x + horizon * plant.n_ref
            callback = CostCallback(f"mjx_cost_{horizon}", value_and_grad, n_w, n_p, self.x64)
            w, p = ca.MX.sym("w", n_w), ca.MX.sym("p", n_p)
            settings = self.options.solver_settings()
            if not self.x64:
                settings["ipopt.tol"] = max(self.options.tol, FLOAT32_TOL)
            solver = ca.nlpsol(f"mjx_mpc_{horizon}", "ipopt", {"x": w, "p": p, "f": callback(w, p)},
                               {**settings, "ipopt.hessian_approximation": "limited-memory"})
            lbw, ubw = np.tile(self._low, horizon), np.tile(self._high, horizon)
            self._solvers[horizon] = (solver, lbw, ubw, value_and_grad, callback)
        return self._solvers[horizon]

    def _pack(self, state, actions) -> np.ndarray:
        return np.asarray(actions, float).ravel()
