"""The differential-drive robot: kinematics, collision term, obstacle scenarios, training."""
import casadi as ca
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx import get_plant, list_plants
from transmpc_mjx.closed_loop import distance_to_curve
from transmpc_mjx.controller import Controller
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.evaluation import obstacles as study
from transmpc_mjx.ops import JAX_OPS, casadi_ops
from transmpc_mjx.plants import diffdrive
from transmpc_mjx.training import preset_config, train

ROBOT = get_plant("diffdrive")


def test_registered_with_spec_bounds():
    assert ("diffdrive", "analytic") in list_plants()
    assert ROBOT.dt == pytest.approx(0.1)
    np.testing.assert_allclose(ROBOT.u_high, [0.08, 0.04])
    np.testing.assert_allclose(ROBOT.u_low, [-0.08, -0.04])


def test_kinematics_hand_computed():
    x = jnp.array([1.0, 2.0, np.pi / 2, 0.5, 0.2, 3.0, 4.0, 0.3])
    got = np.asarray(ROBOT.step(x, jnp.array([0.05, -0.02])))
    # px' = px + v cos(phi)/f, py' = py + v sin(phi)/f, phi' = phi + w/f, v' = v + dv, w' = w + dw;
    # the obstacle, static in the world, moves by minus the robot's displacement; r_obs is unchanged.
    np.testing.assert_allclose(got, [1.0, 2.05, np.pi / 2 + 0.02, 0.55, 0.18, 3.0, 3.95, 0.3], atol=1e-6)
    got = np.asarray(ROBOT.step(jnp.array([0.0, 0.0, 0.0, 0.4, 0.0, 2.0, 0.0, 0.2]), jnp.zeros(2)))
    np.testing.assert_allclose(got, [0.04, 0.0, 0.0, 0.4, 0.0, 1.96, 0.0, 0.2], atol=1e-7)


def _cost_with_obstacle_at(rel, radius=0.3):
    x = jnp.array([0.0, 0.0, 0.0, 0.4, 0.0, rel[0], rel[1], radius])
    return diffdrive.collision_cost(x, JAX_OPS)


def test_collision_term_zero_when_clear_and_quadratic_inside():
    pass_distance = diffdrive.R_EGO + 0.3 + diffdrive.R_SAFE
    assert float(_cost_with_obstacle_at((pass_distance + 0.01, 0.0))) == 0.0
    grad = jax.grad(lambda rel: _cost_with_obstacle_at(rel))(jnp.array([pass_distance + 0.01, 0.0]))
    np.testing.assert_array_equal(np.asarray(grad), 0.0)
    intrusion = 0.2
    assert float(_cost_with_obstacle_at((pass_distance - intrusion, 0.0))) == pytest.approx(
        diffdrive.COLLISION_WEIGHT * intrusion**2, rel=1e-4)


def test_collision_gradient_matches_finite_differences_and_is_finite_at_contact():
    with jax.enable_x64(True):
        cost = lambda x: diffdrive.stage_cost(x, jnp.array([0.1, -0.1, 0.05, 0.4]), jnp.array([0.01, -0.02]), JAX_OPS)
        x = jnp.array([0.0, 0.0, 0.1, 0.3, 0.1, 0.5, 0.3, 0.25])
        grad = np.asarray(jax.grad(cost)(x))
        eps = 1e-6
        numeric = [(cost(x.at[i].add(eps)) - cost(x.at[i].add(-eps))) / (2 * eps) for i in range(8)]
        np.testing.assert_allclose(grad, numeric, rtol=1e-6, atol=1e-8)
        assert abs(grad[5]) > 1.0  # the obstacle term is active here
        at_centre = np.asarray(jax.grad(cost)(x.at[5].set(0.0).at[6].set(0.0)))
        assert np.all(np.isfinite(at_centre))


def test_smooth_variant_approaches_the_hinge_and_is_felt_before_the_circle():
    pass_distance = diffdrive.R_EGO + 0.3 + diffdrive.R_SAFE
    x = lambda d: jnp.array([0.0, 0.0, 0.0, 0.4, 0.0, d, 0.0, 0.3])
    hinge = lambda d: float(diffdrive.collision_cost(x(d), JAX_OPS, smoothing=0.0))
    smooth = lambda d, beta=0.3: float(diffdrive.collision_cost(x(d), JAX_OPS, smoothing=beta))
    assert smooth(pass_distance + 0.5) > 0.0 == hinge(pass_distance + 0.5)
    assert smooth(pass_distance - 0.3, beta=1e-3) == pytest.approx(hinge(pass_distance - 0.3), rel=1e-3)
    grad = jax.grad(lambda rel: diffdrive.collision_cost(x(0.0).at[5].set(rel), JAX_OPS, smoothing=0.3))(0.0)
    assert np.isfinite(float(grad))
    ops = casadi_ops()
    with jax.enable_x64(True):
        state = np.array([0.0, 0.0, 0.0, 0.4, 0.0, 1.0, 0.2, 0.3])
        assert float(diffdrive.collision_cost(jnp.asarray(state), JAX_OPS, 0.3)) == pytest.approx(
            float(diffdrive.collision_cost(ca.DM(state), ops, 0.3)), rel=1e-12)


def test_jax_cost_and_dynamics_equal_casadi_in_float64():
    rng = np.random.default_rng(0)
    ops = casadi_ops()
    with jax.enable_x64(True):
        for _ in range(20):
            x = rng.uniform(-1, 1, 8) * [3, 3, 3, 0.5, 0.5, 1.0, 1.0, 0.0] + [0, 0, 0, 0.4, 0, 0, 0, 0.3]
            r, u = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 2) * ROBOT.u_high
            jax_cost = float(ROBOT.stage_cost(jnp.asarray(x), jnp.asarray(r), jnp.asarray(u), JAX_OPS))
            casadi_cost = float(ROBOT.stage_cost(ca.DM(x), ca.DM(r), ca.DM(u), ops))
            assert jax_cost == pytest.approx(casadi_cost, rel=1e-12, abs=1e-14)
            np.testing.assert_allclose(np.asarray(ROBOT.dynamics(jnp.asarray(x), jnp.asarray(u), JAX_OPS)),
                                       np.asarray(ROBOT.dynamics(ca.DM(x), ca.DM(u), ops)).ravel(), rtol=1e-14)


def test_training_distribution_places_obstacles_along_the_path():
    keys = jax.random.split(jax.random.PRNGKey(0), 400)
    tables, x0 = jax.jit(jax.vmap(lambda k: (lambda t: (t, ROBOT.sample_initial_state(k, t)))(
        ROBOT.sample_training_reference(k, 121))))(keys)
    tables, x0 = np.asarray(tables), np.asarray(x0)
    assert 0.3 <= tables[:, :, 3].min() and tables[:, :, 3].max() <= 0.5
    clearance = np.asarray(jax.vmap(lambda x: diffdrive.clearance(x, jnp))(jnp.asarray(x0)))
    assert clearance.min() > 0.3                      # never starts inside a safety circle
    present = clearance < 50
    assert 0.6 < present.mean() < 0.9                  # none ~20 %, plus rejected placements
    centre = x0[present, :2] + x0[present, 5:7]
    to_path = np.hypot(*(centre[:, None, :] - tables[present, :, :2]).transpose(2, 0, 1)).min(axis=1)
    pass_distance = diffdrive.R_EGO + x0[present, 7] + diffdrive.R_SAFE
    assert np.all(to_path <= 1.3 * pass_distance + 0.01)
    assert (to_path < 0.21).mean() > 0.4 and (to_path > pass_distance).mean() > 0.1  # on it and beside it
    assert 0.1 <= x0[:, 7].min() and x0[:, 7].max() <= 0.5


def test_scenarios_are_seeded_and_obstacles_lie_on_the_path():
    a, b, c = study.make_scenarios(6, seed=3), study.make_scenarios(6, seed=3), study.make_scenarios(6, seed=4)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.obstacles, y.obstacles)
        np.testing.assert_array_equal(x.path.rows, y.path.rows)
    assert not all(np.array_equal(x.obstacles, y.obstacles) for x, y in zip(a, c))
    assert {s.name.split("-")[0] for s in a} == {"straight", "curve"}
    for s in a:
        assert 1 <= len(s.obstacles) <= 2 and np.all((s.obstacles[:, 2] >= 0.15) & (s.obstacles[:, 2] <= 0.4))
        assert np.all(distance_to_curve(s.obstacles[:, :2], s.path.curve) <= 0.25 + 1e-9)
        np.testing.assert_allclose(np.hypot(*np.diff(s.path.rows[:, :2], axis=0).T), 0.04, rtol=1e-3)


def test_near_symmetric_stress_scenarios_differ_only_in_offsets():
    default, stress = study.make_scenarios(6, seed=3), study.make_scenarios(6, seed=3, max_offset=0.01)
    for a, b in zip(default, stress):
        np.testing.assert_array_equal(a.path.rows, b.path.rows)
        np.testing.assert_array_equal(a.obstacles[:, 2], b.obstacles[:, 2])
        assert np.all(distance_to_curve(b.obstacles[:, :2], b.path.curve) <= 0.01 + 1e-9)
    assert max(distance_to_curve(a.obstacles[:, :2], a.path.curve).max() for a in default) > 0.05
    with pytest.raises(ValueError, match="max_offset"):
        study.make_scenarios(2, max_offset=-0.1)


def test_world_plant_observes_the_obstacle_of_least_clearance():
    world = study.world_plant(ROBOT, 3)
    x0 = np.array([0.0, 0.0, 0.0, 0.4, 0.0, 0.0, 100.0, 0.0])  # the plant's own obstacle: far away
    s = study.world_state(ROBOT, x0, np.array([[2.0, 0.0, 0.1], [2.5, 0.0, 0.8]]), 3)
    assert len(s) == 8 + 3 * 3 and s[13] > 50 and s[16] == 0.0  # padded with a far stand-in
    x = np.asarray(world.observe(jnp.asarray(s)))
    np.testing.assert_allclose(x[5:], [2.5, 0.0, 0.8], atol=1e-6)  # larger radius, nearer surface
    moved = np.asarray(world.step(jnp.asarray(s), jnp.array([0.05, 0.0])))
    np.testing.assert_allclose(moved[:5], [0.04, 0.0, 0.0, 0.45, 0.0], atol=1e-6)
    np.testing.assert_allclose(moved[8:], s[8:], rtol=1e-7)  # obstacles stay put in the world


@pytest.mark.parametrize("text, message", [
    ("x,y\n1,2\n", "header must be x,y,r"),
    ("x,y,radius\n1,2,0.3\n", "header must be x,y,r"),
    ("x,y,r\n1,2\n", "expected 3 values"),
    ("x,y,r\n1,abc,0.3\n", "not a number"),
    ("x,y,r\n3,nan,0.3\n", "NaN or infinite"),
    ("x,y,r\n3,0,-0.2\n", "negative radius"),
    ("x,y,r\n0.5,0.2,0.3\n", "overlaps the start"),
])
def test_bad_obstacle_files_are_rejected(tmp_path, text, message):
    path_file, obstacle_file = tmp_path / "path.csv", tmp_path / "obstacles.csv"
    path_file.write_text("t,x,y\n0,0,0\n10,4,0\n")
    obstacle_file.write_text(text)
    with pytest.raises(ValueError, match=message):
        study.load_scenario(path_file, obstacle_file)


def test_user_scenario_loads(tmp_path):
    (tmp_path / "path.csv").write_text("t,x,y\n0,0,0\n10,4,0\n")
    (tmp_path / "obstacles.csv").write_text("x,y,r\n2,0.1,0.3\n3.5,-0.2,0.2\n")
    scenario = study.load_scenario(tmp_path / "path.csv", tmp_path / "obstacles.csv")
    assert scenario.obstacles.shape == (2, 3) and len(scenario.path.rows) >= study.N_STEPS + 41
    assert scenario.path.rows[0, 3] == pytest.approx(0.4)
    with pytest.raises(ValueError, match=r"shape \(K, 3\)"):
        study.check_obstacles(np.zeros((2, 2)), scenario.path.rows[0], "list")


@pytest.fixture(scope="module")
def tiny_diffdrive():
    return train(preset_config("tiny", plant="diffdrive", steps=400))


def test_short_training_lowers_the_cost(tiny_diffdrive):
    """On near-path starts: a far start's cost is mostly its initial error, which no 8-step plan
    with bounded increments removes, so there the cost cannot fall by a fifth."""
    policy = tiny_diffdrive.policy

    @jax.jit  # the near-path problems, drawn in one compiled call, not op by op
    def draw(keys):
        tables = jax.vmap(lambda k: ROBOT.sample_training_reference(k, policy.n_max + 1))(keys)
        return tables, jax.vmap(lambda k, t: diffdrive.sample_start(k, t, diffdrive.START_SPREAD_NEAR))(keys, tables)

    tables, states = draw(jax.random.split(jax.random.PRNGKey(42), 128))

    @jax.jit
    def mean_cost(params):
        def cost(x, table):
            actions = policy.apply(params, x, table[1:], policy.n_max)
            return rollout_cost(ROBOT, x, actions, table[1:], policy.n_max)[0]
        return jnp.mean(jax.vmap(cost)(states, tables))

    before = float(mean_cost(jax.jit(policy.init)(jax.random.PRNGKey(0))))
    assert float(mean_cost(tiny_diffdrive.params)) < 0.8 * before


def test_study_runs_learned_policy_batched_like_step_by_step(tiny_diffdrive, tmp_path):
    """The batched study drives as the step-by-step controller does. Not to the bit: these runs
    graze the hinge's kink (l_c near 0), where float32 rounding differences between the batched
    and the single-state programs move the trajectory by about 1e-5 m and the (tiny) effort by up
    to 0.2% after 40 steps."""
    controller = Controller(tiny_diffdrive.policy, tiny_diffdrive.params)
    scenarios = study.make_scenarios(3, seed=0, n_steps=40)
    result = study.run_obstacle_study({"policy": controller, "stepwise": lambda x, r: controller(x, r)},
                                      scenarios=scenarios, n_steps=40, horizon=8, out_dir=tmp_path, n_plots=1)
    batched, stepwise = result["runs"]["policy"], result["runs"]["stepwise"]
    for a, b in zip(batched, stepwise):
        assert a["min_clearance"] == pytest.approx(b["min_clearance"], abs=1e-4)
        assert a["effort"] == pytest.approx(b["effort"], rel=1e-2)
    summary = result["summary"]["policy"]
    assert summary["runs"] == 3 and summary["all_inputs_in_bounds"] and summary["horizon"] == 8
    assert (tmp_path / "obstacles.json").exists() and all(
        (tmp_path / f).name.endswith(".png") for f in result["figures"])
