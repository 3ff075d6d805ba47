"""The names the command lines offer, for ``--help`` without importing jax.

Plant names come from the one naming scheme itself (``plants.naming``, which imports no jax).
The other registries (``policies.list_policies``, ``references``) stay the authority for their
names: arguments are checked there, and ``tests/test_cli.py`` checks that these lists match them.
"""
from transmpc_mjx.plants import naming

POLICIES = ("transmpc", "mlp", "bigru", "mamba", "ttt")
PATHS = ("sine", "dlc")
VALIDATION_PATHS = ("arc", "s-curve", "lane-change", "speed-ramp", "plan-mismatch")


def plant_help(kinds: tuple[str, ...] = naming.KINDS) -> str:
    """The plant names on models of ``kinds``, for a --plant help."""
    return (f"plant <task>[:<model>]: {', '.join(naming.list_names(kinds))}, or a plant spec .toml file "
            "(python -m eval plants lists them)")


def paths_help() -> str:
    return (f"benchmark paths ({', '.join(PATHS)}), validation paths ({', '.join(VALIDATION_PATHS)}) "
            f"and/or CSV files t,x,y[,phi][,v]")
