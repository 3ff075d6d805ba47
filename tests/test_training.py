"""Training: the cost falls, checkpoints round-trip, resume equals an uninterrupted run, NaN guard."""
import dataclasses
import json
import os
import shutil

import jax
import jax.numpy as jnp
import jaxlib
import numpy as np
import pytest

from transmpc_mjx import load_controller
from transmpc_mjx.training import build, load_run, preset_config, train
from transmpc_mjx.training.buffer import ReplayBuffer


def test_training_lowers_the_held_out_cost(tiny_run):
    _, result = tiny_run
    first, last = result.metrics[0], result.metrics[-1]
    assert first["step"] == 0 and last["step"] == result.config.steps
    assert last["eval_cost_per_step"] < 0.8 * first["eval_cost_per_step"]
    assert sum(m.get("skipped", 0) for m in result.metrics) == 0


def test_the_policy_is_the_moving_average_of_the_iterates(tiny_run):
    from transmpc_mjx.training.loop import update_average

    _, result = tiny_run
    assert result.config.ema_decay > 0
    state = result.state
    for a, b in zip(jax.tree.leaves(result.params), jax.tree.leaves(state.average)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert any(not np.allclose(a, b) for a, b in zip(jax.tree.leaves(state.average), jax.tree.leaves(state.params)))
    average, iterate = {"w": jnp.zeros(3)}, {"w": jnp.ones(3)}
    np.testing.assert_allclose(update_average(average, iterate, 0, 0.99)["w"], 0.9)  # ramp: 1/10 kept at step 0
    np.testing.assert_allclose(update_average(average, iterate, 10_000, 0.99)["w"], 0.01, rtol=1e-6)
    np.testing.assert_array_equal(update_average(average, iterate, 10_000, 0.0)["w"], 1.0)  # 0: the iterate


def test_run_folder_contents(tiny_run):
    run_dir, result = tiny_run
    assert (run_dir / "policy").is_dir() and (run_dir / "train_state").is_dir()
    saved = json.loads((run_dir / "config.json").read_text())
    assert saved["preset"] == "tiny" and saved["n_max"] == result.config.n_max
    log = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [m["step"] for m in result.metrics]
    (where,) = [json.loads(line) for line in (run_dir / "environment.jsonl").read_text().splitlines()]
    assert where["step"] == 0 and where["backend"] == jax.default_backend() and where["jax"] == jax.__version__
    assert where["jaxlib"] == jaxlib.__version__ and where["xla_flags"] == os.environ.get("XLA_FLAGS", "")
    assert "mjx_gradient" not in where  # the analytic model has no differentiation mode to record


def test_environment_of_a_hand_built_mjx_model_records_what_it_knows(tiny_run):
    """A user's MJX model built without ``step_info`` has no differentiation facts: they are recorded as unknown."""
    from transmpc_mjx.training.run import environment

    plant = tiny_run[1].policy.plant
    hand_built = dataclasses.replace(plant, dynamics_kind="mjx", model=dataclasses.replace(plant.model, info={}))
    where = environment(hand_built, 0)
    assert where["mjx_gradient"] is None and where["mjx_unroll"] is None and "mujoco" in where


def test_loaded_controller_reproduces_the_trained_policy(tiny_run):
    run_dir, result = tiny_run
    ctrl = load_controller(run_dir)
    rng = np.random.default_rng(0)
    for horizon in (1, 3, result.config.n_max):
        x = np.array([0.2, -0.1, 0.05, 5.0, 0.0, 0.01])
        reference = np.stack([0.5 * np.arange(1, horizon + 1), rng.normal(0, 0.2, horizon),
                              np.zeros(horizon), np.full(horizon, 5.0)], axis=1)
        padded = np.concatenate([reference, np.zeros((result.config.n_max - horizon, 4))])
        expected = result.policy.apply(result.params, jnp.asarray(x, jnp.float32), jnp.asarray(padded, jnp.float32),
                                       horizon)[:horizon]
        actions = ctrl(x, reference)
        assert actions.shape == (horizon, 2) and isinstance(actions, np.ndarray)
        np.testing.assert_allclose(actions, np.asarray(expected), rtol=1e-6, atol=1e-6)
        assert np.all(np.abs(actions[:, 0]) <= 3.0) and np.all(np.abs(actions[:, 1]) <= 0.52)


def test_resume_matches_an_uninterrupted_run(tiny_run, tiny_config, tmp_path):
    _, uninterrupted = tiny_run
    run_dir = tmp_path / "killed"
    partial = train(tiny_config, run_dir, stop_after=tiny_config.checkpoint_every)
    assert int(partial.state.step) == tiny_config.checkpoint_every and not (run_dir / "policy").exists()
    resumed = train(tiny_config, run_dir, resume=True)
    for a, b in zip(jax.tree.leaves(resumed.params), jax.tree.leaves(uninterrupted.params)):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-6, atol=1e-7)
    steps = [json.loads(line)["step"] for line in (run_dir / "log.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps))
    processes = [json.loads(line)["step"] for line in (run_dir / "environment.jsonl").read_text().splitlines()]
    assert processes == [0, tiny_config.checkpoint_every]  # each process says where it trained from
    chosen = [json.loads((folder / "best" / "best.json").read_text()) for folder in (run_dir, tiny_run[0])]
    assert chosen[0]["step"] == chosen[1]["step"] and chosen[0]["val_score"] == pytest.approx(chosen[1]["val_score"])


def test_a_resumed_run_drops_a_best_policy_from_after_its_checkpoint(tiny_run, tiny_config, tmp_path):
    """A run killed after writing ``best/`` but before checkpointing that iteration repeats it
    on resume: the stale ``best/`` (here a fake one with an unbeatable score) must not survive."""
    run_dir = tmp_path / "killed"
    train(tiny_config, run_dir, stop_after=tiny_config.checkpoint_every)
    stale = run_dir / "best" / "best.json"
    stale.write_text(json.dumps({"step": tiny_config.checkpoint_every + tiny_config.chunk, "val_score": 0.0}))
    train(tiny_config, run_dir, resume=True)
    chosen, reference = (json.loads((folder / "best" / "best.json").read_text()) for folder in (run_dir, tiny_run[0]))
    assert chosen["val_score"] > 0 and chosen["step"] == reference["step"]


def test_existing_run_is_not_overwritten_and_resume_needs_same_config(tiny_run, tiny_config):
    run_dir, _ = tiny_run
    with pytest.raises(ValueError, match="already holds a run"):
        train(tiny_config, run_dir)
    with pytest.raises(ValueError, match="config differs"):
        train(tiny_config.replace(seed=99), run_dir, resume=True)


def test_a_run_can_start_from_a_trained_policy_and_resume_without_it(tiny_run, tiny_config, tmp_path):
    trained_dir, trained = tiny_run
    source = tmp_path / "source"
    shutil.copytree(trained_dir, source)
    config = tiny_config.replace(init_from=str(source))
    run_dir = tmp_path / "tuned"
    started = train(config, run_dir, stop_after=config.chunk)
    assert started.metrics[0]["eval_cost_per_step"] == trained.metrics[-1]["eval_cost_per_step"]
    record = json.loads((run_dir / "init_from.json").read_text())
    assert record["init_from"] == str(source.resolve()) and len(record["policy_sha256"]) == 64
    shutil.rmtree(source)  # a resumed fine-tune has its own checkpoint: the source is not needed
    finished = train(config, run_dir, resume=True)
    assert int(finished.state.step) == config.steps


def test_init_from_refuses_another_architecture_or_a_folder_without_a_run(tiny_run, tiny_config):
    config = tiny_config.replace(init_from=str(tiny_run[0]))
    wider = config.replace(model={**config.model, "d_embed": 2 * config.model["d_embed"]})
    with pytest.raises(ValueError, match="init_from=.*same architecture; the source has model .*parameters differ: .*float32\\[16\\] in policy/ but float32\\[32\\]"):
        train(wider, stop_after=0)
    with pytest.raises(ValueError, match="init_from=.*same policy and N_max; the source has n_max"):
        train(config.replace(n_max=config.n_max + 1), stop_after=0)
    # what leaves the parameters alone may differ: the compute dtype
    train(config.replace(model={**config.model, "dtype": "bfloat16"}), stop_after=0)
    with pytest.raises(ValueError, match="init_from='no/such/run': no/such/run is not a TransMPC run folder"):
        train(config.replace(init_from="no/such/run"), stop_after=0)


def test_nan_batch_is_skipped_not_applied(tiny_config):
    policy, trainer = build(tiny_config)
    state = trainer.init(jax.random.PRNGKey(0))
    poisoned = ReplayBuffer.empty(64, 6, tiny_config.n_max, 4).add(
        jnp.full((64, 6), jnp.nan), jnp.zeros((64, tiny_config.n_max, 4)))
    params, opt_state, metrics = jax.jit(trainer._learn_phase)(state.params, state.opt_state, poisoned,
                                                               jax.random.PRNGKey(1))
    assert float(metrics["skipped"]) == 1.0
    for a, b in zip(jax.tree.leaves(params), jax.tree.leaves(state.params)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("overrides, message", [
    ({"steps": 150}, "multiple of chunk"),
    ({"batch_size": 0}, "batch_size must be >= 1"),
    ({"buffer_size": 4}, "buffer_size"),
    ({"bogus": 1}, "unknown config option"),
    ({"ema_decay": 1.0}, "ema_decay"),
    ({"task": "{reset_spread:1.0}"}, "task must be a JSON object"),  # what an unquoted --set task=... gives
])
def test_bad_configs_rejected(overrides, message):
    with pytest.raises(ValueError, match=message):
        preset_config("tiny", **overrides)


def test_unknown_preset_and_policy_rejected():
    with pytest.raises(ValueError, match="unknown preset"):
        preset_config("huge")
    with pytest.raises(ValueError, match="unknown policy"):
        build(preset_config("tiny", policy="lstm"))


def test_training_logs_the_closed_loop_cost_on_the_validation_paths(tiny_run):
    from transmpc_mjx.closed_loop import N_STEPS, simulate_policy, tracking_metrics
    from transmpc_mjx.references import VALIDATION_PATHS, resolve_path
    from transmpc_mjx.training.validation import ipopt_reference

    run_dir, result = tiny_run
    log = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]
    labels = [f"{name}/N5" for name in VALIDATION_PATHS]  # the tiny preset's N_max 8 validates N = 5
    ipopt = ipopt_reference("vehicle")
    for record in log:
        ratios = [record[f"val_J/{label}"] / ipopt[label.split("/")[0]]["5"] for label in labels]
        np.testing.assert_allclose(record["val_ratio"], np.mean(ratios), rtol=1e-5)
        np.testing.assert_allclose(record["val_ratio_max"], np.max(ratios), rtol=1e-5)
    assert log[-1]["val_ratio"] < log[0]["val_ratio"]
    # the logged J is the benchmark protocol's J of the final policy on that path
    plant, n_rows = result.policy.plant, N_STEPS + result.config.n_max + 1
    path = resolve_path("lane-change", n_rows, plant.dt)
    trajectory = simulate_policy(plant, result.policy, result.params, plant.reference_from_path(path, n_rows), 5)
    np.testing.assert_allclose(log[-1]["val_J/lane-change/N5"], tracking_metrics(plant, trajectory, path.curve)["J"],
                               rtol=1e-4)


def test_the_run_keeps_the_policy_with_the_best_validation_score(tiny_run):
    """``best/`` is a run folder holding the policy of the logged iteration with the lowest
    ``val_score``: driving it reproduces the J logged at that iteration."""
    from transmpc_mjx.closed_loop import N_STEPS, simulate_policy, tracking_metrics
    from transmpc_mjx.references import resolve_path

    run_dir, result = tiny_run
    log = [json.loads(line) for line in (run_dir / "log.jsonl").read_text().splitlines()]
    scores = [record["val_score"] for record in log]
    # the tiny preset (N_max 8) validates N = 5 only, so the score falls back to every run
    np.testing.assert_allclose(scores, [record["val_ratio_max"] for record in log], rtol=1e-6)
    chosen = json.loads((run_dir / "best" / "best.json").read_text())
    first_best = int(np.argmin(scores))
    assert chosen["step"] == log[first_best]["step"] and chosen["val_score"] == scores[first_best]
    controller = load_controller(run_dir / "best")
    plant, n_rows = result.policy.plant, N_STEPS + result.config.n_max + 1
    path = resolve_path("lane-change", n_rows, plant.dt)
    trajectory = simulate_policy(plant, result.policy, controller.params, plant.reference_from_path(path, n_rows), 5)
    np.testing.assert_allclose(tracking_metrics(plant, trajectory, path.curve)["J"],
                               log[first_best]["val_J/lane-change/N5"], rtol=1e-4)


def test_best_is_the_lowest_score_and_a_tie_keeps_the_earlier(tiny_config, tmp_path):
    from transmpc_mjx.training.checkpoint import ocp
    from transmpc_mjx.training.run import BestPolicy

    best = BestPolicy(tmp_path, tiny_config, "test")
    for step, score in [(0, 3.0), (1, 1.0), (2, 2.0), (3, 1.0), (4, float("nan"))]:
        best.offer({"step": step, "val_score": score}, {"w": np.full(2, step, np.float32)})
        assert not (tmp_path / "best").exists()  # written with the checkpoints only
    best.write()
    chosen = json.loads((tmp_path / "best" / "best.json").read_text())
    assert (best.score, chosen["step"], chosen["score"]) == (1.0, 1, "test")
    np.testing.assert_array_equal(ocp.StandardCheckpointer().restore((tmp_path / "best" / "policy").absolute())["w"], [1, 1])
    assert json.loads((tmp_path / "best" / "config.json").read_text()) == json.loads(tiny_config.to_json())


def test_resume_keeps_a_best_policy_it_reached_and_an_interrupted_swap_is_undone(tmp_path):
    from transmpc_mjx.training import run_folder

    best = tmp_path / "best"
    best.mkdir()
    (best / "best.json").write_text(json.dumps({"step": 50, "val_score": 0.5}))
    assert run_folder.truncate_best(tmp_path, 100) == 0.5 and best.is_dir()
    best.rename(tmp_path / ".best.old")  # killed between the two renames of a replacement
    run_folder.recover_swaps(tmp_path)
    assert run_folder.truncate_best(tmp_path, 50) == 0.5
    assert run_folder.truncate_best(tmp_path, 40) == float("inf") and not best.exists()


def test_the_validation_score_leaves_short_horizons_out():
    from transmpc_mjx.training.validation import ValidationSet, score_description, validation_metrics

    validation = ValidationSet(labels=("a/N5", "a/N10", "a/N20"), starts=np.zeros((3, 1)), tables=np.zeros((3, 1, 1)),
                               horizons=np.array([5, 10, 20]), ipopt_cost=np.array([1.0, 2.0, 4.0]))
    metrics = validation_metrics(jnp.array([2.0, 2.2, 4.8]), validation)
    np.testing.assert_allclose([metrics["val_ratio_max"], metrics["val_score"], metrics["val_score_mean"]],
                               [2.0, 1.2, 1.15])
    assert score_description(validation).endswith("at N = 10, 20")
    short = dataclasses.replace(validation, horizons=np.array([5, 5, 8]))
    short_metrics = validation_metrics(jnp.array([2.0, 2.2, 4.8]), short)
    assert (short_metrics["val_score"], short_metrics["val_score_mean"]) == pytest.approx((2.0, 4.3 / 3))
    assert score_description(short).endswith("at N = 5, 8")


def test_task_options_shape_the_training_task():
    from transmpc_mjx.plants import get_plant

    keys = jax.random.split(jax.random.PRNGKey(0), 256)
    def resets(plant):
        tables = jax.vmap(lambda k: plant.sample_training_reference(k, 30))(keys)
        starts = jax.vmap(plant.sample_initial_state)(keys, tables)
        return np.asarray(starts[:, 0] - tables[:, 0, 0]), np.asarray(tables)
    wide, _ = resets(get_plant("vehicle", task_options={"reset_spread": 1.0}))
    narrow, tables = resets(get_plant("vehicle", task_options={"reset_spread": 0.2,
                                                               "reference_family": {"arc_length": 0, "speed_mismatch": 0}}))
    assert np.abs(wide).max() > 1.2 and np.abs(narrow).max() <= 0.3 + 1e-6
    step = np.hypot(*np.moveaxis(np.diff(tables[..., :2], axis=1), -1, 0))
    ahead = step / (0.5 * (tables[:, 1:, 3] + tables[:, :-1, 3]) * 0.1)
    assert ahead.min() > 1 - 1e-3 and ahead.max() > 1.02  # graph paths only: never behind, ahead on curves
    with pytest.raises(ValueError, match="takes no task options"):
        get_plant("diffdrive-smooth", task_options={"reset_spread": 0.5})
    with pytest.raises(ValueError, match="unknown reference family key"):
        get_plant("vehicle", task_options={"reference_family": {"grpah": 1}})


def test_sample_problems_draws_the_training_resets(tiny_config):
    _, trainer = build(tiny_config)
    key = jax.random.PRNGKey(3)
    states, references, horizons = trainer.sample_problems(key, 64)
    assert states.shape == (64, trainer.plant.n_x) and references.shape == (64, tiny_config.n_max, trainer.plant.n_ref)
    assert 1 <= int(horizons.min()) and int(horizons.max()) <= tiny_config.n_max and len(set(np.asarray(horizons))) > 1
    again = trainer.sample_problems(key, 64)
    assert all(np.array_equal(a, b) for a, b in zip((states, references, horizons), again))  # deterministic
    wide = build(tiny_config.replace(task={"reset_spread": 1.0}))[1].sample_problems(key, 64)[0]
    narrow = build(tiny_config.replace(task={"reset_spread": 0.2}))[1].sample_problems(key, 64)[0]
    assert np.abs(wide[:, 1]).max() > 2 * np.abs(narrow[:, 1]).max()  # the task's reset spread (lateral offset)


def test_load_run_gives_the_runs_trainer_and_trained_parameters(tiny_run, tiny_config):
    run_dir, _ = tiny_run
    _, trainer, params = load_run(run_dir)
    assert trainer.config == tiny_config
    expected = load_controller(run_dir).params
    assert jax.tree.all(jax.tree.map(np.array_equal, params, expected))


def test_physics_options_randomise_the_training_episodes_only(tiny_config):
    """``physics`` reaches the model's factory: with the MJX vehicle's ``steering_gain_range`` every
    training reset draws its own steering gain (carried in the simulation state), while the
    validation runs start from the nominal car; a model without such options refuses them by name."""
    _, trainer = build(tiny_config.replace(dynamics="mjx", physics={"steering_gain_range": [0.6, 1.0]}))
    states = np.asarray(trainer.sample_problems(jax.random.PRNGKey(3), 64)[0])
    assert states.shape[1] == 7 and 0.6 <= states[:, 6].min() < 0.7 and 0.9 < states[:, 6].max() <= 1.0
    assert np.all(trainer.validation.starts[:, 6] == 1.0)
    assert trainer.plant.extra["steering_gain_range"] == [0.6, 1.0]
    with pytest.raises(ValueError, match="the analytic model of 'vehicle' takes no model options"):
        build(tiny_config.replace(physics={"steering_gain_range": [0.6, 1.0]}))
