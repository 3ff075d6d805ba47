"""``python -m eval`` in a checkout: the command line of :mod:`transmpc_mjx.cli.eval`."""
import sys

from transmpc_mjx.cli.eval import main

sys.exit(main(prog="python -m eval"))
