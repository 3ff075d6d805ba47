"""``python -m train`` in a checkout: the command line of :mod:`transmpc_mjx.cli.train`."""
import sys

from transmpc_mjx.cli.train import main

sys.exit(main(prog="python -m train"))
