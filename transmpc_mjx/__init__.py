"""TransMPC-MJX: explicit MPC with an encoder-only Transformer, trained through analytic models or
MuJoCo MJX physics, and judged against IPOPT on the same problem.

The names below load on first use, so importing the package (and the command lines'
``--help``) does not import jax.
"""
import importlib

_EXPORTS = {"Controller": "transmpc_mjx.controller", "load_controller": "transmpc_mjx.controller",
            "get_plant": "transmpc_mjx.plants", "list_plants": "transmpc_mjx.plants",
            "list_policies": "transmpc_mjx.policies", "make_policy": "transmpc_mjx.policies"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'transmpc_mjx' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
