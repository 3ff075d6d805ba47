"""Online MPC solvers used as the ground truth for learned explicit MPC.

:class:`IpoptMPC` solves the analytic model's NLP (CasADi symbolic, exact derivatives);
:class:`~transmpc_mjx.mpc.mjx_ipopt.MjxIpoptMPC` solves it on any plant's JAX ``step`` (MJX
physics) through a CasADi callback. :func:`ipopt_for` picks the one a plant supports.
"""
from transmpc_mjx.mpc.ipopt import IpoptFailure, IpoptMPC, IpoptOptions, horizon_cost, symbolic_model
from transmpc_mjx.plants.base import Plant


def ipopt_for(plant: Plant, n_max: int, options: IpoptOptions | None = None, name: str = "ipopt") -> IpoptMPC:
    """IPOPT MPC on ``plant``'s own model: :class:`IpoptMPC` on its analytic ``dynamics`` when it
    has them, else :class:`~transmpc_mjx.mpc.mjx_ipopt.MjxIpoptMPC` on its JAX ``step``, in
    float64 where the plant can build itself so (``Plant.in_float64``): in float32 the rounding
    of MuJoCo's gradients can keep IPOPT from converging at all (the two-link arm example runs
    to its iteration limit at N = 10; in float64 it converges in about 150 iterations)."""
    options = options or IpoptOptions()
    if plant.dynamics is not None:
        return IpoptMPC(plant, n_max, options, name=name)
    from transmpc_mjx.mpc.mjx_ipopt import MjxIpoptMPC  # imports casadi and JAX tracing helpers

    return MjxIpoptMPC(plant if plant.in_float64 is None else plant.in_float64(), n_max, options, name=name)


__all__ = ["IpoptFailure", "IpoptMPC", "IpoptOptions", "horizon_cost", "ipopt_for", "symbolic_model"]
