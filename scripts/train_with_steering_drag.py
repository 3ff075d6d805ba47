"""``python -m train`` with the MJX vehicle's front tyre drag along the chassis (a study).

The MJX vehicle applies the front tyre's lateral force along the chassis y axis (the
small-steering-angle form of the law), so with MuJoCo's vy * w coupling a turn adds speed; on the
contact twin the force acts on the steered wheel and its component -F_yf sin(delta) slows the car
(``mjx_robots.vehicle_model(steering_drag=True)``). This runs the train command line with that
variant in place of ``vehicle:mjx`` (``plants.register_plant``), to see whether a controller
fine-tuned through it loses less on the contact twin than one fine-tuned through the law as it is.
The run folder gets ``model_variant.txt``; its config says ``vehicle`` / ``mjx`` like any MJX run.

    python scripts/train_with_steering_drag.py --plant vehicle:mjx [train arguments] --out RUN
"""
from __future__ import annotations

import sys
from pathlib import Path

from transmpc_mjx.cli import train
from transmpc_mjx.plants import compose, mjx_robots, register_plant, vehicle


def main(argv: list[str]) -> int:
    if "--out" not in argv[:-1]:
        raise SystemExit("give --out RUN: the run folder gets model_variant.txt beside its config")
    out = Path(argv[argv.index("--out") + 1])
    register_plant("vehicle", "mjx", lambda: compose(mjx_robots.vehicle_model(steering_drag=True), vehicle.make_task()))
    code = train.main(argv)
    if code == 0:
        (out / "model_variant.txt").write_text("vehicle:mjx with steering_drag=True (scripts/train_with_steering_drag.py)\n")
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
