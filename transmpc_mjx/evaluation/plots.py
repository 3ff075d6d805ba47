"""Figures of the evaluation (paper Figs. 5-7), written as PNG files with matplotlib's Agg backend."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402


def _save(fig, file: Path, integer_x: bool = False) -> Path:
    """Write ``fig`` as PNG (integer ticks on x for plots against N or a step index)."""
    if integer_x:
        for ax in fig.axes:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    file = Path(file)
    file.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(file, dpi=120)
    plt.close(fig)
    return file


def _by_input(accuracy: dict):
    """(controller, horizons->results) pairs and the input names of an accuracy result."""
    controllers = [(name, per_n) for name, per_n in accuracy["controllers"].items() if per_n]
    inputs = list(next(iter(controllers[0][1].values()))["first_action"]) if controllers else []
    return controllers, inputs


def plot_accuracy_sequence(accuracy: dict, horizon: int, file: Path) -> Path:
    """Fig. 5a: relative error of each action u_t .. u_{t+N-1} at one horizon (mean, band to p95)."""
    controllers, inputs = _by_input(accuracy)
    fig, axes = plt.subplots(1, max(len(inputs), 1), figsize=(5 * max(len(inputs), 1), 3.5), squeeze=False)
    for ax, name in zip(axes[0], inputs):
        for label, per_n in controllers:
            if horizon in per_n:
                step = per_n[horizon]["per_step"][name]
                i = np.arange(horizon)
                ax.plot(i, step["mean"], marker="o", label=f"{label} mean")
                ax.fill_between(i, step["median"], step["p95"], alpha=0.2, label=f"{label} median-p95")
        ax.set(xlabel="i (action u_t+i)", ylabel="|u - u*| / (u_max - u_min)", title=f"{name}, N = {horizon}")
        ax.legend(fontsize=7)
    return _save(fig, file, integer_x=True)


def plot_accuracy_first_action(accuracy: dict, file: Path) -> Path:
    """Fig. 5b: relative error of the first action u_t against the horizon N."""
    controllers, inputs = _by_input(accuracy)
    fig, axes = plt.subplots(1, max(len(inputs), 1), figsize=(5 * max(len(inputs), 1), 3.5), squeeze=False)
    for ax, name in zip(axes[0], inputs):
        for label, per_n in controllers:
            horizons = sorted(per_n)
            ax.plot(horizons, [per_n[n]["first_action"][name]["mean"] for n in horizons], marker="o",
                    label=f"{label} mean")
            ax.plot(horizons, [per_n[n]["first_action"][name]["p95"] for n in horizons], ls="--",
                    label=f"{label} p95")
        ax.set(xlabel="horizon N", ylabel="|u_t - u_t*| / (u_max - u_min)", title=f"first action {name}")
        ax.legend(fontsize=7)
    return _save(fig, file, integer_x=True)


def plot_closed_loop(plant, trajectories: dict, path_name: str, file: Path) -> Path:
    """Fig. 6: the path, every state and every input over time for each controller and horizon.

    ``trajectories`` is ``{controller: {N: Trajectory}}`` for one path. Reference columns are drawn
    over the first states they track (the plants' convention: r = [x, y, phi, v] against px, py, phi, v).
    """
    runs = [(f"{name} N={n}", t) for name, per_n in trajectories.items() for n, t in sorted(per_n.items())]
    n_panels = 1 + plant.n_x + plant.n_u
    cols = 3
    rows = -(-n_panels // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3 * rows), squeeze=False)
    axes = axes.ravel()
    reference = runs[0][1].reference if runs else None
    if reference is not None:
        axes[0].plot(reference[:, 0], reference[:, 1], "k--", lw=1.5, label="reference")
    for label, t in runs:
        axes[0].plot(t.states[:, 0], t.states[:, 1], lw=1, label=label)
    axes[0].set(xlabel="x [m]", ylabel="y [m]", title=f"{path_name}: path")
    axes[0].legend(fontsize=6)
    names = list(plant.state_names) + list(plant.input_names)
    for k, name in enumerate(names):
        ax = axes[1 + k]
        for label, t in runs:
            series = t.states[:, k] if k < plant.n_x else t.actions[:, k - plant.n_x]
            ax.plot(np.arange(len(series)) * plant.dt, series, lw=1, label=label)
        if reference is not None and k < min(plant.n_ref, plant.n_x):
            ax.plot(np.arange(len(reference)) * plant.dt, reference[:, k], "k--", lw=1, label="reference")
        ax.set(xlabel="t [s]", title=name)
    for ax in axes[n_panels:]:
        ax.axis("off")
    return _save(fig, file)


def plot_timing(timing: dict, file: Path) -> Path:
    """Fig. 7: time per control sequence against N (log scale; solid wall, dashed CPU time), and
    IPOPT's time over the policy's."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.5))
    series = [("IPOPT", timing["ipopt"], None), *[(name, per_n, timing["ratio"][name])
                                                    for name, per_n in timing["controllers"].items()]]
    for label, per_n, ratio in series:
        ns = sorted(per_n)
        line, = left.plot(ns, [1e3 * per_n[n]["wall"] for n in ns], marker="o", label=f"{label} wall")
        left.plot(ns, [1e3 * per_n[n]["cpu"] for n in ns], ls="--", color=line.get_color(), label=f"{label} CPU")
        if ratio is not None:
            right.plot(ns, [ratio[n]["wall"] for n in ns], marker="o", color=line.get_color(), label=f"{label} wall")
            right.plot(ns, [ratio[n]["cpu"] for n in ns], ls="--", color=line.get_color(), label=f"{label} CPU")
    left.set(yscale="log", xlabel="horizon N", ylabel="time per sequence [ms]", title="median time per sequence")
    right.set(xlabel="horizon N", ylabel="IPOPT time / policy time", title="speed-up")
    left.legend(fontsize=7)
    right.legend(fontsize=7)
    return _save(fig, file, integer_x=True)
