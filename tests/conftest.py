"""Shared fixtures: one tiny trained run per test session (compiling is the expensive part)."""
from __future__ import annotations

import pytest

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
