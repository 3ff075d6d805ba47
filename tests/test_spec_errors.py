"""Malformed plant specs: every key wrong in turn gets one clear ValueError naming the file, the
key and the problem, raised before anything is compiled (each case takes a fraction of a second)."""
from __future__ import annotations

import re
import shutil

import pytest

from transmpc_mjx.plants.mjx_plant import MJCF_DIR
from transmpc_mjx.plants.spec import load_spec_plant

EXAMPLES = ("cartpole", "arm", "rover")


@pytest.fixture
def spec_dir(tmp_path):
    """A copy of the example specs and their MJCF files that a test may break."""
    for name in EXAMPLES:
        for suffix in (".toml", ".xml"):
            shutil.copy(MJCF_DIR / "examples" / f"{name}{suffix}", tmp_path / f"{name}{suffix}")
    return tmp_path


def drop_table(text: str, header: str) -> str:
    """``text`` without the TOML table ``header`` and its keys."""
    return re.sub(rf"^\[{re.escape(header)}\].*?(?=^\[|\Z)", "", text, flags=re.M | re.S)


# (example, mutation of its text, words the message must contain)
CASES = [
    # the file and the top level
    ("rover", lambda t: t.replace("[state]", "[state"), ["malformed TOML"]),
    ("rover", lambda t: t.replace('xml = "rover.xml"\n', ""), ["xml: missing key"]),
    ("rover", lambda t: t.replace('xml = "rover.xml"', 'xml = "missing.xml"'), ["missing.xml", "does not exist"]),
    ("rover", lambda t: t.replace('xml = "rover.xml"', "xml = 3"), ["xml", "must be a file name"]),
    ("rover", lambda t: t.replace('name = "rover"', "name = 3"), ["name", "non-empty string"]),
    ("rover", lambda t: t.replace("control_dt = 0.1", 'control_dt = "fast"'), ["control_dt", "must be a number"]),
    ("rover", lambda t: t.replace("control_dt = 0.1", "control_dt = 0"), ["control_dt", "must be > 0"]),
    ("rover", lambda t: t.replace("substeps = 2", "substeps = 1.5"), ["substeps", "must be an integer"]),
    ("rover", lambda t: t.replace("substeps = 2", "substeps = 0"), ["substeps", "must be >= 1"]),
    ("rover", lambda t: "gravity = 1\n" + t, ["unknown key", "gravity", "top level"]),
    ("rover", lambda t: drop_table(t, "reset"), ["reset: missing key"]),
    ("rover", lambda t: t.replace("[reset]", "[resets]"), ["unknown key", "resets"]),
    ("rover", lambda t: "state = 1\n" + drop_table(t, "state"), ["state", "must be a table"]),
    # [solver]
    ("cartpole", lambda t: t.replace('integrator = "implicitfast"', 'integrator = "rk2"'), ["integrator", "rk2"]),
    ("cartpole", lambda t: t.replace('integrator = "implicitfast"', "iterations = 4"), ["iterations = 4", "need 1"]),
    ("cartpole", lambda t: t.replace('integrator = "implicitfast"', "tolerance = 1e-8"), ["unknown key", "tolerance", "[solver]"]),
    # [state]
    ("cartpole", lambda t: t.replace('joints = ["slider", "hinge"]', 'joints = "slider"'), ["[state] joints", "list of names"]),
    ("cartpole", lambda t: t.replace('joints = ["slider", "hinge"]', "joints = []"), ["[state] joints", "non-empty list"]),
    ("cartpole", lambda t: t.replace('joints = ["slider", "hinge"]', 'joints = ["slider", "slider"]'), ["[state] joints", "repeats"]),
    ("cartpole", lambda t: t.replace('joints = ["slider", "hinge"]', 'joints = ["slider", "elbow"]'),
     ["[state] joints", "unknown joint 'elbow'"]),
    ("cartpole", lambda t: t.replace("scale = [1.0, 0.3, 1.0, 1.0]", "scale = [1.0, 0.3]"),
     ["[state] scale", "has 2 entries", "needs 4"]),
    ("cartpole", lambda t: t.replace("scale = [1.0, 0.3, 1.0, 1.0]", "scale = [1.0, 0.0, 1.0, 1.0]"), ["[state] scale", "positive"]),
    ("rover", lambda t: t.replace("joints = []", 'joints = ["root"]'), ["[reference] base", "also [state] joints"]),
    # [actuators]
    ("cartpole", lambda t: t.replace('names = ["push"]', 'names = ["pull"]'), ["[actuators] names", "unknown actuator 'pull'"]),
    ("cartpole", lambda t: t.replace("low = [-1.0]\nhigh = [1.0]\n\n[cost]", "low = [-1.0, 0.0]\nhigh = [1.0]\n\n[cost]"),
     ["[actuators] low", "has 2 entries", "needs 1"]),
    ("cartpole", lambda t: t.replace("low = [-1.0]\nhigh = [1.0]\n\n[cost]", "low = [1.0]\nhigh = [1.0]\n\n[cost]"),
     ["[actuators] low", "below high"]),
    ("cartpole", lambda t: t.replace("high = [1.0]\n\n[cost]", 'high = ["1"]\n\n[cost]'), ["[actuators] high", "list of numbers"]),
    ("cartpole", lambda t: t.replace('names = ["push"]', 'names = ["push"]\nmap = "matrix"'), ["[actuators] map", "'matrix'"]),
    ("cartpole", lambda t: t.replace('names = ["push"]', 'names = ["push"]\nscale = [2.0]'),
     ["[actuators] scale", "needs map 'scaled' or 'increment'"]),
    ("arm", lambda t: t.replace("scale = [4.0, 2.0]", ""), ["[actuators] scale", "missing key"]),
    ("arm", lambda t: t.replace("scale = [4.0, 2.0]", "scale = [4.0]"), ["[actuators] scale", "has 1 entries", "needs 2"]),
    ("arm", lambda t: t.replace("scale = [4.0, 2.0]", "scale = [4.0, 2.0]\ncommand_scale = [1.0, 1.0]"),
     ["[actuators] command_scale", "needs map 'increment'"]),
    ("rover", lambda t: t.replace("command_scale = [0.4, 0.4]", "command_scale = [0.4, -0.4]"),
     ["[actuators] command_scale", "positive"]),
    # [cost] and [cost.track]
    ("cartpole", lambda t: t.replace("input = [0.05]\n", ""), ["[cost] input: missing key"]),
    ("cartpole", lambda t: t.replace("position = [1.0, 2.0]", "position = [1.0, -2.0]"), ["[cost] position", "negative"]),
    ("cartpole", lambda t: t.replace("velocity = [0.1, 0.1]", "velocity = [0.1]"), ["[cost] velocity", "has 1 entries", "needs 2"]),
    ("cartpole", lambda t: t.replace("input = [0.05]", "input = [0.05]\nfriction = 1"), ["unknown key", "friction", "[cost]"]),
    ("cartpole", lambda t: t.replace("input = [0.05]", "input = [0.05]\n\n[cost.track]\nlateral = 1.0"),
     ["[cost] track", "kind = 'path'"]),
    ("rover", lambda t: t.replace("input = [1.0, 1.0]", "input = [1.0, 1.0]\nincrement = [1.0, 1.0]"),
     ["[cost] increment", "weight it with [cost] input"]),
    ("rover", lambda t: drop_table(t, "cost.track"), ["[cost] track: missing key"]),
    ("rover", lambda t: t.replace("yaw_rate = 0.02", "curvature = 0.02"), ["unknown key", "curvature", "[cost.track]"]),
    ("rover", lambda t: t.replace("heading = 0.05", 'heading = "low"'), ["[cost.track] heading", "must be a number"]),
    ("rover", lambda t: t.replace("heading = 0.05", "heading = -0.05"), ["[cost.track] heading", "must be >= 0"]),
    # [reference]
    ("cartpole", lambda t: t.replace('kind = "setpoint"', 'kind = "trajectory"'), ["[reference] kind", "'trajectory'"]),
    ("cartpole", lambda t: t.replace('kind = "setpoint"\n', ""), ["[reference] kind: missing key"]),
    ("cartpole", lambda t: t.replace('joints = ["slider"]', 'joints = ["cart"]'), ["[reference] joints", "cart"]),
    ("cartpole", lambda t: t.replace('joints = ["slider"]', 'joints = ["slider"]\nsite = "tip"'),
     ["[reference] site", "not a key of kind 'setpoint'"]),
    ("cartpole", lambda t: t.replace("low = [-1.0]\nhigh = [1.0]\n\n[reset]", "low = [1.0]\nhigh = [-1.0]\n\n[reset]"),
     ["[reference] low", "must not exceed high"]),
    ("rover", lambda t: t.replace('site = "centre"', 'joints = ["x"]'), ["[reference] joints", "not a key of kind 'path'"]),
    ("rover", lambda t: t.replace('site = "centre"\n', ""), ["[reference] site", "exactly one of site or body"]),
    ("rover", lambda t: t.replace('site = "centre"', 'site = "centre"\nbody = "chassis"'), ["exactly one of site or body"]),
    ("rover", lambda t: t.replace('site = "centre"', 'site = "nose"'), ["[reference] site", "unknown site 'nose'"]),
    ("rover", lambda t: t.replace('site = "centre"', 'body = "wheel"'), ["[reference] body", "unknown body 'wheel'"]),
    ("rover", lambda t: t.replace('site = "centre"', "site = 1"), ["[reference] site", "must be a name"]),
    ("rover", lambda t: t.replace('base = "root"', 'base = "hip"'), ["[reference] base", "unknown joint 'hip'"]),
    ("rover", lambda t: t.replace('base = "root"', 'base = ["x", "y"]'), ["[reference] base", "free joint or three joints"]),
    ("rover", lambda t: t.replace('base = "root"', 'base = ["root", "a", "b"]'), ["[reference] base", "unknown joint 'a'"]),
    ("rover", lambda t: t.replace('base = "root"', ""), ["[reset] pose", "with a base"]),
    ("rover", lambda t: re.sub(r"^(base = |pose = |speed = \[).*$", "", t, flags=re.M),
     ["[reference] base", "slide and hinge joints only", "root"]),
    ("rover", lambda t: t.replace("scale = 0.1 ", "scale = -0.1 "), ["[reference] scale", "must be > 0"]),
    ("rover", lambda t: t.replace("family = { speed_range = [3.0, 5.0] }", "family = { bends = 2 }"),
     ["[reference] family", "unknown reference family key", "bends"]),
    ("rover", lambda t: t.replace("family = { speed_range = [3.0, 5.0] }", "family = { speed_range = [5.0, 3.0] }"),
     ["[reference] family", "speed_range"]),
    ("rover", lambda t: t.replace("family = { speed_range = [3.0, 5.0] }", "family = 3"), ["[reference] family", "must be a table"]),
    ("rover", lambda t: t.replace("family = {", 'validation_paths = ["moon"]\nfamily = {'),
     ["[reference] validation_paths", "unknown path 'moon'"]),
    ("rover", lambda t: t.replace("family = {", 'distance_scale = "far"\nfamily = {'), ["[reference] distance_scale", "number"]),
    # [reset]
    ("cartpole", lambda t: t.replace("low = [-0.5, -0.15, -0.2, -0.2]", "low = [-0.5, -0.15]"),
     ["[reset] low", "has 2 entries", "needs 4"]),
    ("cartpole", lambda t: t.replace("high = [0.5, 0.15, 0.2, 0.2]", "high = [-0.6, 0.15, 0.2, 0.2]"),
     ["[reset] low", "must not exceed high"]),
    ("arm", lambda t: t.replace("[reset]", "[reset]\npose = [0.1, 0.1, 0.1]"), ["[reset] pose", "with a base"]),
    ("arm", lambda t: t.replace("[reset]", "[reset]\ncommand_low = [0.0, 0.0]"), ["[reset] command_low", "no carried command"]),
    ("rover", lambda t: t.replace("pose = [0.3, 0.3, 0.3]", "pose = [0.3, 0.3]"), ["[reset] pose", "has 2 entries", "needs 3"]),
    ("rover", lambda t: t.replace("speed = [0.0, 0.5]", "speed = [0.5, 0.0]"), ["[reset] speed", "low must not exceed high"]),
    ("rover", lambda t: t.replace("command_high = [0.5, 0.5]", "command_high = [0.5, -0.5]"),
     ["[reset] command_low", "must not exceed command_high"]),
    ("rover", lambda t: t.replace("[reset]", "[reset]\nseed = 3"), ["unknown key", "seed", "[reset]"]),
    # [obstacle]
    ("cartpole", lambda t: t + "\n[obstacle]\nweight = 1.0\nrobot_radius = 0.1\nradius = [0.1, 0.2]\n",
     ["obstacle", "kind = 'path'"]),
    ("rover", lambda t: t.replace("weight = 100.0\n", ""), ["[obstacle] weight: missing key"]),
    ("rover", lambda t: t.replace("probability = 0.8", "probability = 2.0"), ["[obstacle] probability", "at most 1"]),
    ("rover", lambda t: t.replace("radius = [0.1, 0.3]", "radius = [0.3]"), ["[obstacle] radius", "has 1 entries", "needs 2"]),
    ("rover", lambda t: t.replace("radius = [0.1, 0.3]", "radius = [0.3, 0.1]"), ["[obstacle] radius", "low must not exceed high"]),
    ("rover", lambda t: t.replace("first_row = 10", "first_row = 2.5"), ["[obstacle] first_row", "integer"]),
    ("rover", lambda t: t.replace("smoothing = 0.2", "shape = 1"), ["unknown key", "shape", "[obstacle]"]),
]

XML_CASES = [
    # (example, text in its MJCF file, replacement, words the message must contain)
    ("cartpole", "<worldbody>", "<worldbody><bogus/>", ["does not load"]),
    ("cartpole", '<option timestep="0.01" integrator="implicitfast">',
     '<option timestep="0.01" integrator="implicitfast" density="1.2" viscosity="1e-5">', ["MJX does not support"]),
    ("rover", '<freejoint name="root"/>', '<joint name="root" type="ball"/>', ["[reference] base", "not a free joint"]),
    ("rover", '<body name="chassis" pos="0 0 0.1">', '<body name="chassis" pos="0 0 0.1" euler="0.1 0 0">',
     ["[reference] base", "upright"]),
    ("rover", '<site name="centre" pos="0 0 0" size="0.02"/>',
     '<body name="mast"><joint name="mast" type="hinge"/><inertial pos="0 0 0" mass="0.1" diaginertia="1e-3 1e-3 1e-3"/>'
     '<site name="centre" pos="0 0 0" size="0.02"/></body>', ["[reference] site", "must lie on the base body"]),
    ("rover", '<freejoint name="root"/>',
     '<joint name="x" type="slide" axis="0 1 0"/><joint name="y" type="slide" axis="1 0 0"/><joint name="yaw" axis="0 0 1"/>',
     ["[reference] base", "must move along world x"]),
]


def case_id(case):
    return f"{case[0]}: {case[-1][0]}"


def assert_rejected(spec_file, words):
    with pytest.raises(ValueError) as error:
        load_spec_plant(spec_file)
    message = str(error.value)
    assert str(spec_file) in message or "missing.xml" in message, message
    for word in words:
        assert word in message, message


@pytest.mark.parametrize("example, mutate, words", CASES, ids=[case_id(c) for c in CASES])
def test_malformed_spec_key_is_named(spec_dir, example, mutate, words):
    spec_file = spec_dir / f"{example}.toml"
    text = spec_file.read_text()
    changed = mutate(text)
    assert changed != text, "the mutation did not apply"
    spec_file.write_text(changed)
    assert_rejected(spec_file, words)


@pytest.mark.parametrize("example, old, new, words", XML_CASES, ids=[case_id(c) for c in XML_CASES])
def test_unsupported_model_is_named(spec_dir, example, old, new, words):
    xml = spec_dir / f"{example}.xml"
    assert old in xml.read_text()
    xml.write_text(xml.read_text().replace(old, new))
    spec_file = spec_dir / f"{example}.toml"
    if "x" in new and 'name="x"' in new:  # the planar base in place of the free joint
        spec_file.write_text(spec_file.read_text().replace('base = "root"', 'base = ["x", "y", "yaw"]'))
    assert_rejected(spec_file, words)


def test_missing_spec_file(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_spec_plant(tmp_path / "nothing.toml")
