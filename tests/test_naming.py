"""One plant-naming scheme, models and tasks apart, and evaluation that knows no particular plant."""
from __future__ import annotations

import ast
import json
from pathlib import Path

import numpy as np
import pytest

from transmpc_mjx.plants import PlantRef, compose, parse, resolve
from transmpc_mjx.plants.naming import list_names

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "transmpc_mjx"


@pytest.mark.parametrize("name, dynamics, task, kind", [
    ("vehicle", None, "vehicle", "analytic"),
    ("vehicle:mjx", None, "vehicle", "mjx"),
    ("vehicle:contact", None, "vehicle", "contact"),
    ("diffdrive-smooth:mjx", None, "diffdrive-smooth", "mjx"),
    ("cartpole", None, "cartpole", "mjx"),
    ("robots/my_robot.toml", None, "robots/my_robot.toml", "mjx"),
    ("robots/my_robot.toml:mjx", None, "robots/my_robot.toml", "mjx"),
    # the older spellings: eval's suffixes and a separate dynamics (train --dynamics, config.json)
    ("vehicle-mjx", None, "vehicle", "mjx"),
    ("diffdrive-smooth-contact", None, "diffdrive-smooth", "contact"),
    ("vehicle", "mjx", "vehicle", "mjx"),
    ("vehicle:mjx", "mjx", "vehicle", "mjx"),
    ("cartpole", "mjx", "cartpole", "mjx"),
])
def test_every_spelling_parses_to_one_task_and_model(name, dynamics, task, kind):
    assert parse(name, dynamics) == PlantRef(task, kind)


@pytest.mark.parametrize("name, dynamics, message", [
    ("boat", None, "unknown plant 'boat'; known: vehicle, vehicle:mjx, vehicle:contact, diffdrive"),
    ("vehicle:warp", None, "unknown model kind 'warp'"),
    ("vehicle", "warp", "unknown model kind 'warp'"),
    ("vehicle:mjx", "analytic", "names the 'mjx' model, but dynamics 'analytic' was given"),
    ("cartpole:analytic", None, "is a plant spec (an MJCF plant): use dynamics 'mjx'"),
    ("cartpole", "contact", "use dynamics 'mjx'"),
    ("", None, "non-empty string"),
])
def test_bad_names_are_refused_naming_the_problem(name, dynamics, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse(name, dynamics)


def test_the_listing_holds_every_task_on_every_model_and_each_name_parses_back():
    names = list_names()
    assert names[:3] == ["vehicle", "vehicle:mjx", "vehicle:contact"] and "cartpole" in names
    assert {"diffdrive:contact", "diffdrive-smooth", "diffdrive-smooth:mjx"} <= set(names)
    assert all(parse(name).name == name for name in names)
    assert "vehicle:contact" not in list_names(("analytic", "mjx"))


def test_a_plant_is_its_task_on_its_model():
    from transmpc_mjx.plants import diffdrive, vehicle

    car, twin = resolve("vehicle"), resolve("vehicle:contact")
    assert car.task.name == twin.task.name == car.name == twin.name == "vehicle"
    assert (car.model.kind, twin.model.kind, twin.dynamics_kind) == ("analytic", "contact", "contact")
    assert car.stage_cost is twin.stage_cost is vehicle.stage_cost and twin.dynamics is None
    assert car.step is car.model.step and twin.step is twin.model.step
    robot = resolve("diffdrive-smooth")  # two tasks on one robot: the costs differ, the models do not
    assert robot.model.name == resolve("diffdrive").model.name == "diffdrive"
    assert robot.extra == {"task": "obstacle_avoidance", "smoothing": 0.3, "heading_weight": 0.05}
    assert robot.task.obstacles.ego_radius == diffdrive.R_EGO and car.task.obstacles is None
    x, u = np.array([0.0, 0.0, 0.1, 5.0, 0.1, 0.0]), np.array([0.5, 0.05])
    np.testing.assert_allclose(np.asarray(car.step(x, u)), vehicle.dynamics(x, u, np))


def test_a_task_runs_only_on_a_model_that_provides_what_it_reads():
    from transmpc_mjx.plants import diffdrive, vehicle

    with pytest.raises(ValueError, match=r"task 'vehicle' reads the states \('px', 'py', 'phi', 'vx', 'vy', 'w'\), "
                                         r"but model 'diffdrive' \(analytic\) provides \('px', 'py', 'phi', 'v'"):
        compose(diffdrive.make_model(), vehicle.make_task())
    slow = vehicle.make_model()
    object.__setattr__(slow, "dt", 0.2)
    with pytest.raises(ValueError, match="samples its references every 0.1 s, but model 'vehicle' .* every 0.2 s"):
        compose(slow, vehicle.make_task())


def test_task_options_shape_only_the_task():
    narrow = resolve("vehicle:contact", task_options={"reset_spread": 0.2})
    assert narrow.dynamics_kind == "contact" and narrow.task.name == "vehicle"
    with pytest.raises(ValueError, match="plant 'diffdrive' takes no task options \\['reset_spread'\\]"):
        resolve("diffdrive", task_options={"reset_spread": 0.5})


def test_model_options_reach_the_model_factory_or_are_refused_by_name():
    """``model_options`` (a run's ``physics``) go to the model's factory, and only there: the MJX
    vehicle records them, while a misspelt option, a model without options and a spec plant refuse
    them with a message naming what they take."""
    plant = resolve("vehicle:mjx", model_options={"steering_gain_range": [0.8, 1.0]})
    assert plant.model.info["steering_gain_range"] == [0.8, 1.0] and plant.randomize is not None
    with pytest.raises(ValueError, match="mjx model of 'vehicle' takes no model options \\['steering_gian'\\] "
                                         "\\(it takes: n_substeps, xml, steering_drag, steering_gain_range"):
        resolve("vehicle:mjx", model_options={"steering_gian": [0.8, 1.0]})
    with pytest.raises(ValueError, match="the analytic model of 'vehicle' takes no model options .*it takes: none"):
        resolve("vehicle", model_options={"steering_gain_range": [0.8, 1.0]})
    with pytest.raises(ValueError, match="steering_gain_range must be \\[low, high\\] with 0 < low <= high, got 0.8"):
        resolve("vehicle:mjx", model_options={"steering_gain_range": 0.8})
    with pytest.raises(ValueError, match="plant 'cartpole' takes no model options .*in the spec file"):
        resolve("cartpole", model_options={"n_substeps": 5})


@pytest.mark.parametrize("run, plant, n_x", [("vehicle-transmpc-small", "vehicle", 6),
                                             ("diffdrive-smooth-transmpc-default", "diffdrive-smooth", 8)])
def test_committed_checkpoints_still_load(run, plant, n_x):
    """Their config.json names the plant and the model apart ("plant", "dynamics")."""
    from transmpc_mjx import load_controller

    config = json.loads((ROOT / "checkpoints" / run / "config.json").read_text())
    assert (config["plant"], config["dynamics"]) == (plant, "analytic")
    controller = load_controller(ROOT / "checkpoints" / run)
    assert controller.plant.name == plant and controller.plant.dynamics_kind == "analytic"
    x0 = controller.plant.initial_state(np.array([0.0, 0.0, 0.0, 0.4 if n_x == 8 else 5.0]))
    reference = np.tile(x0[:4], (5, 1)) + np.arange(1, 6)[:, None] * np.array([0.04, 0.0, 0.0, 0.0])
    actions = controller(x0, reference)
    assert actions.shape == (5, 2) and np.all(np.isfinite(actions))


def test_a_training_config_stores_the_name_as_task_and_model():
    from transmpc_mjx.training import preset_config

    config = preset_config("tiny", plant="vehicle:mjx")
    assert (config.plant, config.dynamics) == ("vehicle", "mjx")
    assert (preset_config("tiny", plant="diffdrive-mjx").plant, preset_config("tiny").dynamics) == ("diffdrive", "analytic")
    with pytest.raises(ValueError, match="names the 'mjx' model, but dynamics 'analytic'"):
        preset_config("tiny", plant="vehicle:mjx", dynamics="analytic")


def test_train_and_eval_read_the_same_names():
    from transmpc_mjx.cli.eval import resolve_plant
    from transmpc_mjx.cli.train import default_out, make_config, parse_args

    configs = [make_config(parse_args(argv)) for argv in (["--plant", "vehicle:mjx"], ["--plant", "vehicle-mjx"],
                                                         ["--plant", "vehicle", "--dynamics", "mjx"])]
    assert {(c.plant, c.dynamics) for c in configs} == {("vehicle", "mjx")}
    assert str(default_out(parse_args(["--plant", "vehicle:mjx"]), configs[0])) == "runs/vehicle-mjx-transmpc-default"
    assert (make_config(parse_args(["--plant", "cartpole"])).dynamics) == "mjx"
    with pytest.raises(ValueError, match="contact model steps on the host and cannot be trained through"):
        make_config(parse_args(["--plant", "vehicle:contact"]))
    for name in ("vehicle:contact", "vehicle-contact"):
        plant, planner = resolve_plant(name, {}, contact_ok=True)
        assert plant.dynamics_kind == "contact" and planner.dynamics_kind == "analytic" and planner.name == "vehicle"
    with pytest.raises(ValueError, match="closed-loop and obstacles studies only"):
        resolve_plant("vehicle:contact", {})


# ------------------------------------------------------------------------------- the import graph
GENERIC_PLANT_MODULES = {"transmpc_mjx.plants", "transmpc_mjx.plants.base", "transmpc_mjx.plants.naming",
                         "transmpc_mjx.plants.mjx_plant", "transmpc_mjx.plants.mjx_import"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The package modules ``path`` imports anywhere in its body (``from a import b`` counts
    ``a.b`` where that is a module)."""
    found = set()
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + ([base] if base else []))
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return found & modules


def import_graph() -> dict[str, set[str]]:
    files = {module_name(path): path for path in PACKAGE.rglob("*.py")}
    return {name: imports_of(path, set(files)) for name, path in files.items()}


def particular_plant_imports(graph: dict[str, set[str]], start: str) -> set[str]:
    """The plant modules beyond the generic ones that ``start`` reaches through modules outside
    ``plants`` (the registry in ``plants.naming`` is the one place that knows the plants)."""
    seen, stack, reached = {start}, [start], set()
    while stack:
        for target in graph[stack.pop()]:
            if target.startswith("transmpc_mjx.plants") and target not in GENERIC_PLANT_MODULES:
                reached.add(target)
            elif not target.startswith("transmpc_mjx.plants") and target not in seen:
                seen.add(target)
                stack.append(target)
    return reached


def test_the_import_graph_finds_a_particular_plant_where_one_is_imported():
    graph = import_graph()
    assert "transmpc_mjx.plants.diffdrive" in graph["transmpc_mjx.plants.mjx_robots"]
    assert particular_plant_imports({"a": {"b"}, "b": {"transmpc_mjx.plants.vehicle"}}, "a") == {
        "transmpc_mjx.plants.vehicle"}


def test_evaluation_never_imports_a_particular_plant():
    graph = import_graph()
    studies = [name for name in graph if name.startswith("transmpc_mjx.evaluation")]
    assert len(studies) >= 8
    assert {name: reached for name in studies if (reached := particular_plant_imports(graph, name))} == {}
