"""Loading a run folder checks what it loads: each damaged file is named, with what is wrong."""
import json
import os
import shutil
import stat

import pytest

from transmpc_mjx import load_controller
from transmpc_mjx.training.run_folder import write_text_atomic


def truncate(path):
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def largest_array(run):
    return max((run / "policy" / "d").iterdir(), key=lambda p: p.stat().st_size)


def edit_sizes(run):
    config = json.loads((run / "config.json").read_text())
    config["model"]["d_ff"] *= 2
    (run / "config.json").write_text(json.dumps(config))


DAMAGES = [  # (damage, the file or cause the message must name)
    (lambda run: truncate(largest_array(run)), "policy is damaged: OUT_OF_RANGE"),
    (lambda run: truncate(run / "config.json"), "config.json is damaged: not valid JSON"),
    (lambda run: (run / "config.json").write_text(""), "config.json is damaged: empty"),
    (lambda run: (run / "policy" / "_METADATA").write_text(""), "policy/_METADATA is damaged: empty"),
    (lambda run: truncate(run / "policy" / "_METADATA"), "policy/_METADATA is damaged: not valid JSON"),
    (lambda run: (run / "policy" / "_METADATA").unlink(), "_METADATA is missing"),
    (edit_sizes, "policy does not match"),
    (lambda run: (run / "config.json").write_text('{"plant": "boat"}'), "config.json does not describe a policy: "
                                                                         "unknown plant 'boat'"),
]


@pytest.mark.parametrize("damage, message", DAMAGES, ids=[d[1] for d in DAMAGES])
def test_a_damaged_run_folder_is_named(tiny_run, tmp_path, damage, message):
    run = tmp_path / "run"
    shutil.copytree(tiny_run[0], run)
    damage(run)
    with pytest.raises(ValueError) as error:
        load_controller(run)
    assert message in str(error.value) and len(str(error.value)) < 800


def test_edited_sizes_name_the_parameter_and_both_shapes(tiny_run, tmp_path):
    run = tmp_path / "run"
    shutil.copytree(tiny_run[0], run)
    edit_sizes(run)  # d_ff 16 -> 32
    with pytest.raises(ValueError) as error:
        load_controller(run)
    assert "['kernel'] is float32[16, 16] in policy/ but float32[16, 32] in the architecture" in str(error.value)


def test_a_policy_saved_on_another_device_loads_here(tiny_run, tmp_path):
    """orbax records each array's device in policy/_sharding; a run trained on a GPU must load on a
    CPU-only machine (the GPU-trained best/ of 2026-12-22 did not: "topology mismatch")."""
    import numpy as np
    run = tmp_path / "run"
    shutil.copytree(tiny_run[0], run)
    sharding = run / "policy" / "_sharding"
    on_gpu = json.dumps({"sharding_type": "SingleDeviceSharding", "device_str": "cuda:0"})  # as best/ had it
    sharding.write_text(json.dumps({key: on_gpu for key in json.loads(sharding.read_text())}))
    state, reference = np.array([0.0, 0.0, 0.0, 5.0, 0.0, 0.0]), np.array([[0.5 * (i + 1), 0.0, 0.0, 5.0] for i in range(4)])
    np.testing.assert_array_equal(load_controller(run)(state, reference), load_controller(tiny_run[0])(state, reference))


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o027, 0o640), (0o002, 0o664)])
def test_atomic_writes_keep_the_umask_mode(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        write_text_atomic(tmp_path / "config.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "config.json").stat().st_mode) == mode
