"""Reference paths (docs/problem.md#paths): benchmark paths, CSV validation, the training family."""
import jax
import numpy as np
import pytest

from transmpc_mjx.references import (KINDS, VALIDATION_PATHS, builtin_path, load_csv_path, make_family, resolve_path,
                                     sample_curvature_path, sample_training_path)


def test_sine_path_values():
    path = builtin_path("sine", 101)
    k = 25  # t = 2.5 s, x = 12.5 m: a quarter wavelength
    np.testing.assert_allclose(path.rows[k], [12.5, 1.5, 0.0, 5.0], atol=1e-12)
    np.testing.assert_allclose(path.rows[0, 2], np.arctan(1.5 * 2 * np.pi / 50), atol=1e-12)


def test_dlc_path_values_and_continuity():
    path = builtin_path("dlc", 200)
    x, y = path.rows[:, 0], path.rows[:, 1]
    np.testing.assert_allclose(y[x < 25], 0.0)
    np.testing.assert_allclose(y[(x >= 45) & (x < 70)], 3.5)
    np.testing.assert_allclose(y[x >= 90], 0.0, atol=1e-12)
    assert np.max(np.abs(np.diff(y))) < 0.5 * 1.75 * np.pi / 20 * 1.01
    k = int(np.argmin(np.abs(x - 35)))
    np.testing.assert_allclose(path.rows[k, 1:3], [1.75, np.arctan(1.75 * np.pi / 20)], atol=1e-12)


def test_unknown_path_rejected():
    with pytest.raises(ValueError, match="unknown path 'zigzag'"):
        resolve_path("zigzag", 10)


def _write(tmp_path, text, name="p.csv"):
    file = tmp_path / name
    file.write_text(text)
    return file


def test_csv_path_resampled_with_heading_and_speed_derived(tmp_path):
    t = np.linspace(0, 10, 41)  # a circle of radius 10 driven at 2 m/s: turns more than pi
    angle = 0.2 * t
    lines = ["t,x,y"] + [f"{a},{10 * np.sin(b)},{10 - 10 * np.cos(b)}" for a, b in zip(t, angle)]
    path = load_csv_path(_write(tmp_path, "\n".join(lines)))
    assert len(path) == 101
    np.testing.assert_allclose(path.rows[:, 2], 0.2 * np.arange(101) * 0.1, atol=0.02)
    assert path.rows[-1, 2] > np.pi / 2
    np.testing.assert_allclose(path.rows[5:-5, 3], 2.0, rtol=0.02)


def test_csv_heading_is_unwrapped(tmp_path):
    t = np.arange(0, 8.0, 0.1)
    phi = np.angle(np.exp(1j * 0.8 * t))  # wraps at pi
    lines = ["t,x,y,phi,v"] + [f"{a},{0},{0},{b},{1}" for a, b in zip(t, phi)]
    path = load_csv_path(_write(tmp_path, "\n".join(lines)))
    assert np.all(np.diff(path.rows[:, 2]) > 0) and path.rows[-1, 2] > np.pi


@pytest.mark.parametrize("text, message", [
    ("t,x\n0,0\n1,1\n", "missing column"),
    ("t,x,y\n0,0,0\n", "at least two rows"),
    ("t,x,y\n0,0,0\n0,1,1\n", "must increase"),
    ("t,x,y\n0,0,0\n1,nan,1\n", "NaN"),
    ("t,x,y\n0,0,0\n1,abc,1\n", "not a number"),
])
def test_malformed_csv_rejected(tmp_path, text, message):
    with pytest.raises(ValueError, match=message):
        load_csv_path(_write(tmp_path, text))


def test_missing_csv_file_rejected(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_csv_path(tmp_path / "nope.csv")


def test_csv_extended_for_lookahead(tmp_path):
    path = resolve_path(str(_write(tmp_path, "t,x,y\n0,0,0\n1,2,0\n")), 40)
    assert len(path) == 40
    np.testing.assert_allclose(path.rows[-1, :2], [7.8, 0.0], atol=1e-9)


def test_training_family_is_consistent_and_varied():
    rows = jax.jit(jax.vmap(lambda k: sample_curvature_path(k, 121, 0.1)))(jax.random.split(jax.random.PRNGKey(0), 256))
    rows = np.asarray(rows)
    assert np.all(np.isfinite(rows))
    assert rows[..., 3].min() >= 3.0 - 1e-6 and rows[..., 3].max() <= 8.0 + 1e-6
    step = np.diff(rows[..., :2], axis=1)
    chord_heading = np.arctan2(step[..., 1], step[..., 0])
    mid_heading = 0.5 * (rows[:, 1:, 2] + rows[:, :-1, 2])
    np.testing.assert_allclose(np.angle(np.exp(1j * (chord_heading - mid_heading))), 0.0, atol=2e-3)
    lateral_span = rows[..., 1].max(axis=1) - rows[..., 1].min(axis=1)
    assert (lateral_span < 0.1).mean() > 0.02          # some straight roads
    assert (lateral_span > 3.0).mean() > 0.2           # and many curvy ones
    assert (np.ptp(rows[..., 3], axis=1) > 1.0).mean() > 0.2  # speed changes


def _spacing_over_speed(rows, dt=0.1):
    """Distance between consecutive rows over v dt (1 where the rows agree with their speed column)."""
    step = np.hypot(*np.moveaxis(np.diff(rows[..., :2], axis=-2), -1, 0))
    return step / (0.5 * (rows[..., 1:, 3] + rows[..., :-1, 3]) * dt)


def test_training_family_draws_every_kind_with_its_parametrisation():
    family = make_family({})
    draw = jax.jit(jax.vmap(lambda k: sample_training_path(k, 121, 0.1, family)))
    rows, kinds = draw(jax.random.split(jax.random.PRNGKey(1), 600))
    rows, kinds = np.asarray(rows), np.asarray(kinds)
    assert np.all(np.isfinite(rows)) and rows[..., 3].min() >= 3.0 * 0.8 - 1e-6
    counts = np.bincount(kinds, minlength=len(KINDS))
    assert np.all(np.abs(counts / len(kinds) - np.asarray(family.probabilities)) < 0.07), counts
    ratio = _spacing_over_speed(rows)
    arc, graph, planner = (ratio[kinds == i] for i in range(3))
    np.testing.assert_allclose(arc, 1.0, atol=5e-3)                      # arc length: spacing = v T
    assert graph.min() > 1.0 - 5e-3 and (graph.max(axis=1) > 1.02).mean() > 0.5  # graph: ahead of v on curves
    per_path = planner.mean(axis=1)                                       # planner speed off the path's
    assert (per_path > 1.05).mean() > 0.2 and (per_path < 0.95).mean() > 0.2
    np.testing.assert_allclose(planner.std(axis=1), 0.0, atol=5e-3)       # by one factor along a path
    graph_rows = rows[kinds == 1]                                         # graph heading is the tangent
    np.testing.assert_allclose(np.tan(graph_rows[:, 1:-1, 2]),
                               (graph_rows[:, 2:, 1] - graph_rows[:, :-2, 1]) / (graph_rows[:, 2:, 0] - graph_rows[:, :-2, 0]),
                               atol=0.02)


def test_training_family_weights_select_kinds():
    only_graph = make_family({"arc_length": 0, "graph": 1, "speed_mismatch": 0})
    draw = jax.jit(jax.vmap(lambda k: sample_training_path(k, 31, 0.1, only_graph)))
    _, kinds = draw(jax.random.split(jax.random.PRNGKey(2), 64))
    assert set(np.asarray(kinds).tolist()) == {1}


@pytest.mark.parametrize("overrides, message", [
    ({"grpah": 1.0}, "unknown reference family key"),
    ({"graph": -1.0}, "weights must be >= 0"),
    ({"mismatch": 1.5}, "mismatch must be in"),
])
def test_bad_family_rejected(overrides, message):
    with pytest.raises(ValueError, match=message):
        make_family(overrides)


@pytest.mark.parametrize("name, parametrisation", [
    ("arc", "arc"), ("speed-ramp", "arc"), ("s-curve", "graph"), ("lane-change", "graph"), ("plan-mismatch", "both"),
])
def test_validation_paths_cover_both_parametrisations(name, parametrisation):
    assert name in VALIDATION_PATHS
    path = resolve_path(name, 191)
    assert len(path) == 191 and np.all(np.isfinite(path.rows))
    ratio = _spacing_over_speed(path.rows)
    if parametrisation == "arc":
        np.testing.assert_allclose(ratio, 1.0, atol=2e-3)
    elif parametrisation == "graph":
        assert ratio.min() > 1.0 - 1e-6 and ratio.max() > 1.02
    else:
        assert ratio.max() > 1.05 and ratio.min() < 0.95
    np.testing.assert_allclose(path.curve[0], path.rows[0, :2], atol=1.5)


def test_graph_path_draws_are_independent():
    """The lane changes of a graph path do not depend on its speed (each draw has its own key)."""
    from transmpc_mjx.references import sample_graph_path

    keys = jax.random.split(jax.random.PRNGKey(5), 400)
    rows = np.asarray(jax.jit(jax.vmap(lambda k: sample_graph_path(k, 121, 0.1)))(keys))
    offset = rows[:, -1, 1] - rows[:, 0, 1]  # the lane changes' net height (0.47 correlated when they shared a key)
    assert abs(np.corrcoef(rows[:, 0, 3], offset)[0, 1]) < 0.15
