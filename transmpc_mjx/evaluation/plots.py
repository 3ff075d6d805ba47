"""Figures of the evaluation (paper Figs. 5-7), written as PNG files with matplotlib's Agg backend."""
from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402


def save_figure(fig, file: Path, dpi: int = 120) -> Path:
    """Write ``fig`` as a 256-colour palette PNG: a third of the size of matplotlib's RGBA file,
    which keeps the committed figures small, with no visible change for line plots."""
    from PIL import Image

    file = Path(file)
    file.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=dpi)
    buffer.seek(0)
    Image.open(buffer).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(
        file, "PNG", optimize=True)
    return file


def _save(fig, file: Path, integer_x: bool = False, rect=(0, 0, 1, 1)) -> Path:
    """Write ``fig`` as PNG (integer ticks on x for plots against N or a step index; ``rect``: the
    part of the figure the panels fill, the rest left to a figure legend)."""
    if integer_x:
        for ax in fig.axes:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.tight_layout(rect=rect)
    file = save_figure(fig, file)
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


# Units of the state, input and reference names the built-in plants use (axis labels).
UNITS = {"px": "m", "py": "m", "phi": "rad", "vx": "m/s", "vy": "m/s", "w": "rad/s", "v": "m/s",
         "ax": "m/s²", "delta": "rad", "dv": "m/s per step", "dw": "rad/s per step",
         "ox_rel": "m", "oy_rel": "m", "r_obs": "m"}
# Line styles of the controllers in order; IPOPT, the reference solution, is always dashed and beneath.
LEARNED_STYLES = ("-", "-.", ":", (0, (5, 1, 1, 1)))
IPOPT_STYLE = dict(ls="--", lw=1.6, alpha=0.8, zorder=2)


def _label(name: str) -> str:
    return f"{name} [{UNITS[name]}]" if name in UNITS else name


def plot_closed_loop(plant, trajectories: dict, path_name: str, file: Path) -> Path:
    """Fig. 6: the path, every state and every input over time for each controller and horizon.

    ``trajectories`` is ``{controller: {N: Trajectory}}`` for one path. Colour says the horizon,
    line style the controller: learned controllers solid (then dash-dot, dotted) on top, IPOPT
    dashed beneath them, the reference dotted black, so no line hides another; one legend below
    the panels names styles and colours (two short lists instead of one entry per run).
    For a path task the first panel is the path in the plane and the reference columns are drawn
    over the first states they track (r = [x, y, phi, v] against px, py, phi, v); a set-point
    task gets no path panel and no overlay (its reference is no path in the plane).
    """
    controllers = list(trajectories)
    horizons = sorted({n for per_n in trajectories.values() for n in per_n})
    colours = dict(zip(horizons, plt.cm.viridis(np.linspace(0.0, 0.85, max(len(horizons), 1)))))
    learned = iter(LEARNED_STYLES * len(controllers))
    styles = {name: IPOPT_STYLE if name == "ipopt" else dict(ls=next(learned), lw=1.2, zorder=3)
              for name in controllers}
    runs = [(name, n, t) for name, per_n in trajectories.items() for n, t in sorted(per_n.items())]
    path = plant.task.tracks_paths
    n_panels = int(path) + plant.n_x + plant.n_u
    cols = 3
    rows = -(-n_panels // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(5 * cols, 3 * rows + 0.5), squeeze=False)
    axes = axes.ravel()
    reference = runs[0][2].reference if runs and path else None
    dotted = dict(color="black", ls=":", lw=1.4, zorder=1)
    if path:
        if reference is not None:
            axes[0].plot(reference[:, 0], reference[:, 1], **dotted)
        for name, n, t in runs:
            axes[0].plot(t.states[:, 0], t.states[:, 1], color=colours[n], **styles[name])
        axes[0].set(xlabel="x [m]", ylabel="y [m]", title=f"{path_name}: path")
    names = list(plant.state_names) + list(plant.input_names)
    for k, name in enumerate(names):
        ax = axes[int(path) + k]
        if reference is not None and k < min(plant.n_ref, plant.n_x):
            ax.plot(np.arange(len(reference)) * plant.dt, reference[:, k], **dotted)
        for controller, n, t in runs:
            series = t.states[:, k] if k < plant.n_x else t.actions[:, k - plant.n_x]
            ax.plot(np.arange(len(series)) * plant.dt, series, color=colours[n], **styles[controller])
        ax.set(xlabel="t [s]", ylabel=_label(name), title=name)
    for ax in axes[n_panels:]:
        ax.axis("off")
    handles = [Line2D([], [], color="black", **{k: v for k, v in styles[c].items() if k != "zorder"}, label=c)
               for c in controllers]
    handles += [Line2D([], [], **{k: v for k, v in dotted.items() if k != "zorder"}, label="reference")]
    handles += [Line2D([], [], color=colours[n], lw=3, label=f"N = {n}") for n in horizons]
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 8), fontsize=9, frameon=False)
    return _save(fig, file, rect=(0, 0.5 / (3 * rows + 0.5), 1, 1))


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
