"""TransMPC-MJX: explicit MPC with an encoder-only Transformer, trained through analytic models or
MuJoCo MJX physics, and judged against IPOPT on the same problem."""
from transmpc_mjx.controller import Controller, load_controller
from transmpc_mjx.plants import get_plant, list_plants
from transmpc_mjx.policies import list_policies, make_policy

__all__ = ["Controller", "get_plant", "list_plants", "list_policies", "load_controller", "make_policy"]
