"""docs/spec-format.md stays the reference of the format: it documents every key the reader
accepts, and its complete examples are the shipped spec files (comments aside)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

from transmpc_mjx.plants.mjx_plant import MJCF_DIR
from transmpc_mjx.plants.spec.schema import SECTIONS

PAGE = (Path(__file__).resolve().parents[1] / "docs" / "spec-format.md").read_text()


def test_every_key_is_documented():
    documented = set(re.findall(r"^\| `([a-z_]+)`(?: or `([a-z_]+)`)?", PAGE, flags=re.M))
    names = {name for pair in documented for name in pair if name} | set(re.findall(r"`\[([a-z.]+)\]`", PAGE))
    names |= {key for pairs in re.findall(r"^\| `([a-z_]+)`, `([a-z_]+)`", PAGE, flags=re.M) for key in pairs}
    missing = {f"{section or 'top level'}: {key}" for section, keys in SECTIONS.items() for key in keys
               if key not in names and f"cost.{key}" not in names}
    assert not missing, sorted(missing)


@pytest.mark.parametrize("name", ["cartpole", "arm", "rover"])
def test_examples_on_the_page_are_the_shipped_files(name):
    text = (MJCF_DIR / "examples" / f"{name}.toml").read_text()
    body = "\n".join(re.sub(r"\s+#.*$", "", line) for line in text.splitlines() if not line.startswith("#")).strip()
    block = re.search(rf"```toml\n(name = \"{name}\".*?)```", PAGE, flags=re.S)
    assert block is not None and block.group(1).strip() == body
