"""Reading a plant spec file: every key checked for presence, type, length and range, no MuJoCo.

The format is documented key by key in ``docs/spec-format.md``. Every problem is one ValueError
``plant spec FILE: [section] key: problem``; the names of joints, actuators, sites and bodies
are checked against the MJCF model afterwards (:mod:`transmpc_mjx.plants.spec.model`).
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from transmpc_mjx import references

KINDS = ("setpoint", "path")
MAPS = ("direct", "scaled", "increment")
TRACK_TERMS = ("lateral", "longitudinal", "heading", "speed", "lateral_speed", "yaw_rate")
REQUIRED = object()

# section -> keys it allows; "" is the top level; ("cost", "track") is the table [cost.track]
SECTIONS = {
    "": ("name", "xml", "control_dt", "substeps", "solver", "state", "actuators", "cost", "reference",
         "reset", "obstacle"),
    "solver": ("integrator", "solver", "iterations", "ls_iterations"),
    "state": ("joints", "scale"),
    "actuators": ("names", "low", "high", "map", "scale", "offset", "command_scale"),
    "cost": ("position", "velocity", "input", "increment", "track"),
    "cost.track": TRACK_TERMS,
    "reference": ("kind", "joints", "low", "high", "site", "body", "base", "scale", "family",
                  "validation_paths", "distance_scale", "speed_scale"),
    "reset": ("low", "high", "pose", "speed", "command_low", "command_high"),
    "obstacle": ("weight", "robot_radius", "margin", "radius", "max_offset", "probability", "smoothing",
                 "first_row"),
}
KIND_KEYS = {"setpoint": ("joints", "low", "high"),
             "path": ("site", "body", "base", "scale", "family", "validation_paths", "distance_scale", "speed_scale")}


@dataclass(frozen=True)
class Obstacle:
    """One static disc per training episode near the path, and its cost w (min(l_c, 0))^2."""

    weight: float
    robot_radius: float
    margin: float
    radius: tuple[float, float]
    max_offset: float
    probability: float
    smoothing: float
    first_row: int


@dataclass(frozen=True)
class PlantSpec:
    """A spec file checked on its own (names not yet checked against the MJCF model)."""

    file: Path
    name: str
    xml: Path
    control_dt: float
    substeps: int
    solver: dict
    joints: tuple[str, ...]
    scale: np.ndarray
    actuators: tuple[str, ...]
    u_low: np.ndarray
    u_high: np.ndarray
    action_map: str
    ctrl_scale: np.ndarray
    ctrl_offset: np.ndarray
    command_scale: np.ndarray
    position_weights: np.ndarray
    velocity_weights: np.ndarray
    input_weights: np.ndarray
    increment_weights: np.ndarray
    track_weights: dict
    kind: str
    setpoint_joints: tuple[str, ...]
    target_low: np.ndarray
    target_high: np.ndarray
    frame: tuple[str, str] | None        # ("site" | "body", name) for a path
    base: tuple[str, ...]                # () fixed base, (free joint,) or (slide x, slide y, hinge z)
    path_scale: float
    family: references.ReferenceFamily | None
    validation_paths: tuple[str, ...]
    distance_scale: float
    speed_scale: float
    reset_low: np.ndarray
    reset_high: np.ndarray
    reset_pose: np.ndarray
    reset_speed: np.ndarray
    command_low: np.ndarray
    command_high: np.ndarray
    obstacle: Obstacle | None

    @property
    def carries_command(self) -> bool:
        """Whether the simulation state keeps a command: the held one, or the last action (for
        a cost on its increments)."""
        return self.action_map == "increment" or bool(np.any(self.increment_weights))

    def fail(self, where: str, message: str) -> ValueError:
        return ValueError(f"plant spec {self.file}: {where}: {message}")


class _Reader:
    """Typed access to one table of the file, each failure naming the file, table and key."""

    def __init__(self, file: Path, table: dict, section: str):
        self.file, self.table, self.section = file, table, section

    def where(self, key: str) -> str:
        return f"[{self.section}] {key}" if self.section else key

    def fail(self, key: str, message: str) -> ValueError:
        return ValueError(f"plant spec {self.file}: {self.where(key)}: {message}")

    def check_keys(self, allowed, required=()):
        unknown = sorted(set(self.table) - set(allowed))
        if unknown:
            place = f"[{self.section}]" if self.section else "the top level"
            raise ValueError(f"plant spec {self.file}: unknown key(s) {unknown} in {place}; allowed: {sorted(allowed)}")
        for key in required:
            if key not in self.table:
                raise self.fail(key, "missing key")

    def sub(self, key: str, section: str, required: bool = True) -> "_Reader":
        if key not in self.table and not required:
            return _Reader(self.file, {}, section)
        value = self.get(key, REQUIRED)
        if not isinstance(value, dict):
            raise self.fail(key, f"must be a table ([{section}]), got {value!r}")
        return _Reader(self.file, value, section)

    def get(self, key, default):
        if key in self.table:
            return self.table[key]
        if default is REQUIRED:
            raise self.fail(key, "missing key")
        return default

    def number(self, key, default=REQUIRED, low=None, strict=False, integer=False):
        value = self.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int if integer else (int, float)):
            raise self.fail(key, f"must be {'an integer' if integer else 'a number'}, got {value!r}")
        if low is not None and (value <= low if strict else value < low):
            raise self.fail(key, f"must be {'>' if strict else '>='} {low}, got {value!r}")
        return value

    def numbers(self, key, length, what, default=REQUIRED, nonnegative=False):
        value = self.get(key, default)
        if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            raise self.fail(key, f"must be a list of numbers, got {value!r}")
        if len(value) != length:
            raise self.fail(key, f"has {len(value)} entries; {what} needs {length}")
        array = np.asarray(value, float)
        if nonnegative and np.any(array < 0):
            raise self.fail(key, f"must not be negative, got {value}")
        return array

    def names(self, key, allow_empty=False, default=REQUIRED):
        value = self.get(key, default)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value) or (not value and not allow_empty):
            raise self.fail(key, f"must be a {'' if allow_empty else 'non-empty '}list of names, got {value!r}")
        if len(set(value)) != len(value):
            raise self.fail(key, f"repeats a name: {value}")
        return tuple(value)

    def choice(self, key, choices, default=REQUIRED):
        value = self.get(key, default)
        if value not in choices:
            raise self.fail(key, f"{value!r} is not one of {choices}")
        return value


def read_spec(path: str | Path) -> PlantSpec:
    """Parse and check a plant spec file (no MuJoCo involved)."""
    file = Path(path)
    if not file.is_file():
        raise ValueError(f"plant spec {file} does not exist")
    try:
        data = tomllib.loads(file.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"plant spec {file}: malformed TOML: {error}") from None
    top = _Reader(file, data, "")
    top.check_keys(SECTIONS[""], ("xml", "control_dt", "substeps", "state", "actuators", "cost", "reference", "reset"))
    state, actuators, cost = top.sub("state", "state"), top.sub("actuators", "actuators"), top.sub("cost", "cost")
    reference, reset, solver = top.sub("reference", "reference"), top.sub("reset", "reset"), top.sub("solver", "solver", False)
    state.check_keys(SECTIONS["state"], ("joints",))
    actuators.check_keys(SECTIONS["actuators"], ("names", "low", "high"))
    cost.check_keys(SECTIONS["cost"], ("input",))
    solver.check_keys(SECTIONS["solver"])
    reference.check_keys(SECTIONS["reference"], ("kind",))
    kind = reference.choice("kind", KINDS)
    misplaced = sorted(set(reference.table) & set(KIND_KEYS[next(k for k in KINDS if k != kind)]) - set(KIND_KEYS[kind]))
    if misplaced:
        raise reference.fail(misplaced[0], f"is not a key of kind {kind!r}; it takes {sorted(('kind',) + KIND_KEYS[kind])}")
    reset.check_keys(SECTIONS["reset"], ("low", "high"))

    name = top.get("name", file.stem)
    if not isinstance(name, str) or not name:
        raise top.fail("name", f"must be a non-empty string, got {name!r}")
    xml = top.get("xml", REQUIRED)
    if not isinstance(xml, str):
        raise top.fail("xml", f"must be a file name, got {xml!r}")
    joints = state.names("joints", allow_empty=kind == "path")
    n_j, n_u = len(joints), None
    actions = actuators.names("names")
    n_u = len(actions)
    joints_what, actions_what = f"{n_j} joint(s)", f"{n_u} actuator(s)"
    action_map = actuators.choice("map", MAPS, "direct")
    for key in ("scale", "offset"):
        if action_map == "direct" and key in actuators.table:
            raise actuators.fail(key, "needs map 'scaled' or 'increment' (map 'direct' writes the action as it is)")
    if action_map == "scaled" and "scale" not in actuators.table:
        raise actuators.fail("scale", "missing key (map 'scaled' needs it)")
    if action_map != "increment" and "command_scale" in actuators.table:
        raise actuators.fail("command_scale", "needs map 'increment' (the held command)")
    u_low, u_high = actuators.numbers("low", n_u, actions_what), actuators.numbers("high", n_u, actions_what)
    if np.any(u_low >= u_high):
        raise actuators.fail("low", f"must be below high in every entry, got {u_low.tolist()} and {u_high.tolist()}")
    scale = state.numbers("scale", 2 * n_j, f"the positions and velocities of {joints_what}", np.ones(2 * n_j).tolist())
    if np.any(scale <= 0):
        raise state.fail("scale", f"must be positive, got {scale.tolist()}")
    command_scale = actuators.numbers("command_scale", n_u, actions_what, [1.0] * n_u)
    if np.any(command_scale <= 0):
        raise actuators.fail("command_scale", f"must be positive, got {command_scale.tolist()}")
    increment = cost.numbers("increment", n_u, actions_what, [0.0] * n_u, nonnegative=True)
    if action_map == "increment" and "increment" in cost.table:
        raise cost.fail("increment", "with map 'increment' the action is the increment: weight it with [cost] input")
    track_table = cost.sub("track", "cost.track", required=kind == "path")
    if kind == "setpoint" and "track" in cost.table:
        raise cost.fail("track", "tracking terms need [reference] kind = 'path'")
    track_table.check_keys(TRACK_TERMS)
    track = {term: float(track_table.number(term, 0.0, low=0)) for term in TRACK_TERMS} if kind == "path" else {}

    frame, base, family = None, (), None
    path_scale = distance_scale = speed_scale = 1.0
    validation_paths, target_low, target_high, setpoint_joints = (), np.zeros(0), np.zeros(0), ()
    if kind == "setpoint":
        setpoint_joints = reference.names("joints")
        if not set(setpoint_joints) <= set(joints):
            raise reference.fail("joints", f"names {sorted(set(setpoint_joints) - set(joints))}, which are not "
                                           f"[state] joints {list(joints)}")
        what = f"{len(setpoint_joints)} set-point joint(s)"
        target_low, target_high = reference.numbers("low", len(setpoint_joints), what), reference.numbers("high", len(setpoint_joints), what)
        if np.any(target_low > target_high):
            raise reference.fail("low", "must not exceed high")
    else:
        given = [key for key in ("site", "body") if key in reference.table]
        if len(given) != 1:
            raise reference.fail("site", "a path needs exactly one of site or body (the frame whose planar pose "
                                         f"tracks the reference), got {given or 'neither'}")
        frame = (given[0], reference.get(given[0], REQUIRED))
        if not isinstance(frame[1], str):
            raise reference.fail(given[0], f"must be a name, got {frame[1]!r}")
        raw_base = reference.get("base", [])
        base = (raw_base,) if isinstance(raw_base, str) else reference.names("base", allow_empty=True, default=[])
        if len(base) not in (0, 1, 3):
            raise reference.fail("base", f"must be a free joint or three joints (slide x, slide y, hinge z), got {list(base)}")
        if set(base) & set(joints):
            raise reference.fail("base", f"{sorted(set(base) & set(joints))} are also [state] joints; list base joints only here")
        path_scale = float(reference.number("scale", 1.0, low=0, strict=True))
        distance_scale = float(reference.number("distance_scale", 10.0 * path_scale, low=0, strict=True))
        speed_scale = float(reference.number("speed_scale", 5.0 * path_scale, low=0, strict=True))
        overrides = reference.get("family", {})
        if not isinstance(overrides, dict):
            raise reference.fail("family", f"must be a table of reference family options, got {overrides!r}")
        try:
            family = references.make_family(overrides)
        except (ValueError, TypeError) as error:
            raise reference.fail("family", str(error)) from None
        validation_paths = reference.names("validation_paths", allow_empty=True, default=list(references.VALIDATION_PATHS))
        for name_ in validation_paths:
            if name_ not in references.BUILTIN_PATHS + references.VALIDATION_PATHS and not (file.parent / name_).is_file():
                raise reference.fail("validation_paths", f"unknown path {name_!r}: use one of "
                                                         f"{references.BUILTIN_PATHS + references.VALIDATION_PATHS} or a CSV file")
        validation_paths = tuple(p if p in references.BUILTIN_PATHS + references.VALIDATION_PATHS else str(file.parent / p)
                                 for p in validation_paths)

    reset_what = f"the positions and velocities of {joints_what}"
    reset_low, reset_high = reset.numbers("low", 2 * n_j, reset_what), reset.numbers("high", 2 * n_j, reset_what)
    if np.any(reset_low > reset_high):
        raise reset.fail("low", "must not exceed high")
    for key in ("pose", "speed"):
        if key in reset.table and not base:
            raise reset.fail(key, "places a mobile base: it needs [reference] kind = 'path' with a base")
    reset_pose = reset.numbers("pose", 3, "longitudinal, lateral and heading half-widths", [0.0] * 3, nonnegative=True)
    reset_speed = reset.numbers("speed", 2, "a [low, high] range", [0.0, 0.0])
    if reset_speed[0] > reset_speed[1]:
        raise reset.fail("speed", "low must not exceed high")
    spec_carries = action_map == "increment" or bool(np.any(increment))
    for key in ("command_low", "command_high"):
        if key in reset.table and not spec_carries:
            raise reset.fail(key, "there is no carried command (map 'increment' or a [cost] increment term has one)")
    command_low = reset.numbers("command_low", n_u, actions_what, [0.0] * n_u)
    command_high = reset.numbers("command_high", n_u, actions_what, command_low.tolist())
    if np.any(command_low > command_high):
        raise reset.fail("command_low", "must not exceed command_high")

    obstacle = None
    if "obstacle" in data:
        table = top.sub("obstacle", "obstacle")
        if kind != "path":
            raise top.fail("obstacle", "obstacle terms need [reference] kind = 'path'")
        table.check_keys(SECTIONS["obstacle"], ("weight", "robot_radius", "radius"))
        radius = table.numbers("radius", 2, "a [low, high] range", nonnegative=True)
        if radius[0] > radius[1]:
            raise table.fail("radius", "low must not exceed high")
        probability = float(table.number("probability", 0.8, low=0))
        if probability > 1:
            raise table.fail("probability", f"must be at most 1, got {probability}")
        obstacle = Obstacle(weight=float(table.number("weight", low=0)), robot_radius=float(table.number("robot_radius", low=0)),
                            margin=float(table.number("margin", 0.0, low=0)), radius=(float(radius[0]), float(radius[1])),
                            max_offset=float(table.number("max_offset", 0.0, low=0)), probability=probability,
                            smoothing=float(table.number("smoothing", 0.0, low=0)),
                            first_row=int(table.number("first_row", 1, low=1, integer=True)))

    return PlantSpec(
        file=file, name=name, xml=(file.parent / xml).resolve(),
        control_dt=float(top.number("control_dt", low=0, strict=True)),
        substeps=int(top.number("substeps", low=1, integer=True)), solver=dict(solver.table),
        joints=joints, scale=scale, actuators=actions, u_low=u_low, u_high=u_high, action_map=action_map,
        ctrl_scale=actuators.numbers("scale", n_u, actions_what, [1.0] * n_u),
        ctrl_offset=actuators.numbers("offset", n_u, actions_what, [0.0] * n_u), command_scale=command_scale,
        position_weights=cost.numbers("position", n_j, joints_what, [0.0] * n_j, nonnegative=True),
        velocity_weights=cost.numbers("velocity", n_j, joints_what, [0.0] * n_j, nonnegative=True),
        input_weights=cost.numbers("input", n_u, actions_what, nonnegative=True), increment_weights=increment,
        track_weights=track, kind=kind, setpoint_joints=setpoint_joints, target_low=target_low,
        target_high=target_high, frame=frame, base=base, path_scale=path_scale, family=family,
        validation_paths=validation_paths, distance_scale=distance_scale, speed_scale=speed_scale,
        reset_low=reset_low, reset_high=reset_high, reset_pose=reset_pose, reset_speed=reset_speed,
        command_low=command_low, command_high=command_high, obstacle=obstacle)
