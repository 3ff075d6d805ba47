"""Online MPC solvers used as the ground truth for learned explicit MPC."""
from transmpc_mjx.mpc.ipopt import IpoptFailure, IpoptMPC, IpoptOptions, horizon_cost, symbolic_model

__all__ = ["IpoptFailure", "IpoptMPC", "IpoptOptions", "horizon_cost", "symbolic_model"]
