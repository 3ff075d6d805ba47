"""python -m train as a user runs it (subprocesses): run folders, progress, file modes, refusals."""
import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from transmpc_mjx.cli.train import Progress, default_out, main, make_config, parse_args
from transmpc_mjx.training import preset_config, run_folder

ROOT = Path(__file__).resolve().parents[1]


def train_cli(*args, cwd=ROOT, umask=None):
    """``python -X importtime -m train ARGS`` (the import log tells whether jax was loaded)."""
    return subprocess.run([sys.executable, "-X", "importtime", "-m", "train", *map(str, args)], cwd=cwd,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True, timeout=1200,
                          preexec_fn=None if umask is None else (lambda: os.umask(umask)))


def imported(done, module: str) -> bool:
    return any(line.rstrip().endswith(f"| {module}") for line in done.stderr.splitlines())


def messages(done) -> str:
    return "\n".join(line for line in done.stderr.splitlines() if not line.startswith("import time:"))


def killed_run(folder: Path, config, checkpoint_step=None) -> None:
    """What a killed run leaves: config and log, and a checkpoint if it got that far."""
    run_folder.save_config(folder, config)
    run_folder.append_log(folder, {"step": 0, "eval_cost_per_step": 9.9})
    (folder / run_folder.STATE_DIR).mkdir()
    if checkpoint_step is not None:
        (folder / run_folder.STATE_DIR / str(checkpoint_step)).mkdir()


def test_a_run_killed_before_its_first_checkpoint_resumes_from_the_start(tmp_path):
    """The one training of this file: --resume of a checkpoint-less run starts it; the output,
    the progress messages and the files' modes (the umask's, 0644 here) are a normal run's."""
    out = tmp_path / "run"
    killed_run(out, make_config(parse_args(["--preset", "tiny"])))  # the tiny_run's config: compiled once
    done = train_cli("--preset", "tiny", "--out", out, "--resume", umask=0o022)
    assert done.returncode == 0, messages(done)
    err = messages(done)
    assert "holds no checkpoint yet: starting its run from iteration 0" in err
    assert "compiling (about" in err and "compiled in" in err
    assert "Failed to import" not in done.stdout + err
    assert "transmpc: " in done.stdout and "TransMPC's" not in done.stdout  # not compared with itself
    assert "sine" in done.stdout and "dlc" in done.stdout and "mean |dy|" in done.stdout
    assert f"checkpoint: {out}" in done.stdout
    best = json.loads((out / "best" / "best.json").read_text())
    assert f"best on the validation paths: iteration {best['step']} " in done.stdout and best["step"] in (0, 100, 200)
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [0, 100, 200] and log[0]["eval_cost_per_step"] != 9.9  # the stale line is gone
    assert log[1]["compile_seconds"] > 0 and "compile_seconds" not in log[2]
    config = json.loads((out / "config.json").read_text())
    assert config["steps"] == 200 and config["dynamics"] == "analytic"
    files = [p for p in out.rglob("*") if p.is_file()]
    assert (out / "config.json") in files and any(p.parent.name == "d" for p in files)
    assert {oct(stat.S_IMODE(p.stat().st_mode)) for p in files} == {"0o644"}


REFUSALS = [  # (what the folder holds, extra arguments, message)
    ("checkpoint", [], "already holds a run (a checkpoint at iteration 100): --resume continues it, --overwrite"),
    ("killed", [], "already holds a run (no checkpoint yet)"),
    ("checkpoint", ["--resume", "--seed", "3"], "differs from its config.json in seed: 0 -> 3"),
    ("checkpoint", ["--resume", "--set", "model={\"d_embed\": 32}"], "model.d_embed: 16 -> 32"),
    ("nothing", ["--resume"], "holds no run (no config.json); drop --resume"),
    ("other files", [], "is not empty and holds no run"),
    ("a file", [], "is a file, not a folder"),
]


@pytest.mark.parametrize("holds, extra, message", REFUSALS, ids=[" ".join([r[0], *r[1]]) for r in REFUSALS])
def test_run_folder_refusals_come_before_jax_is_imported(tmp_path, holds, extra, message):
    out = tmp_path / "run"
    config = preset_config("tiny", steps=100)
    if holds in ("checkpoint", "killed"):
        killed_run(out, config, 100 if holds == "checkpoint" else None)
    elif holds == "other files":
        out.mkdir()
        (out / "notes.txt").write_text("mine")
    elif holds == "a file":
        out.write_text("")
    done = train_cli("--preset", "tiny", "--steps", "100", "--out", out, *extra)
    assert done.returncode == 2 and message in messages(done), messages(done)
    assert not imported(done, "jax") and "compiling" not in messages(done)


def test_overwrite_deletes_only_the_run(tmp_path):
    out = tmp_path / "run"
    killed_run(out, preset_config("tiny", steps=100), 100)
    (out / "notes.txt").write_text("mine")
    plan = run_folder.plan_run(out, preset_config("tiny"), overwrite=True)
    assert plan.clear and not plan.restore and "--overwrite" in plan.note
    run_folder.clear_run(out)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    done = train_cli("--preset", "tiny", "--out", out, "--resume", "--overwrite")
    assert done.returncode == 2 and "not allowed with argument" in done.stderr


def test_a_changed_run_gets_its_own_default_folder(tmp_path):
    """--steps/--seed/--set runs never land in (and later block) the preset's own folder."""
    folder = lambda *argv: str(default_out(parse_args(argv), make_config(parse_args(argv))))
    assert folder("--preset", "tiny") == "runs/vehicle-transmpc-tiny"
    assert folder("--preset", "tiny", "--steps", "50") == "runs/vehicle-transmpc-tiny-steps50"
    assert folder("--dynamics", "mjx", "--seed", "2", "--set", "batch_size=512") == \
        "runs/vehicle-mjx-transmpc-default-batch_size512-seed2"
    tuned = ("--preset", "tiny", "--init-from", "checkpoints/vehicle-transmpc-default")
    assert make_config(parse_args(tuned)).init_from == "checkpoints/vehicle-transmpc-default"
    assert folder(*tuned).startswith("runs/vehicle-transmpc-tiny-init_from")
    model = folder("--set", 'model={"d_embed": 32, "n_heads": 2, "d_ff": 64, "n_layers": 1}')
    assert model.startswith("runs/vehicle-transmpc-default-model") and len(model) < 50
    assert folder("--set", 'model={"d_embed": 32, "n_heads": 2, "d_ff": 64, "n_layers": 2}') != model
    done = train_cli("--preset", "tiny", "--steps", "50", "--resume", cwd=tmp_path)  # what a user sees
    assert done.returncode == 2 and "cannot resume runs/vehicle-transmpc-tiny-steps50" in messages(done)


def test_progress_says_compiling_then_times_from_the_first_chunk(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    config = preset_config("tiny", steps=400)  # chunks of 100
    progress = Progress(config, "training")
    assert "training: compiling (about 80 s on a 2-core CPU shared with other jobs) ..." in capsys.readouterr().err
    record = {"step": 100, "seconds": 2.0, "compile_seconds": 80.0, "loss": 1.0, "eval_cost_per_step": 0.5,
              "skipped": 0.0, "val_ratio": 1.25}
    progress(record)
    d = progress.bar.format_dict
    assert (d["n"] - d["initial"]) / d["elapsed"] == pytest.approx(50.0, rel=0.2)  # 100 in 2 s, not in 82 s
    progress({**record, "step": 200})
    err = capsys.readouterr().err
    assert "compiled in 80 s" in err and "val_ratio=1.250" in err and "<00:0" in err  # seconds left, not minutes
    progress({k: v for k, v in {**record, "step": 400}.items() if k != "val_ratio"})  # records without it
    assert progress.bar.n == 400
    Progress(config, "again")
    assert "again: compiling (about 80 s, as last time on this machine) ..." in capsys.readouterr().err


def test_a_misspelt_model_key_is_refused():
    done = train_cli("--preset", "tiny", "--set", 'model={"mirorr": true}', "--out", "/nonexistent/x")
    assert done.returncode == 2
    assert "unknown model key(s) ['mirorr']" in messages(done) and "mirror" in messages(done)


@pytest.mark.parametrize("argv, message", [
    (["--plant", "boat"], "unknown plant 'boat'"),
    (["--policy", "lstm"], "unknown policy 'lstm'"),
    (["--set", "nonsense=3"], "unknown config option"),
    (["--set", "novalue"], "KEY=VALUE"),
    (["--resume"], "holds no"),
    (["--init-from", "no/such/run"], "--init-from no/such/run: no trained policy there"),
    (["--set", 'physics={"tyre_frame": "wheel"}'], "the analytic model of 'vehicle' takes no model options ['tyre_frame']"),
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
    config = make_config(parse_args(["--preset", "tiny", "--steps", "40"]))
    assert (config.steps, config.chunk, config.checkpoint_every) == (40, 40, 40)
    config = make_config(parse_args(["--preset", "paper", "--steps", "19000"]))
    assert (config.steps, config.chunk, config.checkpoint_every) == (19000, 500, 2500)
