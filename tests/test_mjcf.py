"""The MJCF robots load offline and carry the numbers of docs/problem.md; the contact twins run."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import mujoco
import numpy as np
import pytest

from transmpc_mjx.plants import vehicle
from transmpc_mjx.plants.contact import contact_twin, write_contact_xml
from transmpc_mjx.plants.mjx_plant import MJCF_DIR

ROBOTS = ("vehicle.xml", "diffdrive.xml", "vehicle_contact.xml", "diffdrive_contact.xml", "examples/cartpole.xml")


def chassis_inertia(model):
    """Mass matrix rows of the planar chassis joints at qpos0: [[m, 0, -m yc], [0, m, m xc], [.., Iz]]."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dofs = [model.joint(n).dofadr[0] for n in ("x", "y", "yaw")]
    return full[np.ix_(dofs, dofs)]


@pytest.mark.parametrize("name", ROBOTS)
def test_mjcf_loads_with_floor_light_and_camera(name):
    model = mujoco.MjModel.from_xml_path(str(MJCF_DIR / name))
    assert model.nlight >= 1 and model.ncam >= 1
    assert mujoco.mjtGeom.mjGEOM_PLANE in model.geom_type


def test_vehicle_mass_inertia_and_axles_match_spec():
    model = mujoco.MjModel.from_xml_path(str(MJCF_DIR / "vehicle.xml"))
    inertia = chassis_inertia(model)
    # mass 1412 kg and yaw inertia 1536.7 kg m^2 about a CoG on the yaw axis (no x/y-yaw coupling)
    np.testing.assert_allclose(np.diag(inertia), [vehicle.MASS, vehicle.MASS, vehicle.IZ], rtol=1e-6)
    np.testing.assert_allclose(inertia[:2, 2], 0.0, atol=1e-3)
    np.testing.assert_allclose(model.site("front_axle").pos, [vehicle.LF, 0, 0])
    np.testing.assert_allclose(model.site("rear_axle").pos, [-vehicle.LR, 0, 0])
    assert model.actuator("front_slip").gainprm[2] == vehicle.KF == model.actuator("front_steer").gainprm[0]
    assert model.actuator("rear_slip").gainprm[2] == vehicle.KR
    assert {model.joint(i).name for i in range(model.njnt)} >= {"steer_fl", "steer_fr"}


def test_diffdrive_dimensions_match_spec():
    model = mujoco.MjModel.from_xml_path(str(MJCF_DIR / "diffdrive.xml"))
    np.testing.assert_allclose(chassis_inertia(model)[0, 0], 50.0)
    half = model.geom("body").size
    np.testing.assert_allclose(2 * half, [0.726, 0.617, 0.273])
    assert abs(2 * np.hypot(half[0], half[1]) - 0.953) < 1e-3        # rotation diameter = diagonal
    np.testing.assert_allclose(2 * model.geom("tyre_left").size[0], 0.26)
    track = model.body("wheel_left").pos[1] - model.body("wheel_right").pos[1]
    np.testing.assert_allclose(track, 0.523)
    assert {"caster_front", "caster_rear"} <= {model.geom(i).name for i in range(model.ngeom)}


def test_committed_contact_xml_is_generated(tmp_path):
    for path in write_contact_xml(tmp_path):
        assert path.read_text() == (MJCF_DIR / path.name).read_text(), f"regenerate {path.name}"


@pytest.mark.parametrize("name, x0, u", [
    ("vehicle-contact", [0.0, 0.0, 0.1, 5.0, 0.0, 0.0], [0.5, 0.05]),
    ("diffdrive-contact", [0.0, 0.0, 0.3, 0.4, 0.0, 2.0, 0.5, 0.3], [0.02, 0.0]),
])
def test_contact_twin_rolls_like_the_model(name, x0, u):
    """Rolling on the floor under gravity, the twin follows the analytic model within a loose
    band (different physics by design) and round-trips embed/observe."""
    from transmpc_mjx.plants import get_plant

    plant, step_fn = contact_twin(name)
    analytic = get_plant(name.split("-")[0])
    s = plant.embed(np.asarray(x0))
    np.testing.assert_allclose(plant.observe(s), x0, atol=1e-9)
    x = np.asarray(x0)
    for _ in range(10):
        s, x = step_fn(s, np.asarray(u)), np.asarray(analytic.step(x, np.asarray(u)))
    observed = plant.observe(s)
    assert np.all(np.isfinite(observed))
    assert np.hypot(*(observed[:2] - x[:2])) < 0.1 * np.hypot(*(x[:2] - np.asarray(x0[:2])))


def test_contact_twin_runs_in_the_closed_loop_simulator():
    """``simulate_controller`` drives the twin through its host ``step_fn`` (a speed-holding
    controller on ``sine``): states stay finite and the car keeps its speed."""
    from transmpc_mjx.closed_loop import simulate_controller
    from transmpc_mjx.references import builtin_path

    plant, step_fn = contact_twin("vehicle-contact")
    table = plant.reference_from_path(builtin_path("sine", 60), 60)
    hold = lambda x, reference: np.array([[np.clip(reference[0, 3] - x[3], -3, 3), 0.0]])
    trajectory = simulate_controller(plant, hold, table, horizon=1, n_steps=30, step_fn=step_fn)
    assert np.all(np.isfinite(trajectory.states))
    np.testing.assert_allclose(trajectory.states[-1, 3], 5.0, atol=0.2)


def test_a_built_wheel_ships_the_robots_and_its_own_command_lines(tmp_path):
    """A non-editable install finds the robots inside the package (pyproject maps mjcf/ there),
    installs no top-level ``train``/``eval`` packages, and offers the command lines as console
    scripts and ``python -m transmpc_mjx.cli.*``, with the example specs by name."""
    root, source = Path(__file__).resolve().parents[1], tmp_path / "source"  # a copy: builds write into the tree
    source.mkdir()
    for part in ("pyproject.toml", "README.md"):
        shutil.copy(root / part, source)
    for part in ("transmpc_mjx", "mjcf"):
        shutil.copytree(root / part, source / part, ignore=shutil.ignore_patterns("__pycache__"))
    pip = [sys.executable, "-m", "pip", "-q"]
    subprocess.run(pip + ["wheel", "--no-deps", str(source), "-w", str(tmp_path / "wheel")], check=True)
    wheel = next((tmp_path / "wheel").glob("*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {f"transmpc_mjx/mjcf/{robot}" for robot in ROBOTS} <= names
    assert {name.split("/")[0] for name in names if not name.split("/")[0].endswith(".dist-info")} == {"transmpc_mjx"}
    scripts = next(name for name in names if name.endswith("entry_points.txt"))
    assert "transmpc-train = transmpc_mjx.cli.train:main" in zipfile.ZipFile(wheel).read(scripts).decode()
    subprocess.run(pip + ["install", "--no-deps", "--target", str(tmp_path / "site"), str(wheel)], check=True)
    found = subprocess.run(
        [sys.executable, "-c", "from transmpc_mjx.plants.mjx_plant import MJCF_DIR; print(MJCF_DIR)"],
        cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(tmp_path / "site")},
        capture_output=True, text=True, check=True).stdout.splitlines()[-1]
    assert Path(found) == tmp_path / "site" / "transmpc_mjx" / "mjcf"
    helped = subprocess.run([sys.executable, "-m", "transmpc_mjx.cli.train", "--help"], cwd=tmp_path,
                            env={**os.environ, "PYTHONPATH": str(tmp_path / "site")}, capture_output=True, text=True,
                            check=True).stdout
    assert "python -m transmpc_mjx.cli.train" in helped and "cartpole" in helped
