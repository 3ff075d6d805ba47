"""MJX plants: agreement with the models they twin, finite-difference gradients, no NaN.

MJX compilation dominates the run time, so each plant compiles one function (batched value,
trajectory and gradient of the N-step cost) and every test reads its results; the slow comparison
of the gradient modes compiles the Jacobian of one control step per mode.
"""
from __future__ import annotations

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # scripts import their _common
from mjx_vs_analytic import ode_rollout, smooth_inputs  # noqa: E402
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.plants import get_plant, list_plants
from transmpc_mjx.plants.mjx_plant import GRADIENTS, MJCF_DIR, through_jacobian
from transmpc_mjx.plants.mjx_robots import make_diffdrive_mjx, make_vehicle_mjx

N_STEPS, N_MATCH, N_SAMPLES = 20, 5, 60  # N_MATCH: the five input sequences of benchmarks/mjx_vs_analytic.py
PLANTS = ("vehicle", "diffdrive")


def problems(plant, key, match_x0, match_actions):
    """A batch of MPC problems: ``N_MATCH`` chosen starts and input sequences (for the model
    comparison), then ``N_SAMPLES`` draws of the training reset distribution with uniform inputs
    in the box; every row with a training reference of ``N_STEPS`` tokens."""
    @jax.jit  # one compiled draw: op by op it takes about 10 s
    def draw(key):
        k_ref, k_x, k_u = jax.random.split(key, 3)
        tables = jax.vmap(lambda k: plant.sample_training_reference(k, N_STEPS + 1))(
            jax.random.split(k_ref, N_MATCH + N_SAMPLES))
        sampled = jax.vmap(plant.sample_initial_state)(jax.random.split(k_x, N_SAMPLES), tables[N_MATCH:])
        uniform = jax.random.uniform(k_u, (N_SAMPLES, N_STEPS, plant.n_u), minval=jnp.asarray(plant.u_low),
                                     maxval=jnp.asarray(plant.u_high))
        return tables, sampled, uniform

    tables, sampled, uniform = draw(key)
    dtype = jnp.result_type(float)
    x0 = jnp.concatenate([jnp.asarray(match_x0, dtype), sampled.astype(dtype)])
    actions = jnp.concatenate([jnp.asarray(match_actions, dtype), uniform.astype(dtype)])
    return x0, actions, tables[:, 1:].astype(dtype)


def cost_and_gradient(plant, gradient: bool):
    """Batched ``((V, xs), dV/d actions)`` of the N-step cost from policy states ``x0`` (the
    gradient is None unless asked for: compiling it takes about four times as long)."""
    def one(x0, actions, reference):
        return rollout_cost(plant, plant.embed(x0), actions, reference, N_STEPS)
    if gradient:
        return jax.jit(jax.vmap(jax.value_and_grad(one, argnums=1, has_aux=True)))
    return jax.jit(jax.vmap(lambda *args: (one(*args), None)))


@pytest.fixture(scope="module", params=PLANTS)
def evaluated(request):
    """Values and trajectories of one batch through MJX, the analytic trajectories, and for the
    vehicle the gradients with directional central differences.

    The vehicle runs in float64 (``jax.enable_x64``) so its gradient can be checked against
    central differences; the robot runs forward only in float32, the training precision (the
    spec-plant training test back-propagates through MJX in float32).
    """
    name = request.param
    analytic = get_plant(name)
    if name == "vehicle":
        match_x0 = np.array([[0.0, 0.0, 0.0, 5.0, 0.0, 0.0]] * N_MATCH)
        match_actions = np.stack([smooth_inputs(seed, 170)[:N_STEPS] for seed in range(N_MATCH)])
    else:
        match_x0 = np.array([[0.0, 0.0, 0.2, 0.4, 0.1, 2.0, 0.5, 0.3]] * N_MATCH)
        match_actions = np.random.default_rng(0).uniform(analytic.u_low, analytic.u_high, (N_MATCH, N_STEPS, 2))
    with jax.enable_x64(name == "vehicle"):
        plant = get_plant(name, "mjx")
        x0, actions, references = problems(analytic, jax.random.PRNGKey(0), match_x0, match_actions)
        function = cost_and_gradient(plant, gradient=name == "vehicle")
        (values, states), grads = function(x0, actions, references)
        analytic_states = jax.vmap(lambda x, a, r: rollout_cost(analytic, x, a, r, N_STEPS)[1])(x0, actions, references)
        result = {"name": name, "x0": np.asarray(x0), "actions": np.asarray(actions), "values": np.asarray(values),
                  "states": np.asarray(states), "analytic": np.asarray(analytic_states)}
        if grads is not None:
            result["grads"] = np.asarray(grads)
        if name == "vehicle":
            result["ode"] = np.stack([ode_rollout(x, a) for x, a in zip(match_x0, match_actions)])
            rng, h, result["directional"] = np.random.default_rng(1), 1e-5, []
            for _ in range(2):
                direction = jnp.asarray(rng.normal(size=actions.shape))
                plus = function(x0, actions + h * direction, references)[0][0]
                minus = function(x0, actions - h * direction, references)[0][0]
                result["directional"].append((np.asarray((plus - minus) / (2 * h)),
                                              np.asarray(jnp.sum(grads * direction, axis=(1, 2)))))
    return result


def test_mjx_plants_are_registered():
    assert {("vehicle", "mjx"), ("diffdrive", "mjx")} <= set(list_plants())


@pytest.mark.parametrize("name", PLANTS)
def test_embed_observe_round_trip(name):
    plant = get_plant(name, "mjx")
    x = plant.sample_initial_state(jax.random.PRNGKey(3), plant.sample_training_reference(jax.random.PRNGKey(4), 30))
    np.testing.assert_allclose(plant.observe(plant.embed(x)), x, rtol=1e-5, atol=1e-5)


def test_no_nan_over_training_distribution(evaluated):
    """Training resets with random box inputs: costs, trajectories (and gradients) all finite."""
    for key in ("values", "states", "grads"):
        assert np.all(np.isfinite(evaluated.get(key, 0.0))), key


def test_mjx_matches_models_over_short_horizons(evaluated):
    """Tolerances, 2 s open loop (20 steps) from 5 m/s / 0.4 m/s:

    vehicle vs the continuous single-track ODE of the same tyre law (RK4, 1 ms): 1 cm and
    0.03 m/s (MuJoCo's first-order implicit step on the stiff lateral dynamics; measured <= 5.3 mm
    and 0.014 m/s); vs Ge's discrete model: 0.25 m and 0.06 m/s (Ge's 0.1 s semi-implicit step
    and its dropped vy*w term; measured <= 0.14 m and 0.045 m/s).
    diffdrive vs the kinematic model: 5 cm and 2e-3 m/s (the servos reach v + dv to ~1e-3 per
    step; the pose follows the arc, not the explicit Euler update).
    """
    mjx_states, analytic_states = evaluated["states"][:N_MATCH], evaluated["analytic"][:N_MATCH]
    position = lambda a, b: np.hypot(a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]).max()
    speeds = lambda a, b: np.abs(a[..., 3:5] - b[..., 3:5]).max()
    if evaluated["name"] == "vehicle":
        ode = evaluated["ode"]
        assert position(mjx_states, ode) < 0.01 and speeds(mjx_states, ode) < 0.03
        assert position(mjx_states, analytic_states) < 0.25 and speeds(mjx_states, analytic_states) < 0.06
    else:
        assert position(mjx_states, analytic_states) < 0.05 and speeds(mjx_states, analytic_states) < 2e-3
        np.testing.assert_allclose(mjx_states[..., 7], analytic_states[..., 7])


@pytest.mark.parametrize("evaluated", ["vehicle"], indirect=True)
def test_vehicle_gradient_matches_central_differences(evaluated):
    """dV/d actions of the 20-step cost through MJX (float64) against central differences
    (h = 1e-5) along random directions, for every problem of the batch: relative error < 1e-6
    (measured ~1e-9). Only the vehicle's fixture computes gradients (compiling them is slow)."""
    for central, analytic in evaluated["directional"]:
        np.testing.assert_allclose(analytic, central, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("evaluated", ["vehicle"], indirect=True)
def test_vehicle_within_3_mm_of_the_single_track_ode(evaluated):
    """The documented accuracy of the MJX vehicle (docs/results.md): over 20 steps from 5 m/s
    under the five smooth input sequences of ``benchmarks/mjx_vs_analytic.py``, its largest
    distance from the continuous single-track ODE (RK4, 1 ms), averaged over the sequences, is
    below 3 mm in float64 (measured 2.8 mm with 10 sub-steps; 8 sub-steps give 3.6 mm)."""
    error = evaluated["states"][:N_MATCH, :, :2] - evaluated["ode"][..., :2]
    assert np.hypot(error[..., 0], error[..., 1]).max(axis=1).mean() < 0.003


def test_through_jacobian_gives_both_derivatives():
    """The forward-mode wrapper on a cheap step (the analytic vehicle): its reverse-mode gradient
    and its forward-mode Jacobian (what planners take) equal plain differentiation's, for the
    state and the input, and the value and tangent its rule returns are the step's."""
    step = get_plant("vehicle").step
    wrapped = through_jacobian(step)
    weights = jnp.arange(1.0, 7.0)
    s0, u0 = jnp.asarray([0.3, -0.2, 0.1, 4.0, 0.2, 0.1]), jnp.asarray([0.4, 0.05])
    directions = (jnp.asarray([1.0, -2.0, 0.5, 0.3, -0.1, 2.0]), jnp.asarray([0.7, -1.5]))
    for got, want in zip(jax.jvp(wrapped, (s0, u0), directions), jax.jvp(step, (s0, u0), directions)):
        np.testing.assert_allclose(got, want, rtol=1e-6)
    want = jax.grad(lambda s, u: weights @ step(s, u), argnums=(0, 1))(s0, u0)
    got = jax.grad(lambda s, u: weights @ wrapped(s, u), argnums=(0, 1))(s0, u0)
    want_forward = jax.jacfwd(step, argnums=(0, 1))(s0, u0)
    got_forward = jax.jacfwd(wrapped, argnums=(0, 1))(s0, u0)
    for g, w in zip(got + got_forward, want + want_forward):
        np.testing.assert_allclose(g, w, rtol=1e-6)


def test_the_contact_study_variants_change_what_they_say():
    """The variants of scripts/contact_gap_factors.py, from 5 m/s: through a 0.5 s turn the MJX
    vehicle as trained on gains speed and with the steering drag loses it; the contact twin
    gains 2.7% less speed than commanded and, with its drive torque sized for the wheels' spin
    too, the commanded 1 m/s within 0.3%; in a 3 s turn its front wheels stand short of the
    command (~70%: the two-point tyre contact's friction couple against the servo), and with
    servos three times as fast, hardly."""
    from transmpc_mjx.plants import contact, mjx_robots

    start, turn, accelerate = [0.0, 0.0, 0.0, 5.0, 0.0, 0.0], [0.0, 0.05], [1.0, 0.0]
    for drag, sign in ((False, 1), (True, -1)):
        model = mjx_robots.vehicle_model(steering_drag=drag)
        step, s = jax.jit(model.step), model.embed(jnp.asarray(start))
        for u in [turn] * 5 + [[0.0, 0.0]] * 5:
            s = step(s, jnp.asarray(u))
        assert sign * (float(model.observe(s)[3]) - 5.0) > 0.005
    for spin, gained in ((False, 0.9725), (True, 1.0)):
        model = contact.vehicle_model(drive_spin_inertia=spin)
        s = model.embed(np.asarray(start))
        for _ in range(10):
            s = model.step(s, np.asarray(accelerate))
        assert float(model.observe(s)[3]) - 5.0 == pytest.approx(gained, abs=0.003)
    for bandwidth, (low, high) in ((1.0, (0.65, 0.75)), (3.0, (0.94, 1.0))):
        model = contact.vehicle_model(steering_bandwidth=bandwidth)
        s = model.embed(np.asarray(start))
        for _ in range(30):
            s = model.step(s, np.asarray(turn))
        mj_model = model.info["model"]
        wheel = s[mj_model.jnt_qposadr[mj_model.joint("steer_fl").id]]
        assert low < wheel / turn[1] < high


def test_the_wheel_frame_tyre_steers_as_the_law_to_first_order_and_slows_the_car_in_a_turn():
    """``tyre_frame="wheel"`` turns the front tyre's force with the wheel. Over one step at 0.02 rad
    it moves vy and the yaw rate as the documented law does to first order in delta (a wrong sign
    of the turned gear would steer the other way); in a 3 s turn at 5 m/s and 0.1 rad the law's
    car gains ~0.15 m/s (the vy * w term without the force's -F_yf sin delta), the wheel-frame car
    loses ~0.04 (Ge's model: unchanged speed) and yaws within 4% of the law."""
    from transmpc_mjx.plants import mjx_robots

    law, wheel = mjx_robots.vehicle_model(), mjx_robots.vehicle_model(tyre_frame="wheel")
    law_step, wheel_step = jax.jit(law.step), jax.jit(wheel.step)
    s = law.embed(jnp.asarray([0.0, 0.0, 0.0, 5.0, 0.1, 0.02]))
    nudge = jnp.asarray([0.0, 0.02])
    changes = [np.asarray(law.observe(step(s, nudge)) - law.observe(s))[4:] for step in (law_step, wheel_step)]
    np.testing.assert_allclose(changes[1], changes[0], rtol=0.03)
    turn = jnp.asarray([0.0, 0.1])
    ends = {}
    for name, step in (("law", law_step), ("wheel", wheel_step)):
        state = law.embed(jnp.asarray([0.0, 0.0, 0.0, 5.0, 0.0, 0.0]))
        for _ in range(30):
            state = step(state, turn)
        ends[name] = np.asarray(law.observe(state))
    assert 0.1 < ends["law"][3] - 5.0 < 0.2 and -0.08 < ends["wheel"][3] - 5.0 < -0.01
    assert ends["wheel"][5] == pytest.approx(ends["law"][5], rel=0.04)
    with pytest.raises(ValueError, match="tyre_frame"):
        mjx_robots.vehicle_model(tyre_frame="wheels")


@pytest.mark.parametrize("variant", [
    pytest.param({}, id="law"),  # the study variants compile their own steps: slow
    pytest.param({"tyre_frame": "wheel"}, id="wheel-frame", marks=pytest.mark.slow),
    pytest.param({"steering_drag": True}, id="steering-drag", marks=pytest.mark.slow)])
def test_randomised_steering_is_a_gain_on_the_command_and_nominal_where_embedded(variant):
    """With ``steering_gain_range`` the MJX vehicle carries its episode's steering gain g in s:
    one step with g is the same variant's nominal step under the command g * delta (to float32
    rounding: in the tyre law, the wheel-frame gear and the drag alike), ``embed`` gives g = 1
    (evaluation drives the nominal car), and ``randomize`` draws g inside the range, differently per key."""
    from transmpc_mjx.plants import mjx_robots

    nominal = mjx_robots.vehicle_model(**variant)
    randomised = mjx_robots.vehicle_model(steering_gain_range=(0.6, 1.0), **variant)
    x0 = jnp.asarray([0.3, -0.2, 0.1, 5.0, 0.1, 0.05])
    s0 = randomised.embed(x0)
    assert s0.shape == (7,) and float(s0[6]) == 1.0
    assert randomised.info["steering_gain_range"] == [0.6, 1.0] and nominal.randomize is None
    gains = jax.vmap(lambda k: randomised.randomize(k, s0)[6])(jax.random.split(jax.random.PRNGKey(0), 64))
    assert 0.6 <= float(gains.min()) < 0.65 and 0.95 < float(gains.max()) <= 1.0
    step, nominal_step = jax.jit(randomised.step), jax.jit(nominal.step)
    u = jnp.asarray([0.5, 0.2])
    s_slow = s0.at[6].set(0.7)
    np.testing.assert_allclose(randomised.observe(step(s_slow, u)), nominal.observe(nominal_step(nominal.embed(x0),
                               u * jnp.asarray([1.0, 0.7]))), rtol=1e-5, atol=1e-6)
    turned = [float(randomised.observe(step(s, u))[5]) for s in (s0, s_slow)]
    assert turned[1] < turned[0]  # less steering, less yaw rate
    assert float(step(s_slow, u)[6]) == pytest.approx(0.7)  # the gain rides along unchanged
    with pytest.raises(ValueError, match="steering_gain_range"):
        mjx_robots.vehicle_model(steering_gain_range=(1.0, 0.5))


@pytest.mark.parametrize("make, x0", [
    pytest.param(make_vehicle_mjx, [0.3, -0.2, 0.1, 4.0, 0.2, 0.1], id="vehicle"),  # the GPU default's check in CI
    pytest.param(make_diffdrive_mjx, [0.3, -0.2, 0.1, 0.5, 0.3, 2.0, 0.4, 0.3], id="diffdrive", marks=pytest.mark.slow)])
def test_gradient_modes_agree(make, x0):
    """Every ``make_step`` gradient mode gives the same Jacobian of one MJX control step (float64,
    to 1e-9 relative), in reverse mode and, for ``forward``, in forward mode too: they differ in
    what is stored and recomputed, not in the derivative. The
    robot's wheel law reads the step's start state and its state carries the obstacle. One
    compile per mode (about 40 s per robot on 2 idle cores): the robot's case is slow. Each MJX
    model records the mode it was built with."""
    with jax.enable_x64(True):
        plants = {mode: make(gradient=mode) for mode in GRADIENTS}
        assert {mode: plant.model.info["gradient"] for mode, plant in plants.items()} == {m: m for m in GRADIENTS}
        s0 = plants["remat"].embed(jnp.asarray(x0))
        u0 = jnp.asarray([0.4, 0.05])
        jacobians = {mode: jax.jit(jax.jacrev(plant.step, argnums=(0, 1)))(s0, u0) for mode, plant in plants.items()}
        # planners (IPOPT on the MJX model, refinement) take forward-mode derivatives, also of the GPU's default
        jacobians["forward, jacfwd"] = jax.jit(jax.jacfwd(plants["forward"].step, argnums=(0, 1)))(s0, u0)
    for mode, jacobian in jacobians.items():
        for got, want in zip(jacobian, jacobians["remat"]):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max(), err_msg=mode)


@pytest.mark.parametrize("xml", ["vehicle.xml", "diffdrive.xml"])
def test_training_models_give_the_constraint_solver_nothing(xml):
    """No contacts, joint limits, equalities or friction loss in the training MJCF: MJX then
    skips collision, constraint assembly and the solver (whose iterations reverse mode could not
    differentiate), so ``disableflags`` have nothing left to remove there."""
    model = mujoco.MjModel.from_xml_path(str(MJCF_DIR / xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0 and data.nefc == 0
