"""How far TensorFloat-32 matrix products move a controller's plans, emulated on the CPU (the third step of PLAN.md
could not run on the GPU): the policy's jaxpr is evaluated again with every ``dot_general`` operand rounded to
TensorFloat-32's 10-bit mantissa (``lax.reduce_precision``), as an H100's tensor cores round them by default. On the
200 accuracy states of seed 1, per N: the mean |u_tf32 - u_f32| of the first action as a share of each input's range,
and the first-action error against IPOPT (cached optima) of both. Forward pass only: this bounds what TF32 does to a
trained policy's output, not what it does to training.
    python docs/data/cpu-2026-12-25b-scratch/tf32_inference.py RUN     (output: tf32_inference.txt)
"""
import sys

import jax
import jax.numpy as jnp
import numpy as np
from jax.extend.core import Literal

from transmpc_mjx import load_controller
from transmpc_mjx.evaluation.accuracy import accuracy_set, ipopt_optima
from transmpc_mjx.mpc import IpoptOptions

SUB_JAXPRS = {"pjit": "jaxpr", "jit": "jaxpr", "closed_call": "call_jaxpr", "custom_jvp_call": "call_jaxpr",
              "remat": "jaxpr", "checkpoint": "jaxpr"}


def tf32(x):
    return jax.lax.reduce_precision(x, exponent_bits=8, mantissa_bits=10) if x.dtype == jnp.float32 else x


def evaluate(jaxpr, consts, *args):
    """``jaxpr`` evaluated with every matrix product's operands rounded to TensorFloat-32."""
    env = dict(zip(jaxpr.constvars, consts)) | dict(zip(jaxpr.invars, args))
    read = lambda v: v.val if isinstance(v, Literal) else env[v]
    for eqn in jaxpr.eqns:
        ins, name = [read(v) for v in eqn.invars], eqn.primitive.name
        if name in SUB_JAXPRS:
            inner = eqn.params[SUB_JAXPRS[name]]
            inner = getattr(inner, "jaxpr", inner), getattr(inner, "consts", ())
            outs = evaluate(*inner, *ins)
        else:
            if any(hasattr(p, "eqns") or hasattr(getattr(p, "jaxpr", None), "eqns") for p in eqn.params.values()):
                # a loop or branch would hide products this evaluator cannot round: refuse rather than under-round
                raise ValueError(f"the policy's program holds a {name} with a sub-program; this emulation rounds "
                                 f"only the products of {sorted(SUB_JAXPRS)} bodies")
            outs = eqn.primitive.bind(*([tf32(x) for x in ins] if name == "dot_general" else ins), **eqn.params)
            outs = outs if eqn.primitive.multiple_results else [outs]
        env.update(zip(eqn.outvars, outs))
    return [read(v) for v in jaxpr.outvars]


run = sys.argv[1]
controller = load_controller(run)
plant, policy = controller.plant, controller.policy
states, references = accuracy_set(plant, 200, 1, policy.n_max)
states, references = jnp.asarray(states, jnp.float32), jnp.asarray(references[:, :policy.n_max], jnp.float32)
span = np.asarray(plant.u_high) - np.asarray(plant.u_low)
print(f"{run}: first action on the 200 accuracy states of seed 1, shares of each input's range (ax / delta)")
for n in (1, 5, 10, 15, 20):
    batched = lambda p, s, r: jax.vmap(policy.apply, in_axes=(None, 0, 0, None))(p, s, r, n)
    closed = jax.make_jaxpr(batched)(controller.params, states, references)
    flat = jax.tree.leaves((controller.params, states, references))
    f32 = np.asarray(jax.jit(batched)(controller.params, states, references))[:, 0]
    rounded = np.asarray(jax.jit(lambda *a: evaluate(closed.jaxpr, closed.consts, *a))(*flat)[0])[:, 0]
    optimum = ipopt_optima(plant, np.asarray(states), np.asarray(references), n, IpoptOptions.tight(),
                           progress=False)["U"][:, 0]
    moved = np.abs(rounded - f32).mean(0) / span
    error = lambda u: " / ".join(f"{100 * e:.3f}" for e in np.abs(u - optimum).mean(0) / span)
    print(f"N = {n:2d}: |u_tf32 - u_f32| {100 * moved[0]:.4f} / {100 * moved[1]:.4f} %; error against IPOPT: "
          f"float32 {error(f32)} %, TF32 {error(rounded)} %")
