"""The command lines' surface: fast and informative --help, the catalogue behind it, quiet MJX,
example specs by name, and refusals of horizons a controller cannot serve."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from transmpc_mjx.cli import catalog

ROOT = Path(__file__).resolve().parents[1]


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-X", "importtime", *map(str, args)], cwd=cwd,
                          env={**os.environ, "PYTHONPATH": str(ROOT), "COLUMNS": "400"}, capture_output=True, text=True,
                          timeout=600)


def imported(done, module: str) -> bool:
    return any(line.rstrip().endswith(f"| {module}") for line in done.stderr.splitlines())


@pytest.mark.parametrize("argv, expected", [
    (["-m", "train", "--help"], ["vehicle, vehicle:mjx", "diffdrive-smooth:mjx", "cartpole", "transmpc, mlp, bigru",
                                 "(default: vehicle", "(default: transmpc)", "--overwrite", "deprecated"]),
    (["-m", "eval", "closed-loop", "--help"], ["sine, dlc", "arc", "(default: sine dlc)", "--draws",
                                               "vehicle, vehicle:mjx, vehicle:contact, diffdrive", "deprecated"]),
    (["-m", "eval", "plants"], ["| `vehicle:contact` | vehicle | contact |", "| `diffdrive-smooth:mjx` | diffdrive-smooth | mjx |",
                                "| `cartpole` | spec examples/cartpole.toml | mjx |"]),
    (["-m", "eval", "export", "--help"], ["--platforms"]),
])
def test_help_lists_choices_without_importing_jax(argv, expected):
    done = run(*argv)
    assert done.returncode == 0, done.stderr
    text = " ".join(done.stdout.split())
    assert all(" ".join(e.split()) in text for e in expected), done.stdout
    assert not any(imported(done, m) for m in ("jax", "flax", "mujoco"))


def test_the_catalogue_matches_the_registries():
    from transmpc_mjx import list_policies
    from transmpc_mjx import references

    assert sorted(catalog.POLICIES) == list_policies()
    assert catalog.PATHS == references.BUILTIN_PATHS and catalog.VALIDATION_PATHS == references.VALIDATION_PATHS


def test_mjx_imports_quietly():
    done = run("-c", "import transmpc_mjx.plants.mjx_plant")
    assert done.returncode == 0, done.stderr
    assert done.stdout == "" and "Failed to import" not in done.stderr


def test_example_specs_load_by_name():
    from transmpc_mjx.plants import resolve

    assert resolve("cartpole").name == "cartpole" and resolve("cartpole:mjx").dynamics_kind == "mjx"
    with pytest.raises(ValueError, match="plant 'cartpole' is a plant spec .*use dynamics 'mjx'"):
        resolve("cartpole:analytic")
    with pytest.raises(ValueError, match="unknown plant 'boat'; known: vehicle, .*cartpole.*; or a plant spec"):
        resolve("boat")


def test_eval_refuses_horizons_beyond_n_max(tiny_run, tmp_path):
    done = run("-m", "eval", "closed-loop", "--checkpoint", tiny_run[0], "--horizons", 4, 25, "--out", tmp_path)
    assert done.returncode == 2
    assert f"controller '{tiny_run[0].name}' serves N = 1..8 (N_max = 8); cannot run horizon(s) [25]" in done.stderr
    assert "Traceback" not in done.stderr
