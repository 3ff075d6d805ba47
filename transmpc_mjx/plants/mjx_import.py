"""``mjx``: MuJoCo MJX, imported without the two lines it prints on every import where its
optional GPU backend is absent ("Failed to import warp", "Failed to import mujoco_warp"; plain
prints in ``mujoco.mjx.warp``, not a logger or a warning that could be filtered). Anything
else printed during the import is passed on.
"""
import contextlib
import io
import sys

_NOTICES = ("Failed to import warp:", "Failed to import mujoco_warp:")

_printed = io.StringIO()
with contextlib.redirect_stdout(_printed):
    from mujoco import mjx
sys.stdout.write("".join(line for line in _printed.getvalue().splitlines(keepends=True)
                         if not line.startswith(_NOTICES)))

__all__ = ["mjx"]
