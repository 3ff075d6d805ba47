"""Evaluation studies and the ``python -m eval`` CLI on a tiny setup."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from transmpc_mjx import load_controller
from transmpc_mjx.cli.eval import main
from transmpc_mjx.evaluation.accuracy import accuracy_set, compare, ipopt_optima
from transmpc_mjx.evaluation.closed_loop_study import run_closed_loop
from transmpc_mjx.evaluation.report import closed_loop_markdown
from transmpc_mjx.mpc import IpoptMPC, IpoptOptions
from transmpc_mjx.plants import get_plant, vehicle


@pytest.fixture(scope="module")
def plant():
    return get_plant("vehicle")


def test_accuracy_set_follows_the_spec_draw_order(plant):
    states, references = accuracy_set(plant, n_states=3, seed=7, n_max=4)
    rng = np.random.default_rng(7)
    t0, dpx, dpy, dphi, vx, vy, w = (rng.uniform(lo, hi, 3) for lo, hi in
                                      [(0, 20), (-1, 1), (-1, 1), (-0.3, 0.3), (3, 7), (-0.3, 0.3), (-0.3, 0.3)])
    sine = lambda t: np.stack([5 * t, 1.5 * np.sin(2 * np.pi * t / 10),
                               np.arctan(1.5 * 2 * np.pi / 50 * np.cos(2 * np.pi * t / 10)), np.full_like(t, 5.0)], -1)
    r0 = sine(t0)
    np.testing.assert_allclose(states, np.stack([r0[:, 0] + dpx, r0[:, 1] + dpy, r0[:, 2] + dphi, vx, vy, w], 1))
    np.testing.assert_allclose(references[:, 2], sine(t0 + 0.3))


def test_ipopt_optima_cache_is_keyed_by_the_problem(plant, tmp_path, monkeypatch):
    states, references = accuracy_set(plant, n_states=2, seed=1, n_max=3)
    options = IpoptOptions.tight(n_starts=2)
    first = ipopt_optima(plant, states, references, 3, options, tmp_path, progress=False)
    again = ipopt_optima(plant, states, references, 3, options, tmp_path, progress=False)
    assert not first["cached"] and again["cached"]
    np.testing.assert_array_equal(first["U"], again["U"])
    assert not ipopt_optima(plant, states, references, 3, IpoptOptions.tight(n_starts=3), tmp_path,
                            progress=False)["cached"]
    assert not ipopt_optima(plant, states + 1e-3, references, 3, options, tmp_path, progress=False)["cached"]
    # a model constant changes; the source text of dynamics() does not
    monkeypatch.setattr(vehicle, "MASS", 1500.0)
    heavier = ipopt_optima(plant, states, references, 3, options, tmp_path, progress=False)
    assert not heavier["cached"]
    assert np.abs(heavier["U"] - first["U"]).max() > 1e-6
    monkeypatch.setattr(vehicle, "U_WEIGHTS", (0.05, 0.06))
    assert not ipopt_optima(plant, states, references, 3, options, tmp_path, progress=False)["cached"]
    assert len(list(tmp_path.glob("*.npz"))) == 5


def test_compare_measures_relative_error_and_cost_gap(plant):
    states, references = accuracy_set(plant, n_states=3, seed=2, n_max=4)
    optima = ipopt_optima(plant, states, references, 4, IpoptOptions.tight(n_starts=1), None, progress=False)
    exact = compare(plant, optima["U"], optima, states, references, 4)
    assert exact["sequence"]["ax"]["p95"] == 0 and abs(exact["cost_gap"]["max"]) < 1e-9
    shifted = optima["U"] + np.array([0.6, 0.0])
    result = compare(plant, shifted, optima, states, references, 4)
    assert result["first_action"]["ax"]["mean"] == pytest.approx(0.1)
    assert result["sequence"]["delta"]["mean"] == 0
    assert len(result["per_step"]["ax"]["mean"]) == 4
    assert result["cost_gap"]["median"] > 0


def test_closed_loop_reports_ipopt_failures(plant):
    weak = IpoptMPC(plant, 4, IpoptOptions(max_iter=2))
    metrics, _ = run_closed_loop(plant, {"ipopt": weak}, ["sine"], [4], n_steps=5, progress=False)
    run = metrics["ipopt"]["sine"][4]
    assert run["solver_failures"] == 5
    assert "solver failures" in closed_loop_markdown(metrics)


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_cli_accuracy(tiny_run, tmp_path, capsys):
    run_dir, _ = tiny_run
    code, out, _ = run_cli(capsys, "accuracy", "--checkpoint", run_dir, "--states", 3, "--horizons", 1, 3,
                           "--starts", 1, "--cache", tmp_path / "cache", "--out", tmp_path)
    assert code == 0, out
    result = json.loads((tmp_path / "accuracy.json").read_text())
    assert set(result["controllers"][run_dir.name]) == {"1", "3"}
    assert (tmp_path / "accuracy_sequence.png").stat().st_size > 0
    assert (tmp_path / "accuracy_first_action.png").is_file()
    assert "first ax" in (tmp_path / "accuracy.md").read_text()


def test_cli_closed_loop_with_csv_and_ipopt(tiny_run, tmp_path, capsys):
    """Also: the tiny controller refined by Gauss-Newton steps drives IPOPT's closed loop."""
    run_dir, _ = tiny_run
    csv_path = tmp_path / "bend.csv"
    t = np.arange(0, 12.0, 0.5)
    csv_path.write_text("t,x,y\n" + "\n".join(f"{a},{5 * a},{0.02 * (5 * a) ** 2 / 10}" for a in t) + "\n")
    code, out, _ = run_cli(capsys, "closed-loop", "--checkpoint", run_dir, "--ipopt", "--paths", "dlc", csv_path,
                           "--horizons", 3, 6, "--steps", 15, "--refine-steps", 0, 3, "--out", tmp_path)
    assert code == 0, out
    metrics = json.loads((tmp_path / "closed_loop.json").read_text())
    refined = run_dir.name + "+gn3"
    assert set(metrics) == {run_dir.name, refined, "ipopt"}
    for path in ("dlc", "bend"):
        for n in ("3", "6"):
            assert metrics[refined][path][n]["J"] == pytest.approx(metrics["ipopt"][path][n]["J"], rel=1e-3)
    assert set(metrics["ipopt"]) == {"dlc", "bend"} and set(metrics["ipopt"]["bend"]) == {"3", "6"}
    assert {"dy", "dist", "J", "C", "max_dy", "time_at_bounds"} <= set(metrics[run_dir.name]["dlc"]["6"])
    assert metrics["ipopt"]["bend"]["6"]["solver_failures"] == 0
    assert metrics["ipopt"]["bend"]["6"]["J"] < metrics[run_dir.name]["bend"]["6"]["J"]
    assert len((tmp_path / "closed_loop.csv").read_text().splitlines()) == 1 + 3 * 2 * 2
    assert "J / J_ipopt" in (tmp_path / "closed_loop.md").read_text()
    assert (tmp_path / "closed_loop_bend.png").is_file()


def test_timing_takes_every_n_and_controller_in_turn(tiny_run):
    """Blocks of BLOCK calls back to back, each N's and controller's in turn (IPOPT's too), so a
    change of the machine's speed during the run hits every N alike; IPOPT's replay is warm-started
    exactly as its loop was (the same solves: the same actions)."""
    from transmpc_mjx.evaluation import timing

    run_dir, _ = tiny_run
    controller, order, actions = load_controller(run_dir), [], {}

    class Logged:  # a learned controller of another backend that logs each call's horizon
        n_max, name = controller.n_max, "logged"

        def serves(self, horizon):
            return True

        def __call__(self, state, reference):
            order.append(("logged", len(reference)))
            return controller(state, reference)

    class Solver(IpoptMPC):  # IPOPT, keeping what each (reset-separated) pass returned
        def __call__(self, state, reference):
            u = super().__call__(state, reference)
            actions.setdefault((id(self), self.passes), []).append(u[0])
            if self.passes == 2:  # the timed replay
                order.append(("ipopt", len(reference)))
            return u

        def reset(self):
            super().reset()
            self.passes = getattr(self, "passes", 0) + 1

    plant = controller.plant
    original = timing.ipopt_for
    timing.ipopt_for = lambda plant, n_max, options: Solver(plant, n_max, options)
    try:
        result = timing.run_timing(plant, {"logged": Logged()}, [2, 4], n_calls=2 * timing.BLOCK, n_warmup=0,
                                   batch_sizes=(), progress=False)
    finally:
        timing.ipopt_for = original
    ipopt, learned = timing.BLOCK, timing.BLOCK + timing.BLOCK_WARMUP  # a learned block opens with untimed calls
    round_ = [*[("ipopt", 2)] * ipopt, *[("logged", 2)] * learned, *[("ipopt", 4)] * ipopt, *[("logged", 4)] * learned]
    assert order == round_ * 2
    assert result["block"] == timing.BLOCK and set(result["ipopt_first_in_block"]) == {2, 4}
    assert sorted(passes for _, passes in actions) == [1, 1, 2, 2]  # per N: its loop, then the replay after reset
    for solver, passes in actions:
        if passes == 2:
            np.testing.assert_allclose(np.array(actions[solver, 2]), np.array(actions[solver, 1]), atol=1e-8)


def test_ipopt_median_leaves_out_the_solves_that_open_a_block(tiny_run, monkeypatch):
    """IPOPT's first solve of a block follows other work: it is reported apart, not in the median."""
    from transmpc_mjx.evaluation import timing

    run_dir, _ = tiny_run
    controller, count = load_controller(run_dir), {}

    def fake_timed_call(ctrl, state, reference, before=None):  # IPOPT's block-opening solves take 1 s
        key = (id(ctrl), len(reference))
        count[key] = count.get(key, 0) + 1
        slow = isinstance(ctrl, IpoptMPC) and (count[key] - 1) % timing.BLOCK == 0
        return None, (1.0, 1.0) if slow else (1e-3, 1e-3)

    monkeypatch.setattr(timing, "timed_call", fake_timed_call)
    result = timing.run_timing(controller.plant, {"tiny": controller}, [3], n_calls=3 * timing.BLOCK, n_warmup=2,
                               batch_sizes=(), progress=False)
    assert result["ipopt"][3]["wall"] == 1e-3 and result["ipopt_first_in_block"][3]["wall"] == 1.0
    assert result["controllers"]["tiny"][3]["wall"] == 1e-3


def test_before_each_call_flushes_then_sleeps(monkeypatch):
    from transmpc_mjx.evaluation import timing

    slept = []
    monkeypatch.setattr(timing.time, "sleep", slept.append)
    assert timing.before_each_call(0, 0) is None
    timing.before_each_call(0.5, 0)()
    assert slept == []  # a flush alone does not sleep
    timing.before_each_call(0, 50)()
    timing.before_each_call(0.5, 20)()
    assert slept == [0.05, 0.02]
    for flush, idle, message in [(-1, 0, "cache flush size"), (0, float("nan"), "idle time"),
                                 (0, float("inf"), "idle time")]:
        with pytest.raises(ValueError, match=message):
            timing.before_each_call(flush, idle)


def test_cli_timing(tiny_run, tmp_path, capsys):
    run_dir, _ = tiny_run
    code, out, _ = run_cli(capsys, "timing", "--checkpoint", run_dir, "--horizons", 2, 8, "--calls", 4,
                           "--warmup", 1, "--batch-sizes", 1, 8, "--flush-cache-mb", 0.5, "--idle-ms", 1, "--out", tmp_path)
    assert code == 0, out
    timing = json.loads((tmp_path / "timing.json").read_text())
    report = (tmp_path / "timing.md").read_text()
    assert timing["flush_mb"] == 0.5 and "0.5 MB buffer was read" in report
    assert timing["idle_ms"] == 1 and "followed 1 ms of sleep" in report
    ratio = timing["ratio"][run_dir.name]
    assert set(ratio) == {"2", "8"}
    for n in ("2", "8"):
        for clock in ("wall", "cpu"):
            policy = timing["controllers"][run_dir.name][n][clock]
            assert policy > 0 and ratio[n][clock] == pytest.approx(timing["ipopt"][n][clock] / policy)
    assert set(timing["throughput"][run_dir.name]) == {"1", "8"}
    assert (tmp_path / "timing.png").is_file()
    for command, flag, value in [("timing", "--flush-cache-mb", "-1"), ("all", "--idle-ms", "inf"),
                                 ("all", "--flush-cache-mb", "nan")]:  # refused when read, before any study runs
        with pytest.raises(SystemExit) as exit_info:
            main([command, "--checkpoint", str(run_dir), flag, value, "--out", str(tmp_path)])
        assert exit_info.value.code == 2 and f"{flag}: must be a finite number >= 0, got {value}" in capsys.readouterr().err
    code, _, err = run_cli(capsys, "timing", "--checkpoint", run_dir, "--backends", "onnxruntime", "--onnx-spin",
                           "--out", tmp_path)
    assert code == 2 and "--onnx-spin needs --onnx-threads 2 or more" in err
    code, _, err = run_cli(capsys, "all", "--checkpoint", run_dir, "--onnx-threads", 2, "--out", tmp_path)
    assert code == 2 and "add --backends onnxruntime" in err  # refused before any study runs
    code, out, _ = run_cli(capsys, "timing", "--checkpoint", run_dir, "--backends", "onnxruntime", "--onnx-threads", 2,
                           "--onnx-spin", "--horizons", 8, "--calls", 3, "--warmup", 1, "--batch-sizes", 1,
                           "--out", tmp_path / "pool")
    assert code == 0, out
    assert set(json.loads((tmp_path / "pool" / "timing.json").read_text())["controllers"]) == {
        f"{run_dir.name} [onnxruntime 2t spin]"}


def test_cli_all_writes_a_report(tiny_run, tmp_path, capsys):
    run_dir, _ = tiny_run
    code, out, _ = run_cli(capsys, "all", "--checkpoint", run_dir, "--states", 2, "--starts", 1,
                           "--sweep-horizons", 4, "--horizons", 4, "--paths", "sine", "--steps", 10,
                           "--calls", 3, "--warmup", 1,
                           "--batch-sizes", 2, "--cache", tmp_path / "cache", "--out", tmp_path / "report")
    assert code == 0, out
    report = (tmp_path / "report" / "report.md").read_text()
    for section in ("Open-loop accuracy", "Closed loop", "Run time", "transmpc-eval all --checkpoint"):
        assert section in report
    for name in ("accuracy.json", "closed_loop.json", "closed_loop.csv", "timing.json", "timing.png",
                 "closed_loop_sine.png", "accuracy_sequence.png"):
        assert (tmp_path / "report" / name).is_file()


@pytest.mark.parametrize("content, message", [
    ("t,x\n0,0\n1,1\n", "missing column"),
    ("t,x,y\n0,0,0\n0,1,0\n", "increase strictly"),
    ("t,x,y\n0,0,0\n1,nan,0\n", "NaN"),
    ("t,x,y\n0,0,0\n", "at least two rows"),
])
def test_cli_rejects_malformed_paths(tmp_path, capsys, content, message):
    bad = tmp_path / "bad.csv"
    bad.write_text(content)
    code, _, err = run_cli(capsys, "closed-loop", "--ipopt", "--paths", bad, "--horizons", 2, "--steps", 2,
                           "--out", tmp_path)
    assert code == 2
    assert err.startswith("error: ") and message in err and "Traceback" not in err


@pytest.mark.parametrize("argv, message", [
    (["closed-loop", "--checkpoint", "no-such-run", "--ipopt"], "unknown controller 'no-such-run'"),
    (["closed-loop"], "no controller to evaluate"),
    (["timing"], "needs at least one --checkpoint"),
    (["closed-loop", "--ipopt", "--plant", "rocket"], "unknown plant 'rocket'"),
    (["closed-loop", "--ipopt", "--paths", "zigzag"], "unknown path 'zigzag'"),
    (["accuracy", "--checkpoint", "{empty}"], "not a TransMPC run folder"),
])
def test_cli_rejects_unknown_controllers_and_inputs(tmp_path, capsys, argv, message):
    argv = [a.replace("{empty}", str(tmp_path)) for a in argv]
    code, _, err = run_cli(capsys, *argv, "--out", tmp_path / "out")
    assert code == 2
    assert err.startswith("error: ") and message in err and "Traceback" not in err


def test_cli_contact_plant_without_its_module_is_a_clear_error(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "transmpc_mjx.plants.contact", None)  # import fails
    code, _, err = run_cli(capsys, "closed-loop", "--ipopt", "--plant", "vehicle-contact", "--out", tmp_path)
    assert code == 2 and "transmpc_mjx.plants.contact" in err and "Traceback" not in err


def test_cli_closed_loop_on_the_contact_twin(tiny_run, tmp_path, capsys):
    pytest.importorskip("transmpc_mjx.plants.contact")
    code, _, err = run_cli(capsys, "closed-loop", "--ipopt", "--plant", "vehicle-contact", "--horizons", 4,
                           "--steps", 20, "--paths", "sine", "--out", tmp_path)
    assert code == 0, err
    run = json.loads((tmp_path / "closed_loop.json").read_text())["ipopt"]["sine"]["4"]
    assert run["solver_failures"] == 0 and run["finite"] and run["dy"] < 0.5
    code, _, err = run_cli(capsys, "accuracy", "--checkpoint", tiny_run[0], "--plant", "vehicle-contact",
                           "--out", tmp_path)
    assert code == 2 and "supported by the closed-loop and obstacles studies only" in err


def test_cli_export_writes_artifacts_that_reproduce_the_controller(tiny_run, tmp_path, capsys):
    run_dir, _ = tiny_run
    code, out, _ = run_cli(capsys, "export", "--checkpoint", run_dir, "--platforms", "cpu", "--no-latency",
                           "--out", tmp_path)
    assert code == 0, out
    assert (tmp_path / "policy.jaxexport").is_file() and (tmp_path / "policy.jaxexport.json").is_file()
    result = json.loads((tmp_path / "export.json").read_text())
    assert result["max_abs_diff"]["policy.jaxexport"] == 0.0  # the controller's own XLA program: bit-exact
    assert result["max_abs_diff"]["policy_batch.jaxexport"] < 1e-5


def test_a_task_without_an_accuracy_set_draws_one_from_its_own_distributions():
    """diffdrive-smooth declares no state set: its states come from its reset distribution around
    references from its training sampler, seeded."""
    from transmpc_mjx.plants import diffdrive, resolve

    robot = resolve("diffdrive-smooth")
    assert robot.task.accuracy_set is None
    states, references = accuracy_set(robot, n_states=16, seed=3, n_max=5)
    again, _ = accuracy_set(robot, n_states=16, seed=3, n_max=5)
    other, _ = accuracy_set(robot, n_states=16, seed=4, n_max=5)
    assert states.shape == (16, 8) and references.shape == (16, 5, 4)
    np.testing.assert_array_equal(states, again)
    assert np.abs(states - other).max() > 0.1
    assert np.all((references[..., 3] > 0.29) & (references[..., 3] < 0.51))  # the scaled family's speeds
    # starts around r_0, one step (at most 0.05 m) before the first reference row r_1
    assert np.all(np.abs(states[:, :2] - references[:, 0, :2]) <= max(diffdrive.START_SPREAD_FAR[:2]) + 0.05)
    assert np.abs(states[:, :2] - references[:, 0, :2]).max() > max(diffdrive.START_SPREAD_NEAR[:2])


def test_a_set_point_task_runs_on_drawn_references_not_paths():
    from transmpc_mjx.evaluation.closed_loop_study import reference_runs
    from transmpc_mjx.plants import resolve

    cartpole = resolve("cartpole")
    runs = reference_runs(cartpole, [], 12, draws=2, seed=5)
    assert [label for label, _, _ in runs] == ["draw-0", "draw-1"] and all(curve is None for *_, curve in runs)
    assert all(table.shape == (12, 1) for _, table, _ in runs)
    np.testing.assert_array_equal(runs[0][1], reference_runs(cartpole, [], 12, draws=2, seed=5)[0][1])
    assert runs[0][1][0, 0] != runs[1][1][0, 0]
    with pytest.raises(ValueError, match="plant 'cartpole' tracks set-points, not paths \\(sine\\)"):
        reference_runs(cartpole, ["sine"], 12)


@pytest.fixture(scope="module")
def cartpole_run(tmp_path_factory):
    """The shipped cart-pole spec trained through MJX by the train CLI (tiny preset, one chunk)."""
    from transmpc_mjx.cli.train import main as train_main

    out = tmp_path_factory.mktemp("runs") / "cartpole-tiny"
    assert train_main(["--plant", "cartpole", "--preset", "tiny", "--steps", "100", "--out", str(out),
                       "--no-summary"]) == 0
    return out


def test_train_cli_on_the_example_spec_lowers_the_cost(cartpole_run):
    """``python -m train --plant cartpole`` (the shipped spec by name, its MJX model; tiny preset,
    one chunk): the fixed evaluation cost after training is below the untrained policy's."""
    log = [json.loads(line) for line in (cartpole_run / "log.jsonl").read_text().splitlines()]
    assert load_controller(cartpole_run).plant.name == "cartpole"
    assert log[-1]["eval_cost_per_step"] < 0.9 * log[0]["eval_cost_per_step"]


def test_eval_all_runs_every_study_on_a_spec_plant(cartpole_run, tmp_path, capsys):
    """``eval all --plant cartpole --checkpoint RUN --ipopt``: accuracy on states drawn from the
    task, closed loop on drawn set-points, timing, with IPOPT on the MJX model itself."""
    code, out, err = run_cli(capsys, "all", "--plant", "cartpole", "--checkpoint", cartpole_run, "--ipopt",
                             "--states", 2, "--starts", 1, "--sweep-horizons", 3, "--horizons", 3, "--steps", 10,
                             "--draws", 1, "--calls", 3, "--warmup", 1, "--batch-sizes", 2, "--no-cache",
                             "--out", tmp_path)
    assert code == 0, err
    name = cartpole_run.name
    accuracy = json.loads((tmp_path / "accuracy.json").read_text())
    assert accuracy["plant"] == "cartpole" and accuracy["ipopt"]["3"]["failures"] == 0
    assert np.isfinite(accuracy["controllers"][name]["3"]["cost_gap"]["mean"])
    closed = json.loads((tmp_path / "closed_loop.json").read_text())
    assert set(closed) == {name, "ipopt"} and set(closed["ipopt"]) == {"draw-0"}
    ipopt, learned = closed["ipopt"]["draw-0"]["3"], closed[name]["draw-0"]["3"]
    assert ipopt["solver_failures"] == 0 and ipopt["finite"] and learned["finite"]
    assert ipopt["J"] < learned["J"]  # a policy after 100 iterations does not beat the optimiser
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["path"] == "draw-0" and timing["ratio"][name]["3"]["wall"] > 0
    report = (tmp_path / "report.md").read_text()
    assert "### Path `draw-0`" in report and "— |" in report  # dy and dist need a path: blank


def cruise_task():
    """A set-point task on the vehicle's model, written in the test: hold a drawn speed. It reads
    only the vehicle's state and inputs, so it composes with the vehicle's models."""
    import jax
    import jax.numpy as jnp

    from transmpc_mjx.plants import Task

    return Task(
        name="cruise", kind="setpoint", dt=vehicle.T, state_names=vehicle.STATE_NAMES, input_names=vehicle.INPUT_NAMES,
        reference_names=("rv",), input_weights=(0.1, 0.1),
        stage_cost=lambda x, r, u, ops: (x[3] - r[0]) ** 2 + x[5] ** 2 + 0.1 * u[0] ** 2 + 0.1 * u[1] ** 2,
        features=lambda x, reference: (jnp.stack([x[3] / 5.0 - 1.0, x[5]]), (reference - x[3]) / 2.0),
        sample_training_reference=lambda key, length: jnp.full((length, 1), jax.random.uniform(key, (), minval=4.0,
                                                                                                  maxval=6.0)),
        sample_initial_state=lambda key, table: jnp.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0]),
        initial_state=lambda r0: np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0]),
        check_state=lambda x: jnp.all(jnp.isfinite(x)))


def test_every_study_runs_a_set_point_task_on_drawn_references():
    from transmpc_mjx.evaluation.accuracy import run_accuracy
    from transmpc_mjx.plants import compose

    cruise = compose(vehicle.make_model(), cruise_task())
    metrics, trajectories = run_closed_loop(cruise, {"ipopt": IpoptMPC(cruise, 3)}, [], [3], n_steps=8, draws=2,
                                            progress=False)
    assert set(metrics["ipopt"]) == {"draw-0", "draw-1"}
    run = metrics["ipopt"]["draw-0"][3]
    assert {"J", "C", "time_at_bounds", "finite"} <= set(run) and "dy" not in run and run["solver_failures"] == 0
    trajectory = trajectories["ipopt"]["draw-0"][3]
    target = trajectory.reference[0, 0]
    assert abs(trajectory.states[-1, 3] - target) < 0.5 * abs(5.0 - target)  # it drives towards the set speed
    assert "### Path `draw-1`" in closed_loop_markdown(metrics)
    accuracy = run_accuracy(cruise, {}, [3], n_states=3, cache_dir=None, progress=False)
    assert accuracy["ipopt"][3]["failures"] == 0
