"""diffdrive-smooth (the smooth variant), the obstacle study on it, and `python -m eval obstacles`."""
import importlib.util
import json
from pathlib import Path

import casadi as ca
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from transmpc_mjx.cli.eval import main as eval_main
from transmpc_mjx import get_plant, list_plants, load_controller
from transmpc_mjx.closed_loop import distance_to_curve
from transmpc_mjx.cost import rollout_cost
from transmpc_mjx.evaluation import obstacles as study
from transmpc_mjx.evaluation.summary import closed_loop_summary
from transmpc_mjx.mpc import IpoptMPC
from transmpc_mjx.ops import JAX_OPS, casadi_ops
from transmpc_mjx.plants import diffdrive
from transmpc_mjx.training import preset_config, train

HINGE, SMOOTH = get_plant("diffdrive"), get_plant("diffdrive-smooth")
ROOT = Path(__file__).resolve().parents[1]


def test_both_variants_registered_on_both_backends():
    assert {("diffdrive", "analytic"), ("diffdrive", "mjx"), ("diffdrive-smooth", "analytic"),
            ("diffdrive-smooth", "mjx")} <= set(list_plants())
    assert SMOOTH.name == "diffdrive-smooth" and SMOOTH.extra["smoothing"] == 0.3
    assert SMOOTH.extra["heading_weight"] == 0.05 and HINGE.extra["smoothing"] == 0.0
    with pytest.raises(ValueError, match="unknown diffdrive variant"):
        diffdrive.make_diffdrive("diffdrive-soft")


def test_variants_differ_only_in_heading_weight_and_collision_term():
    x = jnp.array([0.0, 0.0, 0.3, 0.4, 0.1, 1.5, 0.2, 0.3])  # obstacle well outside the safety circle
    r, u = jnp.array([0.04, 0.0, 0.0, 0.4]), jnp.array([0.01, -0.01])
    heading = (x[2] - r[2]) ** 2
    beta = 0.3
    l_c = float(diffdrive.clearance(x, JAX_OPS))
    smooth_penalty = diffdrive.COLLISION_WEIGHT * (0.5 * (l_c - np.sqrt(l_c**2 + 4 * beta**2))) ** 2
    assert l_c > 0 and float(diffdrive.collision_cost(x, JAX_OPS)) == 0.0
    difference = float(SMOOTH.jax_cost(x, r, u) - HINGE.jax_cost(x, r, u))
    assert difference == pytest.approx((0.05 - 0.5) * float(heading) + smooth_penalty, rel=1e-4)
    np.testing.assert_array_equal(np.asarray(SMOOTH.step(x, u)), np.asarray(HINGE.step(x, u)))


def test_smooth_cost_gradient_matches_finite_differences_and_casadi():
    ops = casadi_ops()
    with jax.enable_x64(True):
        r, u = jnp.array([0.1, -0.1, 0.05, 0.4]), jnp.array([0.01, -0.02])
        cost = lambda x: SMOOTH.stage_cost(x, r, u, JAX_OPS)
        for x in (jnp.array([0.0, 0.0, 0.1, 0.3, 0.1, 0.5, 0.3, 0.25]),    # inside the safety circle
                  jnp.array([0.0, 0.0, 0.1, 0.3, 0.1, 1.4, -0.6, 0.25])):  # outside: only the smooth term acts
            grad = np.asarray(jax.grad(cost)(x))
            eps = 1e-6
            numeric = [(cost(x.at[i].add(eps)) - cost(x.at[i].add(-eps))) / (2 * eps) for i in range(8)]
            np.testing.assert_allclose(grad, numeric, rtol=1e-6, atol=1e-8)
            assert abs(grad[5]) > 1e-3  # the obstacle pulls even outside the circle
            assert float(cost(x)) == pytest.approx(float(SMOOTH.stage_cost(ca.DM(np.asarray(x)), ca.DM(np.asarray(r)),
                                                                           ca.DM(np.asarray(u)), ops)), rel=1e-12)


def test_mjx_twin_carries_the_variant_cost():
    twin = get_plant("diffdrive-smooth", "mjx")
    assert twin.name == "diffdrive-smooth" and twin.dynamics_kind == "mjx"
    x = jnp.array([0.0, 0.0, 0.3, 0.4, 0.1, 1.5, 0.2, 0.3])
    r, u = jnp.array([0.04, 0.0, 0.0, 0.4]), jnp.array([0.01, -0.01])
    assert float(twin.jax_cost(x, r, u)) == float(SMOOTH.jax_cost(x, r, u))
    assert get_plant("diffdrive", "mjx").name == "diffdrive"


def test_study_refuses_to_compare_controllers_of_different_costs():
    assert study.study_plant({"ipopt": IpoptMPC(SMOOTH, 5)}).name == "diffdrive-smooth"
    assert study.study_plant({}).name == "diffdrive"
    with pytest.raises(ValueError, match="costs differ"):
        study.study_plant({"ipopt": IpoptMPC(HINGE, 5)}, "diffdrive-smooth")
    with pytest.raises(ValueError, match="no obstacle task"):
        study.study_plant({}, "vehicle")


@pytest.mark.parametrize("obstacles, message", [
    ([[3.0, np.nan, 0.3]], "NaN or infinite"),
    ([[3.0, 0.0, np.inf]], "NaN or infinite"),
    ([[3.0, 0.0, -0.1]], "negative radius"),
    ([[0.3, 0.0, 0.2]], "overlaps the start"),
    ([[3.0, 0.0]], r"shape \(K, 3\)"),
])
def test_bad_obstacle_lists_are_rejected(obstacles, message):
    with pytest.raises(ValueError, match=message):
        study.check_obstacles(np.array(obstacles), np.array([0.0, 0.0, 0.0, 0.4]), "list")


def test_scenarios_differ_per_index_and_obstacles_lie_ahead():
    scenarios = study.make_scenarios(8, seed=0)
    assert len({tuple(s.obstacles[0]) for s in scenarios}) == 8
    for s in scenarios:
        arc_start = np.hypot(*(s.obstacles[:, :2] - s.path.rows[0, :2]).T)
        assert np.all(arc_start > 1.7)  # placed from 2 m of arc length on (within 0.25 m of the path)
    for s in study.make_scenarios(2, seed=0, n_steps=30, n_rows=51):  # a 1.2 m run: the path still reaches it
        assert np.all(distance_to_curve(s.obstacles[:, :2], s.path.curve) <= 0.25 + 1e-9)


@pytest.fixture(scope="module")
def tiny_smooth(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "dd-smooth-tiny"
    result = train(preset_config("tiny", plant="diffdrive-smooth"), out)
    return out, result


def test_short_smooth_training_closes_most_of_the_gap_to_ipopt(tiny_smooth):
    """Much of the smooth variant's V is out of any controller's reach (start errors of 0.3 m, the
    far-field obstacle term), so the test measures the reducible part: the trained policy must close
    at least half of the gap between the untrained policy and IPOPT's optimum on training states."""
    out, result = tiny_smooth
    policy = result.policy
    keys = jax.random.split(jax.random.PRNGKey(7), 24)
    tables = jax.jit(jax.vmap(lambda k: SMOOTH.sample_training_reference(k, policy.n_max + 1)))(keys)
    states = jax.jit(jax.vmap(SMOOTH.sample_initial_state))(keys, tables)
    cost = jax.jit(lambda x, t, actions: rollout_cost(SMOOTH, x, actions, t[1:], policy.n_max)[0])
    apply = jax.jit(lambda params, x, t: policy.apply(params, x, t[1:], policy.n_max))
    mean_cost = lambda act: float(np.mean([cost(x, t, act(x, t)) for x, t in zip(states, tables)]))
    ipopt = IpoptMPC(SMOOTH, policy.n_max)
    optimum = mean_cost(lambda x, t: jnp.asarray(ipopt(np.asarray(x, float), np.asarray(t[1:], float)), jnp.float32))
    initial = jax.jit(policy.init)(jax.random.PRNGKey(0))
    untrained = mean_cost(lambda x, t: apply(initial, x, t))
    trained = mean_cost(lambda x, t: apply(result.params, x, t))
    assert trained < untrained - 0.5 * (untrained - optimum)
    controller = load_controller(out)
    assert controller.plant.name == "diffdrive-smooth" and controller.plant.extra["smoothing"] == 0.3


def test_training_summary_reports_obstacle_metrics(tiny_smooth):
    _, result = tiny_smooth
    lines = closed_loop_summary(result.policy, result.params)
    assert lines[0].startswith("obstacle scenarios (diffdrive-smooth")
    assert "collision runs" in lines[1] and "/10" in lines[1] and "returned" in lines[2]


def test_eval_obstacles_cli_end_to_end(tiny_smooth, tmp_path, capsys):
    out, _ = tiny_smooth
    (tmp_path / "path.csv").write_text("t,x,y\n0,0,0\n10,4,0\n")
    (tmp_path / "obstacles.csv").write_text("x,y,r\n2,0.1,0.3\n")
    report = tmp_path / "report"
    code = eval_main(["obstacles", "--checkpoint", str(out), "--ipopt", "--starts", "2", "--scenarios", "2",
                      "--max-offset", "0.01", "--steps", "30", "--horizon", "8", "--plots", "1", "--paths", str(tmp_path / "path.csv"),
                      "--obstacles", str(tmp_path / "obstacles.csv"), "--out", str(report)])
    assert code == 0, capsys.readouterr().err
    result = json.loads((report / "obstacles.json").read_text())
    assert result["plant"] == "diffdrive-smooth" and len(result["scenarios"]) == 3
    assert result["scenarios"][2]["obstacles"] == [[2.0, 0.1, 0.3]]
    assert set(result["summary"]) == {out.name, "ipopt"}
    for name, summary in result["summary"].items():
        assert summary["runs"] == 3 and summary["horizon"] == 8 and summary["all_inputs_in_bounds"]
        assert summary["collision_runs"] == sum(r["collided"] for r in result["runs"][name])
    assert all(r["solver_failures"] == 0 for r in result["runs"]["ipopt"])
    assert result["summary"]["ipopt"]["ipopt_options"]["n_starts"] == 2
    seeded = study.make_scenarios(2, 0, 30, max_offset=0.01)
    for scenario, recorded in zip(seeded, result["scenarios"]):  # the stress set: obstacles within 1 cm
        np.testing.assert_allclose(recorded["obstacles"], scenario.obstacles)
        assert np.all(distance_to_curve(scenario.obstacles[:, :2], scenario.path.curve) <= 0.01 + 1e-9)
    markdown = (report / "obstacles.md").read_text()
    assert "| ipopt | 8 |" in markdown and f"| {out.name} | 8 |" in markdown
    assert len(result["figures"]) == 1 and Path(result["figures"][0]).stat().st_size > 10_000


def test_eval_obstacles_cli_rejects_bad_input_clearly(tiny_smooth, tmp_path, capsys):
    out, _ = tiny_smooth
    (tmp_path / "path.csv").write_text("t,x,y\n0,0,0\n10,4,0\n")
    (tmp_path / "bad.csv").write_text("x,y,radius\n2,0.1,0.3\n")
    base = ["obstacles", "--checkpoint", str(out), "--out", str(tmp_path / "r"), "--paths", str(tmp_path / "path.csv")]
    assert eval_main(base + ["--obstacles", str(tmp_path / "bad.csv")]) == 2
    assert "header must be x,y,r" in capsys.readouterr().err
    assert eval_main(base) == 2
    assert "--paths and --obstacles pair up" in capsys.readouterr().err
    assert eval_main(["obstacles", "--checkpoint", str(out), "--plant", "diffdrive", "--out", str(tmp_path / "r")]) == 2
    assert "costs differ" in capsys.readouterr().err
    assert eval_main(["obstacles", "--checkpoint", str(out), "--plant", "diffdrive-smooth-rubber", "--out", str(tmp_path / "r")]) == 2
    assert "diffdrive-smooth-rubber" in capsys.readouterr().err


def test_animation_scene_holds_obstacles_and_safety_circles():
    spec = importlib.util.spec_from_file_location("animate_diffdrive", ROOT / "scripts" / "animate_diffdrive.py")
    animate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(animate)
    scenario = study.make_scenarios(1, seed=0)[0]
    model = animate.build_scene(scenario)
    for i, (ox, oy, r) in enumerate(scenario.obstacles):
        np.testing.assert_allclose(model.geom(f"obstacle_{i}").size[0], r)
        np.testing.assert_allclose(model.geom(f"safety_{i}").size[0], r + diffdrive.R_SAFE)
        np.testing.assert_allclose(model.geom(f"safety_{i}").pos[:2], [ox, oy])


def test_obstacle_study_drives_the_twins_like_the_kinematic_model(tiny_smooth):
    """The study's world plant wraps the MJX and contact twins as it wraps the analytic model: a
    controller that holds its speed drives 30 steps towards an obstacle on the path the same way in
    all three (5 cm, the MJX-against-model tolerance of tests/test_mjx_plant.py; the rolling
    contact twin 10 cm) and observes the same obstacle; a learned controller runs on the contact
    twin step by step."""
    from transmpc_mjx.plants.contact import contact_twin

    scenario = study.make_scenarios(1, seed=0, n_steps=30)[0]
    hold = lambda x, reference: np.zeros((1, 2))
    simulators = {"analytic": SMOOTH, "mjx": get_plant("diffdrive-smooth", "mjx"),
                  "contact": contact_twin("diffdrive-smooth-contact")[0]}
    runs = {kind: study.run_obstacle_study({"hold": hold, "learned": load_controller(tiny_smooth[0])}, horizon=5,
                                           n_steps=30, scenarios=[scenario], plant="diffdrive-smooth",
                                           keep_trajectories=True, simulator=simulator)
            for kind, simulator in simulators.items()}
    kinematic = runs["analytic"]["trajectories"]["hold"][0].states
    assert np.hypot(*(kinematic[-1, :2] - kinematic[0, :2])) > 1.0  # it drove 1.2 m
    for kind, tolerance in (("mjx", 0.05), ("contact", 0.1)):
        assert runs[kind]["simulated_on"] == kind
        states = runs[kind]["trajectories"]["hold"][0].states
        np.testing.assert_allclose(states[:, :2], kinematic[:, :2], atol=tolerance)
        np.testing.assert_allclose(states[:, 5:], kinematic[:, 5:], atol=tolerance)
        assert np.all(np.isfinite(runs[kind]["trajectories"]["learned"][0].states))
    with pytest.raises(ValueError, match="not a twin"):
        study.run_obstacle_study({"hold": hold}, horizon=1, n_steps=30, scenarios=[scenario],
                                 plant="diffdrive-smooth", simulator=get_plant("diffdrive", "mjx"))
