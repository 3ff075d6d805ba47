"""IPOPT on the MJX model itself (MjxIpoptMPC): optimal on its own model, no worse there than the
analytic IPOPT's plan, the same problem as the analytic IPOPT on the analytic model, an exact
gradient, a warm start that pays, and the analytic solver's input checks and failure handling.

The MJX vehicle is built in float64 (``jax.enable_x64``), where the solver runs in float64 with
IPOPT's default tolerance 1e-8; every controller on it shares one compilation per horizon.
"""
from __future__ import annotations

import casadi as ca
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.mpc import IpoptFailure, IpoptMPC, IpoptOptions, ipopt_for
from transmpc_mjx.mpc.mjx_ipopt import LBFGS_TOL, MjxIpoptMPC, runs_in_float64
from transmpc_mjx.plants import get_plant, resolve
from transmpc_mjx.plants.vehicle import U_WEIGHTS
from transmpc_mjx.references import builtin_path

N = 5
N_PROBLEMS = 3
# Every V here is at least (MU / 2) |U - U*|^2 above its minimum near U*: the input penalty
# sum_i w_j u_ij^2 alone has curvature 2 * min(w), and the tracking terms add a positive
# semi-definite Gauss-Newton part.
MU = 2 * min(U_WEIGHTS)


@pytest.fixture(scope="module")
def analytic():
    return get_plant("vehicle")


@pytest.fixture(scope="module")
def mjx_vehicle():
    with jax.enable_x64(True):
        return get_plant("vehicle", "mjx")


@pytest.fixture(scope="module")
def problems(analytic):
    """States from the training reset distribution beside windows of the sine path, with their N
    reference rows."""
    rows = 10 * N_PROBLEMS + N + 25
    table = analytic.reference_from_path(builtin_path("sine", rows, analytic.dt, 5.0), rows)
    windows = np.stack([table[10 * i: 10 * i + N + 25] for i in range(N_PROBLEMS)])
    keys = jax.random.split(jax.random.PRNGKey(0), N_PROBLEMS)
    states = jax.jit(jax.vmap(analytic.sample_initial_state))(keys, jnp.asarray(windows, jnp.float32))
    return np.asarray(states, float), windows[:, 1:N + 1], table


def central_differences(function, U, h: float = 1e-6) -> np.ndarray:
    """dV/dU of a float64 scalar function by central differences (error ~h^2 |V'''| / 6 plus V's rounding
    through MJX, ~1e-14 V, over h: about 1e-8 for these V ~ 1)."""
    basis = np.eye(U.size).reshape(U.size, *U.shape)
    return np.array([(function(U + h * e) - function(U - h * e)) / (2 * h) for e in basis]).reshape(U.shape)


@pytest.fixture(scope="module")
def own_rollout(mjx_vehicle):
    """``(U, x, R) -> (V, predicted states)`` on the MJX vehicle, compiled apart from the solver
    (float64). The independent gradients below are its central differences: a reverse-mode
    gradient through MJX would cost the test about 30 s more of compilation."""
    with jax.enable_x64(True):
        function = jax.jit(lambda U, x, R: rollout_cost(mjx_vehicle, mjx_vehicle.embed(x), U, R, N))

    def evaluate(U, x, R):
        with jax.enable_x64(True):
            value, states = function(jnp.asarray(U), jnp.asarray(x), jnp.asarray(R))
        return float(value), np.asarray(states)
    return evaluate


@pytest.fixture(scope="module")
def own_cost(own_rollout):
    """``(U, x, R) -> (V, dV/dU)`` from :func:`own_rollout`."""
    def evaluate(U, x, R):
        value = lambda U: own_rollout(U, x, R)[0]
        return value(U), central_differences(value, np.asarray(U, float))
    return evaluate


@pytest.fixture(scope="module")
def solved(mjx_vehicle, analytic, problems, own_cost):
    """Each problem solved by MJX-IPOPT (cold) and by the analytic IPOPT; both plans' V on MJX."""
    states, references, _ = problems
    mjx_ipopt = MjxIpoptMPC(mjx_vehicle, N, IpoptOptions(warm_start=False))
    analytic_ipopt = IpoptMPC(analytic, N, IpoptOptions(warm_start=False))
    rows = []
    for x, R in zip(states, references):
        U, stats = mjx_ipopt.solve(x, R)
        U_analytic = analytic_ipopt(x, R)
        rows.append({"U": U, "stats": stats, "own": own_cost(U, x, R), "U_analytic": U_analytic,
                     "analytic_on_mjx": own_cost(U_analytic, x, R)[0]})
    return mjx_ipopt, rows


def test_ipopt_for_picks_the_plants_own_model(analytic, mjx_vehicle):
    assert type(ipopt_for(analytic, N)) is IpoptMPC
    mpc = ipopt_for(mjx_vehicle, N, IpoptOptions(max_iter=7), name="mjx-ipopt")
    assert type(mpc) is MjxIpoptMPC and mpc.x64 and mpc.name == "mjx-ipopt" and mpc.options.max_iter == 7
    lenient = mpc.with_options(strict=False)
    assert type(lenient) is MjxIpoptMPC and not lenient.options.strict and lenient.options.max_iter == 7


def test_precision_follows_the_plant(analytic):
    """An MJX plant built in float32 cannot run in float64 (its model's arrays are float32); a
    plant stepped on the host (the contact twin) is refused by name."""
    assert not runs_in_float64(get_plant("vehicle", "mjx"))
    assert runs_in_float64(analytic)
    with pytest.raises(ValueError, match="'vehicle': JAX cannot trace its step"):
        ipopt_for(get_plant("vehicle", "contact"), N)


def test_a_named_mjx_plant_plans_in_float64():
    """``resolve`` gives an MJX plant (float32) a float64 twin, and IPOPT plans on it: on the arm
    example, whose float32 gradients keep IPOPT at its iteration limit, it then converges to the
    tight tolerance."""
    arm = resolve("arm")
    assert not runs_in_float64(arm) and runs_in_float64(arm.in_float64())
    assert resolve("vehicle").in_float64 is None  # analytic: already exact
    mpc = ipopt_for(arm, 4, IpoptOptions.tight(1))
    assert mpc.x64 and mpc.tolerance == LBFGS_TOL  # the requested 1e-10 raised to what L-BFGS reaches
    table = arm.reference_from_path(builtin_path("sine", 10, arm.dt), 10)
    mpc(arm.initial_state(table[0]), table[1:5])
    assert mpc.last_stats["success"] and mpc.last_stats["iterations"] < 300


def test_solution_is_first_order_optimal_on_its_own_model(mjx_vehicle, solved):
    """The projected gradient of V (``own_cost``, apart from the solver) vanishes at the plan:
    below 1e-6 (IPOPT's tolerance 1e-8 on the scaled error; measured <= 1e-7, the largest where
    IPOPT stopped at its acceptable level 1e-6)."""
    low, high = np.asarray(mjx_vehicle.u_low), np.asarray(mjx_vehicle.u_high)
    for row in solved[1]:
        U, (_, gradient) = row["U"], row["own"]
        assert row["stats"]["success"] and np.all((U >= low) & (U <= high))
        projected = np.where(((U <= low) & (gradient > 0)) | ((U >= high) & (gradient < 0)), 0.0, gradient)
        assert np.abs(projected).max() < 1e-6


def test_no_worse_than_the_analytic_plan_on_mjx(solved):
    """V_mjx(U_mjx) <= V_mjx(U_analytic) + 1e-9: at a point whose gradient is below g = 1e-6, V
    is within g^2 / (2 MU) = 5e-12 of its local minimum. The analytic IPOPT plans on Ge's discrete
    model, which differs from MJX far more than MJX from the continuous model it integrates (0.14 m
    against 3 mm over 2 s), so the gap is real (measured 0.2-4% of V), and the plans agree as
    quadratic growth about the MJX optimum allows: |U_analytic - U_mjx|^2 <= 2 gap / MU."""
    for row in solved[1]:
        gap = row["analytic_on_mjx"] - row["own"][0]
        assert gap >= -1e-9
        assert np.sum((row["U_analytic"] - row["U"]) ** 2) <= 2 * gap / MU
        assert np.isclose(row["stats"]["objective"], row["own"][0], rtol=1e-12)


def test_same_solution_as_the_analytic_ipopt_on_the_analytic_model(analytic, problems):
    """On a plant with analytic dynamics, single shooting through the callback and CasADi's
    multiple shooting solve one NLP: plans within 1e-5 (both converge to a gradient below 1e-6,
    and |dU| <= |g| / MU = 1e-5)."""
    states, references, _ = problems
    shooting = MjxIpoptMPC(analytic, N, IpoptOptions(warm_start=False))
    multiple = IpoptMPC(analytic, N, IpoptOptions(warm_start=False))
    for x, R in zip(states, references):
        np.testing.assert_allclose(shooting(x, R), multiple(x, R), atol=1e-5, rtol=0)


def test_callback_gradient_matches_central_differences(mjx_vehicle, solved, problems, own_rollout):
    """The reverse sensitivity CasADi gets from the callback (through ``ca.gradient``) equals central
    differences of the callback's own value (to 1e-7, :func:`central_differences`) at random
    plans, and the value is the independent rollout's."""
    mpc, _ = solved
    states, references, _ = problems
    callback = mpc.cost(N)
    w = ca.MX.sym("w", N * 2)
    gradient = ca.Function("g", [w], [ca.gradient(callback(w), w)])
    rng = np.random.default_rng(0)
    for x, R in zip(states[:2], references[:2]):
        callback.pose(x, R)
        U = rng.uniform(mjx_vehicle.u_low, mjx_vehicle.u_high, (N, 2)).ravel()
        central = central_differences(lambda U: float(callback(U)), U)
        np.testing.assert_allclose(np.asarray(gradient(U)).ravel(), central, rtol=1e-6, atol=1e-7)
        assert np.isclose(float(callback(U)), own_rollout(U.reshape(N, 2), x, R)[0], rtol=1e-12)


def test_warm_start_takes_fewer_iterations(mjx_vehicle, problems, own_rollout):
    """Along three closed-loop steps on the MJX plant, starting from the previous plan shifted by
    one step takes fewer IPOPT iterations than starting from zero input (same plans)."""
    _, _, table = problems
    iterations, plans = {}, {}
    for warm in (True, False):
        mpc = MjxIpoptMPC(mjx_vehicle, N, IpoptOptions(warm_start=warm))
        iterations[warm], plans[warm] = [], []
        x = mjx_vehicle.initial_state(table[0]) + [0.0, 0.3, 0.05, 0.0, 0.0, 0.0]
        for k in range(3):
            reference = table[k + 1: k + 1 + N]
            plans[warm].append(mpc(x, reference))
            iterations[warm].append(mpc.last_stats["iterations"])
            x = own_rollout(plans[warm][-1], x, reference)[1][0]  # x_{k+1}: the MJX step of u_k from x_k
    assert iterations[True][0] == iterations[False][0]  # the first solve has no previous plan
    assert sum(iterations[True][1:]) < sum(iterations[False][1:]), iterations
    np.testing.assert_allclose(plans[True], plans[False], atol=1e-4)


def test_failures_are_strict_or_counted(mjx_vehicle, problems):
    states, references, _ = problems
    with pytest.raises(IpoptFailure, match="Maximum_Iterations_Exceeded"):
        MjxIpoptMPC(mjx_vehicle, N, IpoptOptions(max_iter=1))(states[0], references[0])
    lenient = MjxIpoptMPC(mjx_vehicle, N, IpoptOptions(max_iter=1, strict=False))
    actions = lenient(states[0], references[0])
    assert actions.shape == (N, 2) and lenient.n_failures == 1 and len(lenient.solve_times) == 1
    lenient.reset()
    assert lenient.n_failures == 0 and lenient.solve_times == []


@pytest.mark.parametrize("state, reference", [
    (np.zeros(5), np.zeros((N, 4))),                          # state of the wrong length
    (np.zeros(6), np.zeros((N, 3))),                          # reference rows of the wrong width
    (np.zeros(6), np.zeros(4)),                               # reference not a table
    (np.full(6, np.nan), np.zeros((N, 4))),                   # NaN state
    (np.zeros(6), np.full((N, 4), np.inf)),                   # inf reference
    (np.zeros(6), np.zeros((0, 4))),                          # N = 0
    (np.zeros(6), np.zeros((N + 1, 4))),                      # N > N_max
], ids=["state-shape", "reference-width", "reference-ndim", "nan-state", "inf-reference", "n-zero", "n-too-large"])
def test_bad_inputs_get_the_analytic_solvers_errors(analytic, mjx_vehicle, state, reference):
    with pytest.raises(ValueError) as expected:
        IpoptMPC(analytic, N)(state, reference)
    with pytest.raises(ValueError) as got:
        MjxIpoptMPC(mjx_vehicle, N)(state, reference)
    assert str(got.value) == str(expected.value)


def test_the_accuracy_report_states_the_tolerance_ipopt_used():
    """On MJX plants IPOPT raises the study's 1e-10 to its floor; the report must say so."""
    from transmpc_mjx.evaluation.report import accuracy_markdown

    study = {"n_states": 2, "seed": 0, "options": "IpoptOptions(tol=1e-10)", "tolerance": 1e-10, "controllers": {},
             "ipopt": {5: {"tolerance": LBFGS_TOL}}}
    assert "(tolerance used: 1e-08)" in accuracy_markdown(study)
    study["ipopt"][5]["tolerance"] = 1e-10
    assert "tolerance used" not in accuracy_markdown(study)
