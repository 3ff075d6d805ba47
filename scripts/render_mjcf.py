"""Offscreen renders of the MJCF robots for the README: ``docs/img/<robot>.png``.

Each robot is posed mid-manoeuvre (the car steering at 0.3 rad, the diffdrive robot turning) and
shot from its tracking camera and from a three-quarter view. Needs an OpenGL context without a
display: run with ``MUJOCO_GL=egl`` (GPU machines) or ``MUJOCO_GL=osmesa``:

    MUJOCO_GL=egl python scripts/render_mjcf.py [--out docs/img]
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402  (MUJOCO_GL must be set before import)
import numpy as np  # noqa: E402

MJCF_DIR = Path(__file__).resolve().parents[1] / "mjcf"
# robot -> (joint positions to set, free-camera lookat, distance, azimuth, elevation)
SCENES = {
    "vehicle": ({"yaw": 0.35, "steer_fl": 0.3, "steer_fr": 0.3}, (0.0, 0.0, 0.5), 8.5, 250.0, -16.0),
    "diffdrive": ({"yaw": 0.5}, (0.0, 0.0, 0.15), 2.2, 220.0, -22.0),
}


def render(robot: str, out: Path, width: int = 1280, height: int = 720) -> list[Path]:
    model = mujoco.MjModel.from_xml_path(str(MJCF_DIR / f"{robot}.xml"))
    data = mujoco.MjData(model)
    joints, lookat, distance, azimuth, elevation = SCENES[robot]
    for name, value in joints.items():
        data.qpos[model.joint(name).qposadr[0]] = value
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:], camera.distance, camera.azimuth, camera.elevation = lookat, distance, azimuth, elevation
    written = []
    with mujoco.Renderer(model, height=height, width=width) as renderer:
        for suffix, view in (("", camera), ("_track", "track")):
            renderer.update_scene(data, camera=view)
            path = out / f"{robot}{suffix}.png"
            _write_png(path, renderer.render())
            written.append(path)
    return written


def _write_png(path: Path, pixels: np.ndarray) -> None:
    import matplotlib.image

    path.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(path, pixels)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "img")
    args = parser.parse_args(argv)
    for robot in SCENES:
        for path in render(robot, args.out):
            print(path)


if __name__ == "__main__":
    main()
