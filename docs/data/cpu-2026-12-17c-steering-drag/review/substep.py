"""Per substep: drag's F_yf (explicit, at v_t) vs the front lateral force MuJoCo's implicitfast step
actually applies (inferred from dv over the substep), on C MuJoCo with the MJX plant's model."""
import numpy as np, mujoco
from transmpc_mjx.plants import mjx_robots, vehicle
from transmpc_mjx.plants.mjx_plant import load_model, MJCF_DIR
m = load_model(MJCF_DIR / "vehicle.xml", timestep=vehicle.T / 10, edit=mjx_robots._weld_steering)
d = mujoco.MjData(m)
ids = {n: m.actuator(n).id for n in ("drive", "front_slip", "front_steer", "rear_slip")}
mass = m.body_subtreemass[m.body("chassis").id]
print("integrator", m.opt.integrator, "mass", mass, "nq", m.nq, "M diag", end=" ")
mujoco.mj_forward(m, d); M = np.zeros((m.nv, m.nv)); mujoco.mj_fullM(m, d, M); print(np.diag(M))
Iz = M[2, 2]
KF, KR, LF, LR = vehicle.KF, vehicle.KR, vehicle.LF, vehicle.LR
def body(d):
    phi = d.qpos[2]; c, s = np.cos(phi), np.sin(phi)
    return c*d.qvel[0]+s*d.qvel[1], -s*d.qvel[0]+c*d.qvel[1], d.qvel[2], phi
def run(vx0, vy0, w0, schedule, drag=True, label=""):
    d.qpos[:] = 0; d.qvel[:] = [vx0, vy0, w0]
    rows = []
    for k, (ax, delta) in enumerate(schedule):
        for j in range(10):
            vx, vy, w, phi = body(d)
            inv = 1/max(vx, 1.0)
            front = KF*((vy+LF*w)*inv - delta)
            rear = KR*(vy-LR*w)*inv
            drive = mass*ax - (front*np.sin(delta) if drag else 0)
            d.ctrl[:] = 0
            d.ctrl[ids["drive"]] = drive; d.ctrl[ids["front_slip"]] = inv; d.ctrl[ids["front_steer"]] = -delta; d.ctrl[ids["rear_slip"]] = inv
            v0 = d.qvel.copy(); c, s = np.cos(phi), np.sin(phi)
            mujoco.mj_step(m, d)
            acc = (d.qvel - v0)/m.opt.timestep
            # world-frame force -> body frame (use start-of-substep heading)
            fx_b = mass*(c*acc[0]+s*acc[1]); fy_b = mass*(-s*acc[0]+c*acc[1]); mz = Iz*acc[2]
            # fy_b = Ff + Fr ; mz = LF Ff - LR Fr  -> effective Ff
            Ff_eff = (mz + LR*fy_b)/(LF+LR)
            af = d.actuator_force
            rows.append((k, j, vx, front, af[ids["front_slip"]]+af[ids["front_steer"]], Ff_eff, fx_b, drive))
    return np.array(rows)
# a steering step at 5 m/s: 0 -> 0.05 rad
r = run(5.0, 0, 0, [(0, 0.05)]*5)
np.set_printoptions(precision=1, suppress=True, linewidth=150)
print("step 0->0.05 rad at 5 m/s: k j vx F_yf(drag) F_act(explicit) F_yf_eff(implicit) Fx_body_eff drive_ctrl")
print(r[:12])
print("control-step sums of drag force F_yf*sin(d) explicit vs implicit-effective:")
for k in range(5):
    rr = r[r[:,0]==k]; print(k, (rr[:,3]*np.sin(0.05)).mean(), (rr[:,5]*np.sin(0.05)).mean())
# alternating steering like a lane change at 5 m/s
sched = [(0, 0.05*np.sin(0.6*k)) for k in range(40)]
r = run(5.0, 0, 0, sched)
de = r[:,3]*np.sin(np.repeat([u[1] for u in sched],10)); di = r[:,5]*np.sin(np.repeat([u[1] for u in sched],10))
print("sinusoid steer 0.05 rad: mean drag explicit %.2f N, implicit-effective %.2f N, ratio %.3f; rms F_yf explicit %.0f eff %.0f" % (de.mean(), di.mean(), de.mean()/di.mean(), np.sqrt((r[:,3]**2).mean()), np.sqrt((r[:,5]**2).mean())))
# slow state: vx 1.5, step of 0.3 rad
r = run(1.5, 0, 0, [(0, 0.3)]*3)
print("vx=1.5, step to 0.3 rad, first 10 substeps:"); print(r[:10])
