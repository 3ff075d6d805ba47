"""Shared fixtures: one tiny trained run per test worker (compiling is the expensive part).

Compiling dominates the suite's time, so each worker keeps one persistent JAX compilation cache,
shared with the subprocesses it starts: tests that build the same program (the tiny preset in
process and through the CLI, a run and its resume) compile it once. The cache holds the same
executables a fresh compile gives, so no result changes.
"""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import pytest

if "JAX_COMPILATION_CACHE_DIR" not in os.environ:  # set before jax is imported, so children inherit it
    os.environ["JAX_COMPILATION_CACHE_DIR"] = tempfile.mkdtemp(prefix="transmpc-jax-cache-")
    atexit.register(shutil.rmtree, os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)
if "PYTEST_XDIST_WORKER" in os.environ:  # each worker its own folder: JAX's cache writes are not locked
    os.environ["JAX_COMPILATION_CACHE_DIR"] = os.path.join(os.environ["JAX_COMPILATION_CACHE_DIR"],
                                                           os.environ["PYTEST_XDIST_WORKER"])
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES", "0")
# The train CLI remembers compile times in the user's cache folder: tests keep theirs apart.
os.environ["XDG_CACHE_HOME"] = os.path.join(os.environ["JAX_COMPILATION_CACHE_DIR"], "xdg")

from transmpc_mjx.training import preset_config, train


@pytest.fixture(scope="session")
def tiny_config():
    return preset_config("tiny")


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory, tiny_config):
    """A run folder trained with the ``tiny`` preset (config.json, policy/, train_state/, log)."""
    run_dir = tmp_path_factory.mktemp("runs") / "vehicle-transmpc-tiny"
    result = train(tiny_config, run_dir)
    return run_dir, result
