"""Plant spec files: the example robots load, their state maps, action maps, costs, references and
features do what docs/spec-format.md says (checked against MuJoCo itself where it can be), and
each robot trains end to end through the train CLI. Malformed specs: tests/test_spec_errors.py."""
from __future__ import annotations

import json
import shutil

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from transmpc_mjx import load_controller, references
from transmpc_mjx.closed_loop import distance_to_curve
from transmpc_mjx.evaluation.closed_loop_study import reference_runs
from transmpc_mjx.evaluation.obstacles.metrics import clearances
from transmpc_mjx.evaluation.obstacles.scenarios import make_scenarios
from transmpc_mjx.evaluation.obstacles.simulation import world_plant, world_state
from transmpc_mjx.plants import get_plant
from transmpc_mjx.plants.mjx_plant import MJCF_DIR, default_gradient
from transmpc_mjx.plants.spec import load_spec_plant
from transmpc_mjx.references import resolve_path

EXAMPLES = MJCF_DIR / "examples"
PLANAR_BASE = '<joint name="x" type="slide" axis="1 0 0"/><joint name="y" type="slide" axis="0 1 0"/>' \
              '<joint name="yaw" type="hinge" axis="0 0 1"/>'


@pytest.fixture(scope="module")
def plants(tmp_path_factory):
    """The three examples, the rover on slide x / slide y / hinge z instead of its free joint, and
    the cart-pole with a cost on the change of its action."""
    folder = tmp_path_factory.mktemp("specs")
    for name in ("rover", "cartpole"):
        for suffix in (".toml", ".xml"):
            shutil.copy(EXAMPLES / f"{name}{suffix}", folder / f"{name}{suffix}")
    (folder / "rover.xml").write_text((folder / "rover.xml").read_text().replace('<freejoint name="root"/>', PLANAR_BASE))
    (folder / "rover.toml").write_text((folder / "rover.toml").read_text().replace('base = "root"', 'base = ["x", "y", "yaw"]'))
    cartpole = folder / "cartpole.toml"
    cartpole.write_text(cartpole.read_text().replace("input = [0.05]", "input = [0.05]\nincrement = [0.1]"))
    built = {name: load_spec_plant(EXAMPLES / f"{name}.toml") for name in ("cartpole", "arm", "rover")}
    built["rover-planar"] = load_spec_plant(folder / "rover.toml")
    built["cartpole-increment"] = load_spec_plant(cartpole)
    return built


@pytest.fixture(scope="module")
def rollout(plants):
    """``rollout(name, s0, actions)``: observed states x_1..x_n and the last simulation state,
    one compiled scan per plant and shape, shared by the tests."""
    compiled = {}

    def run(name, s0, actions):
        if name not in compiled:
            plant = plants[name]

            def step(s, u):
                s = plant.step(s, u)
                return s, plant.observe(s)
            compiled[name] = jax.jit(lambda s0, actions: jax.lax.scan(step, s0, actions))
        return compiled[name](s0, actions)
    return run


ROVER_ACTIONS = jnp.asarray(np.random.default_rng(0).uniform(-0.08, 0.08, (15, 2)), jnp.float32)


def test_examples_load_by_name_and_path():
    for name, states, inputs, refs in (
            ("cartpole", ("slider", "hinge", "slider_vel", "hinge_vel"), ("push",), ("slider_target",)),
            ("arm", ("px", "py", "phi", "vx", "vy", "w", "shoulder", "elbow", "shoulder_vel", "elbow_vel"),
             ("shoulder_motor", "elbow_motor"), ("rx", "ry", "rphi", "rv")),
            ("rover", ("px", "py", "phi", "vx", "vy", "w", "left_command", "right_command", "ox_rel", "oy_rel", "r_obs"),
             ("left", "right"), ("rx", "ry", "rphi", "rv"))):
        for plant in (get_plant(name, "mjx"), get_plant(str(EXAMPLES / f"{name}.toml"), "mjx")):
            assert (plant.state_names, plant.input_names, plant.reference_names) == (states, inputs, refs)
            assert plant.dynamics_kind == "mjx"
    assert get_plant("cartpole", "mjx").reference_from_path is None  # a set-point task has no paths


def test_spec_file_needs_mjx_dynamics():
    with pytest.raises(ValueError, match="mjx"):
        get_plant(str(EXAMPLES / "cartpole.toml"), "analytic")


@pytest.mark.parametrize("name", ["arm", "rover", "rover-planar", "cartpole-increment"])
def test_observe_inverts_embed_on_training_resets(plants, name):
    plant = plants[name]
    keys = jax.random.split(jax.random.PRNGKey(1), 16)
    if plant.reference_from_path is None:
        tables = jax.jit(jax.vmap(lambda k: plant.sample_training_reference(k, 40)))(keys)
    else:  # a path (the reference family's sampler is checked once, in test_paths_are_scaled_and_placed)
        path = plant.reference_from_path(resolve_path("dlc", 200, plant.dt), 200)
        tables = jnp.asarray(np.stack([path[i: i + 40] for i in range(0, 160, 10)]), jnp.float32)
    x0 = jax.jit(jax.vmap(plant.sample_initial_state))(keys, tables)
    again = jax.jit(jax.vmap(lambda x: plant.observe(plant.embed(x))))(x0)
    np.testing.assert_allclose(again, x0, atol=2e-6)
    assert np.all(np.isfinite(x0))


def test_fixed_base_frame_is_mujocos_site(plants):
    """The arm's hand pose and velocity (MJX kinematics, float32) against MuJoCo's own."""
    plant = plants["arm"]
    observe = jax.jit(lambda x: plant.observe(plant.embed(x)))
    model = mujoco.MjModel.from_xml_path(str(EXAMPLES / "arm.xml"))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    site = model.site("hand").id
    for _ in range(3):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        velocity = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, site, velocity, 0)  # [angular, linear], world
        phi = np.arctan2(data.site_xmat[site][3], data.site_xmat[site][0])
        c, s = np.cos(phi), np.sin(phi)
        expected = [*data.site_xpos[site][:2], phi, c * velocity[3] + s * velocity[4], -s * velocity[3] + c * velocity[4],
                    velocity[2]]
        x = observe(jnp.concatenate([jnp.zeros(6), jnp.asarray(np.r_[q, qd], jnp.float32)]))
        np.testing.assert_allclose(x[:6], expected, atol=2e-5)
        np.testing.assert_allclose(x[6:], np.r_[q, qd], atol=1e-6)


def test_scaled_map_drives_mujoco_with_scale_times_u(plants):
    """One control step of the arm (map "scaled": ctrl = scale * u) against MuJoCo stepping the same
    model with that ctrl for the spec's sub-steps."""
    plant = plants["arm"]
    x0 = plant.initial_state(None)
    u = np.array([0.7, -0.4])
    step = jax.jit(lambda s, u: plant.observe(plant.step(s, u)))  # observed compiled: op by op, MJX kinematics take 8 s
    x1 = np.asarray(step(plant.embed(jnp.asarray(x0, jnp.float32)), jnp.asarray(u, jnp.float32)))
    model = mujoco.MjModel.from_xml_path(str(EXAMPLES / "arm.xml"))
    model.opt.timestep = 0.05 / 2
    data = mujoco.MjData(model)
    data.qpos[:], data.ctrl[:] = x0[6:8], np.array([4.0, 2.0]) * u
    for _ in range(2):
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(x1[6:], np.r_[data.qpos, data.qvel], atol=2e-5)
    assert np.abs(x1[8:]).max() > 0.1  # the torque moved the arm


def test_free_and_planar_bases_move_alike(plants, rollout):
    """The rover on its free joint and on slide x / slide y / hinge z: the same planar motion (the
    free body neither lifts nor tilts), the same held commands."""
    x0 = jnp.asarray([0.5, -0.2, 0.3, 0.2, 0.0, 0.1, 0.2, 0.25, 1.0, 0.5, 0.2])
    s_free, xs_free = rollout("rover", plants["rover"].embed(x0), ROVER_ACTIONS)
    _, xs_planar = rollout("rover-planar", plants["rover-planar"].embed(x0), ROVER_ACTIONS)
    np.testing.assert_allclose(xs_free, xs_planar, atol=2e-4)
    np.testing.assert_allclose(s_free[np.array([2, 4, 5])], [0.1, 0.0, 0.0], atol=1e-6)  # height, roll and pitch
    assert np.linalg.norm(xs_free[-1, :2] - x0[:2]) > 0.1  # it drove


def test_increment_map_holds_the_command(plants, rollout):
    plant = plants["rover"]
    x0 = jnp.asarray(plant.initial_state(np.array([0.0, 0.0, 0.0, 0.4])), jnp.float32)
    _, xs = rollout("rover", plant.embed(x0), ROVER_ACTIONS)
    np.testing.assert_allclose(xs[:, 6:8], x0[6:8] + np.cumsum(ROVER_ACTIONS, axis=0), atol=1e-6)
    # the wheel servos follow the held command: speed (left + right) / 2, yaw rate (right - left) / track
    np.testing.assert_allclose(xs[-1, 3], xs[-1, 6:8].mean(), atol=2e-3)
    np.testing.assert_allclose(xs[-1, 5], (xs[-1, 7] - xs[-1, 6]) / 0.4, atol=1e-2)


def test_increment_cost_charges_the_change_of_the_action(plants, rollout):
    plain, charged = plants["cartpole"], plants["cartpole-increment"]
    assert charged.state_names[4:] == ("push_last", "push_change")
    actions = jnp.asarray([[0.5], [0.2], [-0.3]])
    x0 = jnp.asarray(charged.initial_state(None), jnp.float32)
    _, xs = rollout("cartpole-increment", charged.embed(x0), actions)
    np.testing.assert_allclose(xs[:, 4], actions[:, 0])
    np.testing.assert_allclose(xs[:, 5], np.diff(np.r_[0.0, actions[:, 0]]), atol=1e-7)
    r = jnp.asarray([0.3])
    extra = charged.jax_cost(xs[-1], r, actions[-1]) - plain.jax_cost(xs[-1, :4], r, actions[-1])
    np.testing.assert_allclose(extra, 0.1 * (-0.3 - 0.2) ** 2, rtol=1e-5)


def test_tracking_and_obstacle_cost_by_hand(plants):
    """The rover's stage cost at a hand-made state: errors in the reference's frame, the wrapped
    heading error, the speed along the reference heading, the yaw rate, the inputs and the smooth
    obstacle term (weights from rover.toml)."""
    plant = plants["rover"]
    px, py, phi, vx, vy, w = 1.0, 0.5, 0.3 + 2 * np.pi, 0.4, 0.05, 0.2
    rx, ry, rphi, rv = 1.2, 0.4, 0.1, 0.5
    ox, oy, r_obs = 0.5, 0.1, 0.2
    u = np.array([0.03, -0.05])
    x = jnp.asarray([px, py, phi, vx, vy, w, 0.4, 0.4, ox, oy, r_obs])
    lon = np.cos(rphi) * (px - rx) + np.sin(rphi) * (py - ry)
    lat = -np.sin(rphi) * (px - rx) + np.cos(rphi) * (py - ry)
    along = np.cos(phi - rphi) * vx - np.sin(phi - rphi) * vy
    l_c = np.hypot(ox, oy) - (0.33 + r_obs + 0.1)
    intrusion = 0.5 * (l_c - np.sqrt(l_c**2 + 4 * 0.2**2))
    expected = (lon**2 + lat**2 + 0.05 * 0.2**2 + (along - rv) ** 2 + 0.02 * w**2 + np.sum(u**2)
                + 100.0 * intrusion**2)
    np.testing.assert_allclose(plant.jax_cost(x, jnp.asarray([rx, ry, rphi, rv]), jnp.asarray(u)), expected, rtol=1e-5)
    far = x.at[8:10].set(jnp.asarray([0.0, 100.0]))  # the stand-in obstacle: the smooth term decays as beta^2 / l_c
    l_far = 100.0 - (0.33 + r_obs + 0.1)
    far_term = 100.0 * (0.5 * (l_far - np.sqrt(l_far**2 + 4 * 0.2**2))) ** 2
    np.testing.assert_allclose(plant.jax_cost(far, jnp.asarray([rx, ry, rphi, rv]), jnp.asarray(u)),
                               expected - 100.0 * intrusion**2 + far_term, rtol=1e-5)


def test_features_see_the_world_from_the_frame(plants):
    """Moving and turning the whole world (robot, obstacle, reference) changes no feature."""
    plant = plants["rover"]
    x = jnp.asarray([0.2, 0.1, 0.3, 0.35, 0.02, 0.1, 0.3, 0.4, 0.8, 0.3, 0.2])
    table = plant.reference_from_path(resolve_path("dlc", 40, plant.dt), 40)[20:28]
    angle, shift = 1.1, np.array([3.0, -2.0])
    c, s = np.cos(angle), np.sin(angle)
    turn = lambda p: p @ np.array([[c, s], [-s, c]])   # rows rotated by angle
    moved_x = x.at[:2].set(turn(np.asarray(x[:2])) + shift).at[2].add(angle).at[8:10].set(turn(np.asarray(x[8:10])))
    moved_table = np.c_[turn(table[:, :2]) + shift, table[:, 2] + angle, table[:, 3]]
    for a, b in zip(plant.features(x, jnp.asarray(table)), plant.features(moved_x, jnp.asarray(moved_table))):
        np.testing.assert_allclose(a, b, atol=1e-5)


def test_paths_are_scaled_and_placed(plants):
    """The library's paths at the spec's scale: the rover's start on the path at rest; the arm's
    path moved to where its hand starts."""
    rover, arm = plants["rover"], plants["arm"]
    sine = resolve_path("sine", 200, rover.dt)
    table = rover.reference_from_path(sine, 200)
    np.testing.assert_allclose(table, sine.rows * [0.1, 0.1, 1.0, 0.1])
    np.testing.assert_allclose(rover.initial_state(table[0])[:6], [*table[0, :3], 0.0, 0.0, 0.0], atol=1e-6)
    start = arm.initial_state(None)
    arm_table = arm.reference_from_path(resolve_path("sine", 200, arm.dt), 200)
    np.testing.assert_allclose(arm_table[0, :2], start[:2])
    np.testing.assert_allclose(arm_table[:, 3], 0.1)   # 5 m/s at 1:50
    np.testing.assert_allclose(arm_table[1, 0] - arm_table[0, 0], 0.1 * arm.dt, rtol=1e-9)
    placed = arm.place_path(resolve_path("sine", 200, arm.dt))  # the distance metric's curve
    np.testing.assert_allclose(placed.curve, resolve_path("sine", 200, arm.dt).curve * 0.02 + start[:2])
    # the closed-loop study measures dist against that curve: the reference's own points lie on it
    (_, run_table, run_curve), = reference_runs(arm, ["sine"], 200)
    np.testing.assert_allclose(run_table, arm_table)
    assert distance_to_curve(run_table[:, :2], run_curve).max() < 1e-4
    # training draws the library's reference family, scaled
    key = jax.random.PRNGKey(0)
    ours, library = jax.jit(lambda k: (rover.sample_training_reference(k, 50), references.sample_training_path(
        k, 50, rover.dt, references.make_family({"speed_range": [3.0, 5.0]}))[0]))(key)
    np.testing.assert_allclose(ours, library * jnp.asarray([0.1, 0.1, 1.0, 0.1]), rtol=1e-6)


def test_rover_obstacle_scenarios_in_its_own_world(plants):
    """The rover's ``[obstacle]`` makes an obstacle task the obstacle study reads: its scenarios lie
    in the rover's world (it starts on the first row, unscaled), and the world plant shows the
    policy the obstacle of least clearance, with the clearance the metrics compute."""
    rover = plants["rover"]
    geometry = rover.task.obstacles
    assert rover.task.kind == "obstacle_avoidance" and (geometry.ego_radius, geometry.safety_margin) == (0.33, 0.1)
    assert geometry.reference_speed == pytest.approx(0.4)
    scenarios = make_scenarios(4, seed=0, task=rover.task)
    k = max(len(sc.obstacles) for sc in scenarios)
    world = world_plant(rover, k)
    for sc in scenarios:
        x = np.asarray(world.observe(world_state(rover, rover.initial_state(sc.path.rows[0]), sc.obstacles, k)))
        np.testing.assert_allclose(x[:2], sc.path.rows[0, :2], atol=1e-5)
        l_c = np.hypot(*x[-3:-1]) - (geometry.ego_radius + x[-1] + geometry.safety_margin)
        assert l_c == pytest.approx(clearances(x[None, :2], sc.obstacles, geometry)[0], abs=1e-5)


def test_train_cli_on_a_file_robot_lowers_the_cost(tmp_path):
    """``python -m train --plant mjcf/examples/rover.toml --dynamics mjx`` on the tiny preset
    (one chunk): the fixed evaluation cost falls, the closed-loop cost on the validation paths
    falls to less than half, and the run folder loads as a controller whose actions lie in the
    input box. (The rover's short-horizon evaluation cost is mostly the reset offsets no 8-step
    plan can remove, so the closed loop is the clearer measure of what it learnt.) The rover
    stands for the file robots here (the slowest compile of the suite is this MJX training):
    the arm's fixed base and site-tracked paths are checked against MuJoCo above and train
    through the same code, and test_evaluation trains the cart-pole spec by name."""
    from transmpc_mjx.cli.train import main

    out = tmp_path / "run"
    assert main(["--plant", str(EXAMPLES / "rover.toml"), "--dynamics", "mjx", "--preset", "tiny", "--steps", "100",
                 "--out", str(out), "--no-summary"]) == 0
    (where,) = [json.loads(line) for line in (out / "environment.jsonl").read_text().splitlines()]
    assert where["step"] == 0 and where["backend"] == jax.default_backend() and where["mujoco"] == mujoco.__version__
    assert where["mjx_gradient"] == default_gradient()  # the mode the backend chose, as the model was built
    assert where["mjx_unroll"] == 1
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert log[-1]["eval_cost_per_step"] < log[0]["eval_cost_per_step"]
    closed_loop = [{k: v for k, v in entry.items() if k.startswith("val_J/")} for entry in (log[0], log[-1])]
    assert len(closed_loop[0]) == 5 and closed_loop[0].keys() == closed_loop[1].keys()
    assert sum(closed_loop[1].values()) < 0.5 * sum(closed_loop[0].values())
    controller = load_controller(out)
    plant = controller.plant
    table = plant.reference_from_path(resolve_path("sine", 20, plant.dt), 20)
    actions = controller(plant.initial_state(table[0]), table[1:9])
    assert actions.shape == (8, 2)
    assert np.all(actions >= np.asarray(plant.u_low)) and np.all(actions <= np.asarray(plant.u_high))
