"""The names the command lines offer, for ``--help`` without importing jax.

The registries (``plants.list_plants``, ``policies.list_policies``, ``references``) stay the
authority: arguments are checked there, and ``tests/test_cli.py`` checks that these lists
match them. Example plant specs are read from the shipped folder itself.
"""
from transmpc_mjx.mjcf_files import example_specs

PLANTS = ("vehicle", "diffdrive", "diffdrive-smooth")  # each with "analytic" and "mjx" dynamics
POLICIES = ("transmpc", "mlp", "bigru", "mamba", "ttt")
PATHS = ("sine", "dlc")
VALIDATION_PATHS = ("arc", "s-curve", "lane-change", "speed-ramp", "plan-mismatch")


def plant_help() -> str:
    return (f"a registered plant ({', '.join(PLANTS)}), a shipped example spec "
            f"({', '.join(example_specs())}; --dynamics mjx) or a plant spec .toml file")


def paths_help() -> str:
    return (f"benchmark paths ({', '.join(PATHS)}), validation paths ({', '.join(VALIDATION_PATHS)}) "
            f"and/or CSV files t,x,y[,phi][,v]")
