"""Plant spec files: the example cart-pole trains end to end; bad specs fail early and clearly."""
from __future__ import annotations

import json
import shutil

import pytest

from transmpc_mjx.plants import get_plant
from transmpc_mjx.plants.mjx_plant import MJCF_DIR

EXAMPLE = MJCF_DIR / "examples" / "cartpole.toml"


@pytest.fixture
def spec_dir(tmp_path):
    """A copy of the example (spec and XML) that a test may break."""
    for name in ("cartpole.toml", "cartpole.xml"):
        shutil.copy(MJCF_DIR / "examples" / name, tmp_path / name)
    return tmp_path


def test_example_spec_builds_the_plant():
    plant = get_plant(str(EXAMPLE), "mjx")
    assert plant.state_names == ("slider", "hinge", "slider_vel", "hinge_vel")
    assert plant.input_names == ("push",) and plant.reference_names == ("slider_target",)
    assert plant.dynamics_kind == "mjx" and plant.dt == 0.05


def test_train_cli_on_the_example_spec_lowers_the_cost(tmp_path):
    """``python -m train --plant cartpole --dynamics mjx`` (the shipped spec by name; tiny preset,
    one chunk): the fixed evaluation cost after training is below the untrained policy's."""
    from transmpc_mjx import load_controller
    from transmpc_mjx.cli.train import main

    out = tmp_path / "run"
    assert main(["--plant", "cartpole", "--dynamics", "mjx", "--preset", "tiny", "--steps", "100",
                 "--out", str(out), "--no-summary"]) == 0
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert load_controller(out).plant.name == "cartpole"
    assert log[-1]["eval_cost_per_step"] < 0.9 * log[0]["eval_cost_per_step"]


def replace_in(path, old, new):
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new))


BAD_SPECS = [
    # (file, text to replace, replacement, words the error must contain)
    ("cartpole.toml", 'joints = ["slider", "hinge"]', 'joints = ["slider", "elbow"]', ["unknown joint", "elbow"]),
    ("cartpole.toml", 'names = ["push"]', 'names = ["pull"]', ["unknown actuator", "pull"]),
    ("cartpole.toml", "state = [1.0, 2.0, 0.1, 0.1]", "state = [1.0, 2.0]", ["[cost] state", "2 entries", "needs 4"]),
    ("cartpole.toml", "input = [0.05]", "input = [0.05]\nfriction = 1", ["unknown key", "friction"]),
    ("cartpole.toml", "[reset]", "[resets]", ["unknown key", "resets"]),
    ("cartpole.toml", 'kind = "setpoint"', 'kind = "trajectory"', ["reference kind", "trajectory"]),
    ("cartpole.toml", 'track = ["slider"]', 'track = ["cart"]', ["track", "cart"]),
    ("cartpole.toml", "substeps = 5", "substeps = 0", ["substeps"]),
    ("cartpole.toml", 'xml = "cartpole.xml"', 'xml = "missing.xml"', ["missing.xml", "does not exist"]),
    ("cartpole.toml", "[state]", "[state", ["malformed TOML"]),
    ("cartpole.toml", "low = [-1.0]\nhigh = [1.0]\n\n[cost]", "low = [1.0]\nhigh = [-1.0]\n\n[cost]", ["[actuators] low"]),
    ("cartpole.toml", 'integrator = "implicitfast"', 'integrator = "rk2"', ["integrator", "rk2"]),
    ("cartpole.toml", 'integrator = "implicitfast"', "iterations = 4", ["iterations"]),
    ("cartpole.xml", "<worldbody>", "<worldbody><bogus/>", ["does not load"]),
    ("cartpole.xml", '<option timestep="0.01" integrator="implicitfast">',
     '<option timestep="0.01" integrator="implicitfast" density="1.2" viscosity="1e-5">', ["MJX does not support"]),
]


@pytest.mark.parametrize("file, old, new, words", BAD_SPECS, ids=[" ".join(b[3]) for b in BAD_SPECS])
def test_bad_specs_are_rejected_with_a_clear_message(spec_dir, file, old, new, words):
    replace_in(spec_dir / file, old, new)
    with pytest.raises(ValueError) as error:
        get_plant(str(spec_dir / "cartpole.toml"), "mjx")
    message = str(error.value)
    assert "cartpole.toml" in message or "cartpole.xml" in message or "missing.xml" in message
    for word in words:
        assert word in message, message


def test_spec_file_needs_mjx_dynamics():
    with pytest.raises(ValueError, match="dynamics 'mjx'"):
        get_plant(str(EXAMPLE), "analytic")
