"""Command-line front end for training: ``python -m train --help``."""
