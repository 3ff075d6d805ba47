"""The run folder: its layout, its text files, and what a run may do with the folder it is given.

Layout::

    config.json        the TrainConfig (every value that affects the result)
    log.jsonl          one line of metrics per chunk
    environment.jsonl  one line per process that trained here: the iteration it started from, the
                       JAX version, backend and devices, and for MJX plants the MuJoCo version and
                       the differentiation mode (which the backend chooses)
    train_state/<step> full TrainState for resuming (orbax, :mod:`transmpc_mjx.training.checkpoint`)
    policy/            parameters only, what :func:`transmpc_mjx.load_controller` reads
    best/              the policy of the iteration with the lowest validation score so far, as a
                       run folder of its own (config.json, policy/, best.json: iteration, score)

Nothing here imports jax, so :func:`plan_run` refuses a wrong folder (or a resume with another
config) at once, before anything is compiled.
"""
from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from transmpc_mjx.training.config import TrainConfig

CONFIG_FILE, LOG_FILE, POLICY_DIR, STATE_DIR = "config.json", "log.jsonl", "policy", "train_state"
ENVIRONMENT_FILE = "environment.jsonl"  # where each process of the run trained (training.run.environment)
INIT_FILE = "init_from.json"  # which policy a fine-tuned run started from (TrainConfig.init_from)
BEST_DIR, BEST_FILE = "best", "best.json"  # the policy chosen by the validation score, and why


def swap_siblings(target: Path) -> tuple[Path, Path]:
    """(staging, old): the temporary folders beside ``target`` while it is replaced."""
    return target.with_name(f".{target.name}.tmp"), target.with_name(f".{target.name}.old")


RUN_ENTRIES = (CONFIG_FILE, LOG_FILE, ENVIRONMENT_FILE, POLICY_DIR, STATE_DIR, INIT_FILE, BEST_DIR,
               *(sibling.name for folder in (POLICY_DIR, BEST_DIR) for sibling in swap_siblings(Path(folder))))


# ----------------------------------------------------------------------------------- text files
def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename, with the mode a plain
    ``open`` would give (mkstemp makes 0600 files, which colleagues could not read)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def save_config(run_dir: Path, config: TrainConfig) -> None:
    write_text_atomic(Path(run_dir) / CONFIG_FILE, config.to_json())


def load_config(run_dir: Path) -> TrainConfig:
    """The run's TrainConfig; a missing or damaged config.json is a ValueError naming the file."""
    path = Path(run_dir) / CONFIG_FILE
    if not path.is_file():
        raise ValueError(f"{run_dir} is not a TransMPC run folder (no {CONFIG_FILE})")
    text = path.read_text()
    try:
        json.loads(text)
    except json.JSONDecodeError as error:
        state = "empty" if not text.strip() else f"not valid JSON ({error}; truncated?)"
        raise ValueError(f"{path} is damaged: {state}") from None
    try:
        return TrainConfig.from_json(text)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path} is damaged: {error}") from None


def append_log(run_dir: Path, record: dict, name: str = LOG_FILE) -> None:
    """Append ``record`` as one JSON line to the run's ``name`` (the metrics log by default)."""
    with (Path(run_dir) / name).open("a") as fh:
        fh.write(json.dumps(record) + "\n")


def truncate_log(run_dir: Path, step: int) -> None:
    """Drop log lines written after ``step`` (a resumed run rewrites them)."""
    path = Path(run_dir) / LOG_FILE
    if path.is_file():
        kept = [line for line in path.read_text().splitlines() if line and json.loads(line)["step"] <= step]
        write_text_atomic(path, "".join(line + "\n" for line in kept))


def truncate_best(run_dir: Path, step: int) -> float:
    """Drop ``run_dir/best`` if it is from an iteration after ``step`` (as :func:`truncate_log`
    drops log lines: a resumed run repeats those iterations and chooses again); the validation
    score of the ``best/`` left, infinity if none is."""
    folder = Path(run_dir) / BEST_DIR
    if not (folder / BEST_FILE).is_file():
        return float("inf")
    chosen = json.loads((folder / BEST_FILE).read_text())
    if chosen["step"] > step:
        shutil.rmtree(folder)
        return float("inf")
    return chosen["val_score"]


def recover_swaps(run_dir: Path) -> None:
    """Put back ``policy/`` or ``best/`` where a run was killed between the two renames that
    replace it (``checkpoint._replace_folder``): the old folder is then still beside it."""
    for name in (POLICY_DIR, BEST_DIR):
        target = Path(run_dir) / name
        old = swap_siblings(target)[1]
        if old.is_dir() and not target.exists():
            os.replace(old, target)


# ----------------------------------------------------------------------------- the folder's state
def checkpoint_steps(run_dir: Path) -> list[int]:
    """Steps of the finished training-state checkpoints (orbax renames a step's folder to its
    number only once it is complete)."""
    folder = Path(run_dir) / STATE_DIR
    if not folder.is_dir():
        return []
    return sorted(int(p.name) for p in folder.iterdir() if p.is_dir() and p.name.isdigit())


def holds_run(run_dir: Path) -> bool:
    return any((Path(run_dir) / entry).exists() for entry in RUN_ENTRIES)


def config_differences(saved: TrainConfig, requested: TrainConfig) -> list[str]:
    """``key: saved -> requested`` for every value that differs (nested dicts key by key)."""
    def flat(config):
        items = {}
        for key, value in dataclasses.asdict(config).items():
            if isinstance(value, dict):
                items.update({f"{key}.{k}": v for k, v in value.items()} or {key: {}})
            else:
                items[key] = value
        return items

    old, new = flat(saved), flat(requested)
    missing = "(unset)"
    return [f"{key}: {json.dumps(old.get(key, missing))} -> {json.dumps(new.get(key, missing))}"
            for key in sorted(old.keys() | new.keys()) if old.get(key, missing) != new.get(key, missing)]


@dataclass(frozen=True)
class Plan:
    """What a run does with its folder.

    Attributes:
      restore: continue from the last checkpoint (``step``).
      clear: delete the run the folder holds first (``overwrite``).
      note: a line for the user about what happens (None: a plain fresh start).
    """

    restore: bool
    clear: bool
    step: int = 0
    note: str | None = None


def plan_run(run_dir: str | Path, config: TrainConfig, resume: bool = False, overwrite: bool = False) -> Plan:
    """Check ``run_dir`` for a run of ``config`` and say what the run will do with it.

    A fresh run needs a new or empty folder, or ``overwrite`` (which deletes only the run's own
    entries). ``resume`` needs a folder holding a run of the same config; one killed before its
    first checkpoint starts from iteration 0. Raises ValueError naming the problem.
    """
    run_dir = Path(run_dir)
    if resume and overwrite:
        raise ValueError("--resume continues a run and --overwrite deletes it: choose one")
    if run_dir.exists() and not run_dir.is_dir():
        raise ValueError(f"run folder {run_dir} is a file, not a folder")
    if not holds_run(run_dir):
        if resume:
            raise ValueError(f"cannot resume {run_dir}: it holds no run (no {CONFIG_FILE}); "
                             f"drop --resume to start one")
        if run_dir.is_dir() and any(run_dir.iterdir()):
            raise ValueError(f"run folder {run_dir} is not empty and holds no run: choose a new or empty folder")
        return Plan(restore=False, clear=False)
    steps = checkpoint_steps(run_dir)
    if overwrite:
        return Plan(restore=False, clear=True, note=f"--overwrite: deleting the run in {run_dir} and starting over")
    if not resume:
        held = f"a checkpoint at iteration {steps[-1]}" if steps else "no checkpoint yet"
        raise ValueError(f"{run_dir} already holds a run ({held}): --resume continues it, --overwrite starts it "
                         f"over, or choose another --out")
    differences = config_differences(load_config(run_dir), config)
    if differences:
        raise ValueError(f"cannot resume {run_dir}: the requested config differs from its {CONFIG_FILE} in "
                         f"{'; '.join(differences)} (--overwrite starts over with the new config)")
    if not steps:
        return Plan(restore=False, clear=True, note=f"{run_dir} holds no checkpoint yet: starting its run from iteration 0")
    return Plan(restore=True, clear=False, step=steps[-1],
                note=f"resuming {run_dir} from iteration {steps[-1]} of {config.steps}")


def clear_run(run_dir: Path) -> None:
    """Delete the run entries of ``run_dir`` (and nothing else the folder may hold)."""
    for entry in RUN_ENTRIES:
        path = Path(run_dir) / entry
        if path.is_dir():
            shutil.rmtree(path)
        elif path.exists():
            path.unlink()
