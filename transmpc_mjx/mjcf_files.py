"""Where the shipped robots and example plant specs are, found without importing MuJoCo or jax
(the command lines list the examples in ``--help``).

``mjcf/`` of a source checkout, else the copy a wheel installs as ``transmpc_mjx/mjcf``
(pyproject maps it). Example specs (``mjcf/examples/<name>.toml``) load by name:
``--plant cartpole``.
"""
from __future__ import annotations

from pathlib import Path


def _mjcf_dir() -> Path:
    here = Path(__file__).resolve().parent
    return here.parent / "mjcf" if (here.parent / "mjcf").is_dir() else here / "mjcf"


MJCF_DIR = _mjcf_dir()
EXAMPLES_DIR = MJCF_DIR / "examples"


def example_specs() -> dict[str, Path]:
    """``{name: spec file}`` of the shipped example plants."""
    return {path.stem: path for path in sorted(EXAMPLES_DIR.glob("*.toml"))}
