"""MJCF plants stepped by MuJoCo MJX: the model, its state vector, and a differentiable ``step``.

An MJX plant is an MJCF file plus a short spec: which joints make the policy state (by name),
how an action becomes ``ctrl`` (the force law), the control period and the number of physics
sub-steps. :func:`make_step` turns that into ``step(s, u) -> s_next`` on the flat simulation
state ``s = [qpos, qvel, extra]`` (``extra``: static task data such as an obstacle position),
running the sub-steps in a ``lax.scan`` of ``mjx.step``. MuJoCo integrates the rigid-body
dynamics; the force law is explicit JAX code evaluated at every sub-step and written into
``ctrl``, so everything is jit-, vmap- and grad-friendly with a fixed iteration count (no
``while_loop`` in reverse mode; contacts are disabled in training models, so the constraint
solver has nothing to iterate on). Arrays follow JAX's default dtype: float32 in training,
float64 under ``jax.enable_x64(True)`` (build the plant inside that context).

Force laws of the built-in robots (code in :mod:`transmpc_mjx.plants.mjx_robots`):

* Vehicle (``mjcf/vehicle.xml``): linear tyres, F_yf = kf * alpha_f with the slip angle
  alpha_f = (vy + lf w) / vx - delta, and F_yr = kr * (vy - lr w) / vx, each acting along the
  chassis y axis at its axle; a longitudinal force m * ax along the chassis x axis at the CoG.
  They are MuJoCo actuators: the slip terms use an affine gain on the axle site's lateral
  velocity with ctrl = 1 / max(vx, 1 m/s), the steering term a fixed gain kf with ctrl = -delta.
  This is the continuous-time single-track model that Ge et al.'s discrete model (docs/problem.md#vehicle)
  discretises. The MJX plant differs from it by (a) discretisation: Ge takes one semi-implicit
  step of T = 0.1 s with vx frozen and positions advanced with the old velocities, MJX takes
  10 implicitfast sub-steps of 0.01 s; (b) rigid-body kinematics: MuJoCo keeps the rotating-frame
  term vy * w in the longitudinal acceleration (vx' = ax + vy w), which Ge drops; (c) the
  1 m/s floor on vx in the slip angle (Ge's model is invalid there anyway). The velocity-
  dependent gains enter MuJoCo's implicit step, which keeps the stiff lateral dynamics
  (rates up to ~300 1/s at 1 m/s) stable where an explicit force would diverge.
* Differential drive (``mjcf/diffdrive.xml``): two wheel velocity servos at the wheel contact
  points track v -/+ w * track / 2 with v, w the targets v_k + dv, w_k + dw, and a stiff lateral
  damper at the axle enforces rolling without side slip. The servos settle in ~10 ms, so one
  control step reaches the analytic model's v' = v + dv, w' = w + dw (docs/problem.md#differential-drive-robot) to ~1e-3; the
  pose then follows the exact arc instead of the explicit-Euler update.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from transmpc_mjx.mjcf_files import MJCF_DIR  # noqa: F401 (the robots' folder, read from here)
from transmpc_mjx.plants.mjx_import import mjx
from transmpc_mjx.plants.small_linalg import inline_small_linalg

SOLVER_OPTIONS = ("iterations", "ls_iterations", "integrator", "solver")


def load_model(xml_path: str | Path, timestep: float, options: dict | None = None,
               edit: Callable[[mujoco.MjSpec], None] | None = None) -> mujoco.MjModel:
    """Parse an MJCF file, set the physics time step and solver options, and check MJX supports it.

    ``edit`` may change the parsed ``MjSpec`` before it is compiled (e.g. drop visual joints).
    Raises ValueError naming the problem (missing or malformed file, unknown option, a feature MJX
    does not implement) before anything is compiled by XLA.
    """
    xml_path = Path(xml_path)
    if not xml_path.is_file():
        raise ValueError(f"MJCF file {xml_path} does not exist")
    try:
        spec = mujoco.MjSpec.from_file(str(xml_path))
        if edit is not None:
            edit(spec)
        spec.compiler.fusestatic = True  # bodies without joints merge into their parent: a smaller MJX program
        model = spec.compile()
    except ValueError as error:
        raise ValueError(f"MJCF file {xml_path} does not load: {error}") from None
    if not timestep > 0:
        raise ValueError(f"physics time step must be positive, got {timestep}")
    model.opt.timestep = timestep
    for key, value in (options or {}).items():
        if key not in SOLVER_OPTIONS:
            raise ValueError(f"unknown solver option {key!r}; supported: {', '.join(SOLVER_OPTIONS)}")
        if key == "integrator":
            names = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
                     "rk4": mujoco.mjtIntegrator.mjINT_RK4}
            if value not in names:
                raise ValueError(f"integrator {value!r} is not supported by MJX; use one of {sorted(names)}")
            value = names[value]
        elif key == "solver":
            names = {"cg": mujoco.mjtSolver.mjSOL_CG, "newton": mujoco.mjtSolver.mjSOL_NEWTON}
            if value not in names:
                raise ValueError(f"solver {value!r} is not supported by MJX; use one of {sorted(names)}")
            value = names[value]
        elif int(value) != 1:
            raise ValueError(f"{key} = {value}: reverse-mode gradients through MJX's solver loop need 1")
        setattr(model.opt, key, value)
    try:
        mjx.put_model(model)
    except NotImplementedError as error:
        raise ValueError(f"MJCF file {xml_path} uses a feature MJX does not support: {error}") from None
    return model


def joint_addresses(model: mujoco.MjModel, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """qpos and qvel addresses of one-degree-of-freedom joints (slide or hinge), found by name."""
    qpos, qvel = [], []
    for name in names:
        try:
            joint = model.joint(name).id
        except KeyError:
            known = [model.joint(i).name for i in range(model.njnt)]
            raise ValueError(f"unknown joint {name!r}; the model has {known}") from None
        if int(model.jnt_type[joint]) not in (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE)):
            raise ValueError(f"joint {name!r} is not a slide or hinge joint (a plant spec takes a free joint as "
                             "its [reference] base)")
        qpos.append(int(model.jnt_qposadr[joint]))
        qvel.append(int(model.jnt_dofadr[joint]))
    return np.asarray(qpos), np.asarray(qvel)


def actuator_ids(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """Actuator indices found by name."""
    ids = []
    for name in names:
        try:
            ids.append(model.actuator(name).id)
        except KeyError:
            known = [model.actuator(i).name for i in range(model.nu)]
            raise ValueError(f"unknown actuator {name!r}; the model has {known}") from None
    return np.asarray(ids)


class Ctrl:
    """Writes named actuator values into MuJoCo's ``ctrl`` vector (actuators not named get 0)."""

    def __init__(self, model: mujoco.MjModel, names: Sequence[str]):
        self.names, self.ids, self.nu = tuple(names), actuator_ids(model, names), model.nu

    def __call__(self, **values):
        if set(values) != set(self.names):
            raise ValueError(f"ctrl needs exactly {self.names}, got {sorted(values)}")
        return self.vector(jnp.stack([jnp.asarray(values[n], jnp.result_type(float)) for n in self.names]))

    def vector(self, values):
        """``ctrl`` with ``values[i]`` written to actuator ``names[i]``."""
        return jnp.zeros(self.nu, values.dtype).at[self.ids].set(values)


GRADIENTS = ("reverse", "remat", "forward")


def default_gradient() -> str:
    """The mode that measured fastest where JAX runs (docs/benchmarks.md, the paper-preset MJX
    iteration): on a GPU ``"forward"`` (NVIDIA H100: 1.33-1.34x remat at batch 2 048, 1.07x at
    8 192; ROCm was not measured), on the CPU ``"remat"`` (1.1-1.2x reverse mode, at a fraction of
    its memory; forward mode there 0.74x reverse)."""
    return "forward" if jax.default_backend() == "gpu" else "remat"


def resolve_gradient(gradient: str | None = None) -> str:
    """The differentiation mode ``make_step(gradient=gradient)`` uses (None: :func:`default_gradient`)."""
    gradient = default_gradient() if gradient is None else gradient
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient {gradient!r} is not one of {GRADIENTS}")
    return gradient


LINALG = ("all", "solves", "library")


def default_linalg() -> str:
    """What measured fastest where JAX runs (docs/benchmarks.md, the MJX iteration): on a GPU
    ``"all"`` (paper preset, forward mode: 1.74x the library's calls on an H100 before the
    constant-index gathers were written out, and those another 1.33x for the vehicle and 1.46x
    for the robot on an H200); on the CPU ``"solves"``: ``"all"`` ran 1.006x its iteration rate
    (``default`` preset, remat) but compiled 13 s longer, which a CPU run recoups only after about
    3 000 iterations."""
    return "all" if jax.default_backend() == "gpu" else "solves"


def resolve_linalg(linalg: str | None = None) -> str:
    """Which of MJX's small linear-algebra calls ``make_step(linalg=linalg)`` writes out (None:
    :func:`default_linalg`)."""
    linalg = default_linalg() if linalg is None else linalg
    if linalg not in LINALG:
        raise ValueError(f"linalg {linalg!r} is not one of {LINALG}")
    return linalg


def step_info(xml, n_substeps: int, gradient: str | None = None, unroll: int = 1, linalg: str | None = None) -> dict:
    """An MJX model's ``info`` for a step built by ``make_step(..., n_substeps, gradient, unroll,
    linalg=linalg)``: its MJCF file, sub-steps, differentiation mode, loop unrolling and written-out
    linear algebra (each run folder's ``environment.jsonl`` records the last three: they change a
    result at the level of rounding)."""
    return {"xml": str(xml), "substeps": n_substeps, "gradient": resolve_gradient(gradient), "unroll": unroll,
            "linalg": resolve_linalg(linalg)}


def make_step(model: mujoco.MjModel, ctrl_law: Callable, n_substeps: int, gradient: str | None = None,
              unroll: int = 1, model_law: Callable | None = None, linalg: str | None = None) -> Callable:
    """``step(s, u) -> s_next`` through ``n_substeps`` MJX steps.

    Args:
      model: the MuJoCo model (its ``opt.timestep`` is the sub-step).
      ctrl_law: ``(s0, data, u) -> ctrl`` evaluated at every sub-step, with ``s0`` the simulation
        state at the start of the control step and ``data`` the current MJX data.
      n_substeps: physics steps per control step.
      gradient: how differentiation goes through the sub-steps (default :func:`default_gradient`);
        the derivatives are the same up to float rounding, only the cost differs
        (``benchmarks/mjx_step.py``): ``"reverse"`` stores every intermediate of every sub-step (a
        few hundred small arrays, each written and read back by its own kernel); ``"remat"``
        stores only each sub-step's input (``jax.checkpoint``) and recomputes the sub-step in the
        backward pass; ``"forward"`` differentiates the control step through its Jacobian,
        computed in forward mode (n_s + n_u tangents through the sub-steps, no backward pass
        through MJX): its cost grows with the state size, so it suits small planar plants.
      unroll: sub-steps per iteration of the compiled loop (``lax.scan``'s unroll).
      model_law: ``(mx, s0, u) -> mx``, the MJX model of this control step (e.g. an actuator's
        gear turned with the steering angle), differentiable in ``s0`` and ``u``; None: the model
        as loaded.
      linalg: ``"solves"`` evaluates MJX's step with its Cholesky factorisations and triangular
        solves of small matrices written out (:mod:`~transmpc_mjx.plants.small_linalg`): on a GPU
        each library call is several kernels for a 3 x 3 system; ``"all"`` writes out its small
        ``dot_general`` contractions and its gathers and scatter-adds of constant indices (the
        tree walks) too; ``"library"`` leaves everything to XLA and LAPACK /
        cuSOLVER. Same values up to float rounding (the written-out products are full float32,
        where a GPU dot may round its inputs to TensorFloat-32). None: :func:`default_linalg`.
    Returns:
      the step on ``s = [qpos, qvel, extra]``; ``extra`` is carried through unchanged.
    """
    gradient = resolve_gradient(gradient)
    linalg = resolve_linalg(linalg)
    mx = mjx.put_model(model)
    data0 = mjx.make_data(mx)
    nq, nv = model.nq, model.nv

    def step(s, u):
        data = data0.replace(qpos=s[:nq], qvel=s[nq:nq + nv])
        m = mx if model_law is None else model_law(mx, s, u)

        advance = lambda data: mjx.step(m, data)
        if linalg != "library":
            advance = inline_small_linalg(advance, products=linalg == "all", indexing=linalg == "all")

        def substep(data, _):
            return advance(data.replace(ctrl=ctrl_law(s, data, u))), None

        if gradient == "remat":
            substep = jax.checkpoint(substep)
        data, _ = jax.lax.scan(substep, data, None, length=n_substeps, unroll=unroll)
        return jnp.concatenate([data.qpos, data.qvel, s[nq + nv:]])

    return through_jacobian(step) if gradient == "forward" else step


def through_jacobian(step: Callable) -> Callable:
    """``step(s, u)`` differentiated through its Jacobians d s_next / d (s, u), which forward
    mode computes when the step is differentiated (the primal call is ``step`` itself). Its
    tangent is linear in them, so reverse mode (the transpose: cotangent times the Jacobians)
    needs no backward pass through ``step``, and forward mode (planners' ``jacfwd``) works too."""

    @jax.custom_jvp
    def wrapped(s, u):
        return step(s, u)

    @wrapped.defjvp
    def tangent(primals, tangents):
        both = lambda s, u: (step(s, u),) * 2
        (by_state, by_input), s_next = jax.jacfwd(both, argnums=(0, 1), has_aux=True)(*primals)
        product = lambda jacobian, tangent: jnp.matmul(jacobian, tangent, precision=jax.lax.Precision.HIGHEST)
        return s_next, (product(by_state, tangents[0]) + product(by_input, tangents[1])).astype(s_next.dtype)

    return wrapped


class PlanarBody:
    """Pose and velocity of a chassis on slide x / slide y / hinge yaw joints, in the state vector.

    Velocities are reported in the body frame (``vx`` forward, ``vy`` left), as the analytic
    plants define them; the joints themselves move along the world axes.
    """

    def __init__(self, model: mujoco.MjModel, joints: Sequence[str] = ("x", "y", "yaw")):
        self.qpos, self.dofs = joint_addresses(model, joints)
        self.qvel = model.nq + self.dofs
        self.size = model.nq + model.nv
        self.qpos0 = np.asarray(model.qpos0)

    def pose_velocity(self, s):
        """(px, py, phi, vx, vy, w) of state vector ``s``."""
        px, py, phi = (s[i] for i in self.qpos)
        vxw, vyw, w = (s[i] for i in self.qvel)
        c, sn = jnp.cos(phi), jnp.sin(phi)
        return px, py, phi, c * vxw + sn * vyw, -sn * vxw + c * vyw, w

    def body_velocity(self, data):
        """Body-frame (vx, vy) of the chassis in MJX data."""
        phi = data.qpos[self.qpos[2]]
        vxw, vyw = data.qvel[self.dofs[0]], data.qvel[self.dofs[1]]
        c, sn = jnp.cos(phi), jnp.sin(phi)
        return c * vxw + sn * vyw, -sn * vxw + c * vyw

    def state(self, px, py, phi, vx, vy, w):
        """A state vector at this pose and body-frame velocity; other joints at rest at qpos0."""
        c, sn = jnp.cos(phi), jnp.sin(phi)
        dtype = jnp.result_type(px, float)
        s = jnp.zeros(self.size, dtype).at[: len(self.qpos0)].set(jnp.asarray(self.qpos0, dtype))
        s = s.at[self.qpos].set(jnp.stack([px, py, phi]).astype(dtype))
        return s.at[self.qvel].set(jnp.stack([c * vx - sn * vy, sn * vx + c * vy, w]).astype(dtype))
