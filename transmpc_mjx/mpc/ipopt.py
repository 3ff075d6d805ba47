"""IPOPT MPC through CasADi: the reference controller every learned policy is judged against.

The NLP is built from the plant's own ``dynamics`` and ``stage_cost`` evaluated with
:func:`transmpc_mjx.ops.casadi_ops`, so IPOPT solves exactly the problem the policy is trained on
(docs/problem.md#cost-and-horizon): multiple shooting over w = [u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N], the input box as
variable bounds, x_{i+1} = f(x_i, u_i) as equality constraints, and
V = sum_i l(x_{i+1}, r_{t+i+1}, u_i). One solver per horizon is built on first use and cached.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from transmpc_mjx.controller import check_inputs
from transmpc_mjx.ops import casadi_ops
from transmpc_mjx.plants.base import Plant


class IpoptFailure(RuntimeError):
    """IPOPT did not converge; ``stats`` holds its status, iterations and time."""

    def __init__(self, stats: dict):
        super().__init__(f"IPOPT failed at N = {stats['horizon']}: {stats['status']} "
                         f"after {stats['iterations']} iterations")
        self.stats = stats


@dataclass(frozen=True)
class IpoptOptions:
    """Solver settings (all of them enter the accuracy cache key).

    Attributes:
      tol: IPOPT's convergence tolerance (``tight()`` for the accuracy study).
      max_iter: iteration limit.
      n_starts: initial guesses tried per solve; the feasible optimum of least cost is kept.
        The first guess is the warm start (or zero input), the others are uniform draws in the box.
      seed: seed of the random initial guesses.
      warm_start: start from the previous solution shifted by one step.
      strict: raise :class:`IpoptFailure` on failure; if False, return the last iterate and count
        the failure in ``n_failures`` (closed loop, where the failure must show in the metrics).
    """

    tol: float = 1e-8
    max_iter: int = 1000
    n_starts: int = 1
    seed: int = 0
    warm_start: bool = True
    strict: bool = True

    @classmethod
    def tight(cls, n_starts: int = 4) -> "IpoptOptions":
        """Settings for reference optima: tight tolerance, several cold starts."""
        return cls(tol=1e-10, n_starts=n_starts, warm_start=False)

    def solver_settings(self) -> dict:
        # honor_original_bounds: IPOPT relaxes bounds by 1e-8 internally; the returned actions must lie in the box
        return {"ipopt.tol": self.tol, "ipopt.max_iter": self.max_iter, "ipopt.print_level": 0,
                "ipopt.linear_solver": "mumps", "ipopt.honor_original_bounds": "yes", "ipopt.sb": "yes",
                "print_time": False}


def symbolic_model(plant: Plant):
    """CasADi functions ``f(x, u) -> x_next`` and ``l(x_next, r, u)`` from the plant's single source."""
    import casadi as ca

    if plant.dynamics is None:
        raise ValueError(f"plant {plant.name!r} has no analytic dynamics: IPOPT needs a model it can differentiate")
    ops = casadi_ops()
    x, u, r = ca.SX.sym("x", plant.n_x), ca.SX.sym("u", plant.n_u), ca.SX.sym("r", plant.n_ref)
    f = ca.Function("f", [x, u], [plant.dynamics(x, u, ops)], ["x", "u"], ["x_next"])
    l = ca.Function("l", [x, r, u], [plant.stage_cost(x, r, u, ops)], ["x_next", "r", "u"], ["l"])
    return f, l


def horizon_cost(plant: Plant, horizon: int):
    """CasADi function ``V(x0, U (N, n_u), R (N, n_ref))`` (single shooting, for checks)."""
    import casadi as ca

    f, l = symbolic_model(plant)
    x0 = ca.SX.sym("x0", plant.n_x)
    U, R = ca.SX.sym("U", horizon, plant.n_u), ca.SX.sym("R", horizon, plant.n_ref)
    x, V = x0, 0
    for i in range(horizon):
        x = f(x, U[i, :].T)
        V += l(x, R[i, :].T, U[i, :].T)
    return ca.Function("V", [x0, U, R], [V], ["x0", "U", "R"], ["V"])


class IpoptMPC:
    """MPC by IPOPT with the controller call ``mpc(state, reference[N rows]) -> (N, n_u)``.

    ``last_stats`` describes the last call (status, success, iterations, solve time, objective);
    ``solve_times`` and ``n_failures`` cover the calls since :meth:`reset`. Subclasses pose the
    NLP differently (:class:`transmpc_mjx.mpc.mjx_ipopt.MjxIpoptMPC`) by overriding
    :meth:`_prepare`, :meth:`_solver`, :meth:`_parameters` and :meth:`_pack`; warm start, guesses and failure handling
    are shared.
    """

    def __init__(self, plant: Plant, n_max: int, options: IpoptOptions = IpoptOptions(), name: str = "ipopt"):
        self.plant, self.n_max, self.options, self.name = plant, n_max, options, name
        self._solvers: dict = {}
        self._low, self._high = np.asarray(plant.u_low, float), np.asarray(plant.u_high, float)
        self._prepare()
        self.reset()

    def _prepare(self) -> None:
        """Build what every horizon's NLP shares (here the CasADi model; raises if there is none)."""
        self._f, self._l = symbolic_model(self.plant)

    @property
    def tolerance(self) -> float:
        """The optimality tolerance its solvers use (``options.tol`` here)."""
        return self.options.tol

    def with_options(self, **changes) -> "IpoptMPC":
        """A fresh controller of the same kind and plant with some options replaced (``strict=False``)."""
        return type(self)(self.plant, self.n_max, replace(self.options, **changes), name=self.name)

    def reset(self) -> None:
        """Forget the warm start and the counters (call between independent runs)."""
        self._previous = None
        self.last_stats: dict | None = None
        self.solve_times: list[float] = []
        self.n_failures = 0

    # ------------------------------------------------------------------ NLP
    def _solver(self, horizon: int):
        """The cached IPOPT solver of horizon N (parameters p = [state, reference rows]), its
        variable bounds and an N-step rollout."""
        if horizon not in self._solvers:
            import casadi as ca

            n_x, n_u, n_ref = self.plant.n_x, self.plant.n_u, self.plant.n_ref
            w = ca.SX.sym("w", horizon * (n_u + n_x))
            p = ca.SX.sym("p", n_x + horizon * n_ref)
            x, cost, gaps = p[:n_x], 0, []
            for i, (u, x_next) in enumerate(self._split(w, horizon)):
                r = p[n_x + i * n_ref: n_x + (i + 1) * n_ref]
                cost += self._l(x_next, r, u)
                gaps.append(x_next - self._f(x, u))
                x = x_next
            nlp = {"x": w, "p": p, "f": cost, "g": ca.vertcat(*gaps)}
            solver = ca.nlpsol(f"mpc_{horizon}", "ipopt", nlp, {"expand": True, **self.options.solver_settings()})
            free = np.full(n_x, np.inf)
            lbw = np.tile(np.concatenate([self._low, -free]), horizon)
            ubw = np.tile(np.concatenate([self._high, free]), horizon)
            self._solvers[horizon] = (solver, lbw, ubw, self._f.mapaccum(horizon))
        return self._solvers[horizon]

    def _split(self, w, horizon: int):
        """(u_i, x_{i+1}) pairs of a decision vector."""
        n_x, n_u = self.plant.n_x, self.plant.n_u
        stride = n_u + n_x
        return [(w[i * stride: i * stride + n_u], w[i * stride + n_u: (i + 1) * stride]) for i in range(horizon)]

    def _pack(self, state, actions) -> np.ndarray:
        """Decision vector of an action sequence with its simulated states (a consistent guess)."""
        rollout = self._solver(len(actions))[3]
        states = np.asarray(rollout(state, actions.T), float).T
        return np.concatenate([actions, states], axis=1).ravel()

    def _parameters(self, state, reference) -> np.ndarray:
        """The NLP's parameter vector of one problem."""
        return np.concatenate([state, reference.ravel()])

    def _guesses(self, state, horizon: int) -> list[np.ndarray]:
        """Initial guesses: the previous actions shifted by one step (else zero input), then random
        draws in the box; states are always simulated from the current state, so guesses are feasible."""
        first = np.zeros((horizon, self.plant.n_u))
        if self.options.warm_start and self._previous is not None:
            previous = self._previous
            shifted = np.concatenate([previous[1:], previous[-1:]], axis=0)
            first = np.concatenate([shifted, np.repeat(shifted[-1:], max(horizon - len(shifted), 0), axis=0)])[:horizon]
        first = np.clip(first, self._low, self._high)
        rng = np.random.default_rng(self.options.seed)  # the same guesses for every call: order-independent
        random = [rng.uniform(self._low, self._high, (horizon, self.plant.n_u))
                  for _ in range(self.options.n_starts - 1)]
        return [self._pack(state, u) for u in [first, *random]]

    # ------------------------------------------------------------------ call
    def solve(self, state, reference) -> tuple[np.ndarray, dict]:
        """Optimal actions (N, n_u) and the solve statistics, without raising on failure."""
        state, reference = check_inputs(state, reference, self.plant.n_x, self.plant.n_ref, self.n_max)
        horizon = len(reference)
        solver, lbw, ubw = self._solver(horizon)[:3]
        p = self._parameters(state, reference)
        best, iterations, start = None, 0, time.perf_counter()
        for w0 in self._guesses(state, horizon):
            sol = solver(x0=w0, p=p, lbx=lbw, ubx=ubw, lbg=0, ubg=0)
            stats = solver.stats()
            iterations += int(stats["iter_count"])
            candidate = (bool(stats["success"]), float(sol["f"]), stats["return_status"], sol["x"])
            if best is None or (candidate[0], -candidate[1]) > (best[0], -best[1]):
                best = candidate
        success, objective, status, w = best
        actions = np.asarray(w, float).ravel().reshape(horizon, -1)[:, :self.plant.n_u]
        return actions, {"horizon": horizon, "status": status, "success": success, "iterations": iterations,
                         "solve_time": time.perf_counter() - start, "objective": objective}

    def __call__(self, state, reference) -> np.ndarray:
        actions, stats = self.solve(state, reference)
        self.last_stats = stats
        self.solve_times.append(stats["solve_time"])
        if not stats["success"]:
            self.n_failures += 1
            if self.options.strict:
                self._previous = None
                raise IpoptFailure(stats)
        self._previous = actions
        return actions
