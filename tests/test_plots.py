"""The closed-loop figure stays legible with many runs: no line hides another, axes carry units,
and one short legend names controllers by line style and horizons by colour."""
import numpy as np
from matplotlib.colors import to_hex

from transmpc_mjx import get_plant
from transmpc_mjx.closed_loop import Trajectory
from transmpc_mjx.evaluation import plots


def fake_run(plant, seed, n_steps=30):
    rng = np.random.default_rng(seed)
    return Trajectory(rng.normal(size=(n_steps + 1, plant.n_x)), rng.normal(size=(n_steps, plant.n_u)),
                      rng.normal(size=(n_steps + 1, plant.n_ref)))


def test_closed_loop_figure_with_twelve_runs(monkeypatch, tmp_path):
    monkeypatch.setattr(plots, "_save", lambda fig, file, **_: fig)  # keep the figure to inspect it
    plant = get_plant("vehicle")
    runs = {name: {n: fake_run(plant, i * 10 + n) for n in (5, 10, 15, 20)}
            for i, name in enumerate(("learned-a", "learned-b", "ipopt"))}
    fig = plots.plot_closed_loop(plant, runs, "dlc", tmp_path / "figure.png")
    panels = fig.axes[: 1 + plant.n_x + plant.n_u]
    assert [ax.get_ylabel() for ax in panels] == ["y [m]", "px [m]", "py [m]", "phi [rad]", "vx [m/s]", "vy [m/s]",
                                                  "w [rad/s]", "ax [m/s²]", "delta [rad]"]
    assert all(ax.get_xlabel() in ("x [m]", "t [s]") for ax in panels)
    for ax in panels:
        lines = [line for line in ax.get_lines() if to_hex(line.get_color()) != "#000000"]  # not the reference
        ipopt = [line for line in lines if line.get_linestyle() == "--"]
        learned = [line for line in lines if line.get_linestyle() != "--"]
        assert len(ipopt) == 4 and len(learned) == 8
        assert max(line.get_zorder() for line in ipopt) < min(line.get_zorder() for line in learned)
        assert len({line.get_linestyle() for line in learned}) == 2  # the two learned controllers differ
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == ["learned-a", "learned-b", "ipopt", "reference",
                                                          "N = 5", "N = 10", "N = 15", "N = 20"]
    assert not any(ax.get_legend() for ax in fig.axes)
