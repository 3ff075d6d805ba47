"""The command lines: ``transmpc-train`` / ``transmpc-eval`` once installed, ``python -m train`` /
``python -m eval`` in a checkout (thin shims over these modules).

Importing a CLI module is cheap (no jax, Flax or MuJoCo): ``--help`` and the checks of the
arguments and the run folder come before anything is compiled.
"""
