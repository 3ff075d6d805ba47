import numpy as np, mujoco
from transmpc_mjx.plants import contact
for b in (1,3):
  for cmd in (0.01, 0.02, 0.05, 0.1):
    m = contact.vehicle_model(steering_bandwidth=b); model = m.info["model"]; d = mujoco.MjData(model)
    s = m.embed(np.array([0,0,0,5.0,0,0.])); d.qpos[:], d.qvel[:] = s[:model.nq], s[model.nq:model.nq+model.nv]
    for n in ("steer_fl","steer_fr"): d.ctrl[model.actuator(n).id] = cmd
    for k in range(1500): mujoco.mj_step(model, d)
    x = m.observe(np.concatenate([d.qpos,d.qvel])); q = d.qpos[model.jnt_qposadr[model.joint("steer_fl").id]]
    print(f"b={b} cmd={cmd}: wheel={q:.4f} ({q/cmd:.2f} of cmd, short by {1000*(cmd-q):.1f} mrad) yaw={x[5]:.4f} servo={d.actuator_force[model.actuator('steer_fl').id]:.0f} N m")
