"""python -m train: the main job's command line on a tiny config, and its error messages."""
import json

import pytest

from transmpc_mjx.cli.train import main


def test_train_cli_tiny_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["--preset", "tiny", "--steps", "100", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"checkpoint: {out}" in printed
    assert "sine" in printed and "dlc" in printed and "mean |dy|" in printed
    config = json.loads((out / "config.json").read_text())
    assert config["steps"] == 100 and config["dynamics"] == "analytic"
    assert (out / "policy").is_dir()
    assert len((out / "log.jsonl").read_text().splitlines()) == 2  # step 0 and one chunk


@pytest.mark.parametrize("argv, message", [
    (["--plant", "boat"], "unknown plant 'boat'"),
    (["--policy", "lstm"], "unknown policy 'lstm'"),
    (["--set", "nonsense=3"], "unknown config option"),
    (["--set", "novalue"], "KEY=VALUE"),
    (["--resume"], "holds no"),
])
def test_train_cli_bad_input(tmp_path, capsys, argv, message):
    assert main(argv + ["--preset", "tiny", "--out", str(tmp_path / "x"), "--no-summary"]) == 2
    assert message in capsys.readouterr().err


def test_unknown_preset_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--preset", "huge"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'huge'" in capsys.readouterr().err


def test_steps_override_fits_the_chunk():
    from transmpc_mjx.cli.train import make_config, parse_args

    config = make_config(parse_args(["--preset", "tiny", "--steps", "40"]))
    assert (config.steps, config.chunk, config.checkpoint_every) == (40, 40, 40)
    config = make_config(parse_args(["--preset", "paper", "--steps", "19000"]))
    assert (config.steps, config.chunk, config.checkpoint_every) == (19000, 500, 2500)
