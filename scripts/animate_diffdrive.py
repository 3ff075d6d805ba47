"""Animation of the MuJoCo diffdrive robot avoiding obstacles under a learned controller (GIF).

The closed loop runs on the analytic model of the checkpoint's variant (``python -m eval
obstacles`` does the same); the robot of ``mjcf/diffdrive.xml`` is then posed along the driven
trajectory in a scene with the obstacles (grey cylinders), their safety margins (red discs of
radius r + r_safe, which the robot's footprint circle of radius r_ego must not touch: l_c >= 0),
the reference path (green) and the trace driven so far (blue), and rendered offscreen. Needs an OpenGL context without a display (EGL):

    MUJOCO_GL=egl python scripts/animate_diffdrive.py RUN [--scenario 0 --seed 0 | --path CSV --obstacles CSV]
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402  (MUJOCO_GL must be set before import)
import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
OBSTACLE_HEIGHT = 0.5  # m


def build_scene(scenario) -> mujoco.MjModel:
    """``diffdrive.xml`` with the scenario's obstacles, safety circles and reference path added."""
    from transmpc_mjx.plants.diffdrive import R_SAFE

    spec = mujoco.MjSpec.from_file(str(ROOT / "mjcf" / "diffdrive.xml"))
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 720
    world = spec.worldbody
    floor = spec.geom("floor")  # a plain floor: the checker texture aliases and bloats the GIF
    floor.material, floor.rgba = "", [0.42, 0.45, 0.48, 1]
    for i, (ox, oy, r) in enumerate(scenario.obstacles):
        world.add_geom(name=f"obstacle_{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r, OBSTACLE_HEIGHT / 2, 0],
                       pos=[ox, oy, OBSTACLE_HEIGHT / 2], rgba=[0.35, 0.35, 0.38, 1])
        world.add_geom(name=f"safety_{i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[r + R_SAFE, 0.002, 0],
                       pos=[ox, oy, 0.003], rgba=[0.9, 0.15, 0.1, 0.35])
    curve = scenario.path.curve[:: max(1, len(scenario.path.curve) // 150)]
    for i, (a, b) in enumerate(zip(curve[:-1], curve[1:])):
        world.add_geom(name=f"path_{i}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[0.012, 0, 0],
                       fromto=[a[0], a[1], 0.006, b[0], b[1], 0.006], rgba=[0.1, 0.6, 0.2, 1])
    return spec.compile()


def _add_segment(scene: mujoco.MjvScene, a, b, width: float, rgba) -> None:
    """A capsule from ``a`` to ``b`` (x, y) just above the floor, added to the rendered scene."""
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, width, np.array([a[0], a[1], 0.012]),
                         np.array([b[0], b[1], 0.012]))
    scene.ngeom += 1


def render_frames(model: mujoco.MjModel, states: np.ndarray, every: int, width: int, height: int,
                  distance: float, elevation: float, azimuth: float) -> list[np.ndarray]:
    """One frame per ``every`` control steps: the robot at [px, py, phi], the camera following it."""
    data = mujoco.MjData(model)
    camera = mujoco.MjvCamera()
    camera.distance, camera.elevation, camera.azimuth = distance, elevation, azimuth
    frames = []
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for k in range(0, len(states), every):
            data.qpos[:3] = states[k, :3]
            mujoco.mj_forward(model, data)
            ahead = 0.8 * np.array([np.cos(states[k, 2]), np.sin(states[k, 2])])  # show what comes
            camera.lookat[:] = [states[k, 0] + ahead[0], states[k, 1] + ahead[1], 0.1]
            renderer.update_scene(data, camera=camera)
            for a, b in zip(states[:k, :2], states[1:k + 1, :2]):
                _add_segment(renderer.scene, a, b, 0.015, [0.1, 0.35, 0.95, 1])
            frames.append(renderer.render().copy())
    return frames


def write_gif(frames: list[np.ndarray], file: Path, fps: float) -> None:
    """An optimised, looping GIF (one shared adaptive palette)."""
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    palette = images[len(images) // 2].quantize(colors=128, method=Image.Quantize.MEDIANCUT)
    quantised = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    file.parent.mkdir(parents=True, exist_ok=True)
    quantised[0].save(file, save_all=True, append_images=quantised[1:], duration=int(round(1000 / fps)), loop=0,
                      optimize=True)


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoint", type=Path, help="run folder of a diffdrive controller")
    parser.add_argument("--scenario", type=int, default=0, help="index of the seeded scenario (python -m eval obstacles)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the scenarios")
    parser.add_argument("--path", type=Path, help="user path CSV t,x,y[,phi][,v] (with --obstacles) instead")
    parser.add_argument("--obstacles", type=Path, help="user obstacle CSV x,y,r")
    parser.add_argument("--horizon", type=int, default=20, help="horizon N (at most the controller's N_max)")
    parser.add_argument("--steps", type=int, default=250, help="closed-loop steps (10 Hz)")
    parser.add_argument("--every", type=int, default=2, help="control steps per frame")
    parser.add_argument("--speedup", type=float, default=2.0, help="playback speed relative to real time")
    parser.add_argument("--size", type=int, nargs=2, default=[480, 300], metavar=("W", "H"), help="frame size")
    parser.add_argument("--camera", type=float, nargs=3, default=[4.5, -50.0, 60.0],
                        metavar=("DISTANCE", "ELEVATION", "AZIMUTH"), help="free camera following the robot")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "diffdrive_avoidance.gif")
    args = parser.parse_args(argv)
    if (args.path is None) != (args.obstacles is None):
        parser.error("--path and --obstacles go together")
    if args.every < 1 or args.steps < 1 or args.horizon < 1 or args.scenario < 0:
        parser.error("--every, --steps and --horizon must be >= 1, --scenario >= 0")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    from transmpc_mjx import load_controller
    from transmpc_mjx.evaluation import obstacles as study

    try:
        controller = load_controller(args.checkpoint)
        n_rows = args.steps + max(args.horizon, controller.n_max) + 1
        if args.path is not None:
            scenario = study.load_scenario(args.path, args.obstacles, n_rows)
        else:
            scenario = study.make_scenarios(args.scenario + 1, args.seed, args.steps, n_rows)[args.scenario]
        result = study.run_obstacle_study({"policy": controller}, scenarios=[scenario], horizon=args.horizon,
                                          n_steps=args.steps, keep_trajectories=True)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    metrics = result["runs"]["policy"][0]
    states = result["trajectories"]["policy"][0].states
    frames = render_frames(build_scene(scenario), states, args.every, *args.size, *args.camera)
    write_gif(frames, args.out, fps=args.speedup / (args.every * controller.plant.dt))
    print(f"{scenario.name}: min clearance {metrics['min_clearance']:.3f} m, collided {metrics['collided']}, "
          f"returned {metrics['returned']}; {len(frames)} frames -> {args.out} ({args.out.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
