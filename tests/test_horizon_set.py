"""Horizon sets (MPC-MLP, one network per N): the train CLI, loading, and the evaluation studies."""
import json

import numpy as np
import pytest

from transmpc_mjx.cli.train import main as train_main
from transmpc_mjx import load_controller
from transmpc_mjx.controller import HorizonSet
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop

HORIZONS = (3, 6)


@pytest.fixture(scope="module")
def mlp_set(tmp_path_factory):
    out = tmp_path_factory.mktemp("sets") / "vehicle-mlp-tiny"
    code = train_main(["--policy", "mlp", "--preset", "tiny", "--steps", "100", "--horizons", *map(str, HORIZONS),
                       "--out", str(out), "--no-summary"])
    assert code == 0
    return out


def test_cli_trains_one_member_per_horizon(mlp_set):
    assert json.loads((mlp_set / "horizon_set.json").read_text())["horizons"] == list(HORIZONS)
    for n in HORIZONS:
        config = json.loads((mlp_set / f"N{n}" / "config.json").read_text())
        assert config["model"]["horizon"] == n and config["policy"] == "mlp"
        assert (mlp_set / f"N{n}" / "policy").is_dir()


def test_loaded_set_dispatches_by_horizon(mlp_set):
    controller = load_controller(mlp_set)
    assert isinstance(controller, HorizonSet) and controller.horizons == list(HORIZONS)
    state = controller.plant.initial_state(np.array([0.0, 0.0, 0.0, 10.0]))
    reference = np.tile([[1.0, 0.0, 0.0, 10.0]], (6, 1))
    for n in HORIZONS:
        member = controller.at(n)
        assert member.policy.fixed_horizon == n
        np.testing.assert_array_equal(controller(state, reference[:n]), member(state, reference[:n]))
    with pytest.raises(ValueError, match=r"horizons \[3, 6\] only, got N = 4"):
        controller(state, reference[:4])
    with pytest.raises(ValueError, match=r"reference must have shape \(N, 4\)"):
        controller(state, reference[0])


def test_closed_loop_runs_each_member_at_its_horizon(mlp_set):
    controller = load_controller(mlp_set)
    metrics, _ = run_closed_loop(controller.plant, {"mlp": controller}, ["sine"], [3, 4, 6], n_steps=10,
                                 progress=False)
    assert set(metrics["mlp"]["sine"]) == {3, 6}


def test_cli_parameter_lines_compare_baselines_with_transmpc():
    """The lines ``main`` prints before training (built, not trained: no compile)."""
    from transmpc_mjx import get_plant
    from transmpc_mjx.cli.train import parameter_lines
    from transmpc_mjx.training import preset_config

    plant, config = get_plant("vehicle"), preset_config("tiny")
    (bigru,) = parameter_lines(plant, config.replace(policy="bigru"), None)
    assert bigru.startswith("bigru: ") and "x TransMPC's" in bigru
    (transmpc,) = parameter_lines(plant, config, None)
    assert transmpc.startswith("transmpc: ") and "TransMPC's" not in transmpc  # not against itself
    assert [line.split(":")[0] for line in parameter_lines(plant, config.replace(policy="mlp"), [3, 6])] == \
        ["mlp (N = 3)", "mlp (N = 6)"]


def test_horizons_are_rejected_for_variable_horizon_policies(tmp_path, capsys):
    assert train_main(["--preset", "tiny", "--horizons", "5", "--out", str(tmp_path / "t")]) == 2
    assert "--horizons is for fixed-horizon policies" in capsys.readouterr().err


def test_horizon_out_of_range_is_rejected(tmp_path, capsys):
    assert train_main(["--policy", "mlp", "--preset", "tiny", "--horizons", "9", "--out", str(tmp_path / "m")]) == 2
    assert "out of range 1..n_max=8" in capsys.readouterr().err
