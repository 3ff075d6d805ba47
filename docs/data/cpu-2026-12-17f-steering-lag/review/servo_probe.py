import numpy as np, mujoco
from transmpc_mjx.plants import contact
def build(b, dt):
    m = contact.vehicle_model(steering_bandwidth=b)
    model = m.info["model"]; model.opt.timestep = dt
    return m, model
def run(b, dt, T=3.0, cmd=0.05, v0=5.0, integrator=None):
    m, model = build(b, dt)
    if integrator is not None: model.opt.integrator = integrator
    d = mujoco.MjData(model)
    s = m.embed(np.array([0,0,0,v0,0,0.]))
    d.qpos[:], d.qvel[:] = s[:model.nq], s[model.nq:model.nq+model.nv]
    ids = {n: model.actuator(n).id for n in ("drive_rl","drive_rr","steer_fl","steer_fr")}
    d.ctrl[:] = 0; d.ctrl[[ids["steer_fl"], ids["steer_fr"]]] = cmd
    jfl = model.jnt_qposadr[model.joint("steer_fl").id]; jfr = model.jnt_qposadr[model.joint("steer_fr").id]
    n = int(round(T/dt)); early=[]
    for k in range(n):
        mujoco.mj_step(model, d)
        t=(k+1)*dt
        for tt in (0.01,0.02,0.03,0.05,0.1):
            if abs(t-tt)<dt/2: early.append((tt, round(d.qpos[jfl]/cmd,3)))
    x = m.observe(np.concatenate([d.qpos,d.qvel]))
    # torque about fl steer axis from contacts on tyre_fl
    gid = model.geom("tyre_fl").id; bid = model.body("wheel_fl").id
    centre = d.xpos[bid]; zax = d.xmat[bid].reshape(3,3)[:,2]
    tq_n=tq_t=0.0; nc=0; f6=np.zeros(6)
    for i in range(d.ncon):
        c=d.contact[i]
        if gid not in (c.geom1,c.geom2): continue
        nc+=1
        mujoco.mj_contactForce(model,d,i,f6)
        frame=c.frame.reshape(3,3)  # rows: normal, t1, t2
        sign = 1.0 if c.geom2==gid else -1.0   # force on geom2 is +f (from geom1 to geom2)
        fn = sign*f6[0]*frame[0]; ft = sign*(f6[1]*frame[1]+f6[2]*frame[2])
        r = c.pos-centre
        tq_n += np.dot(np.cross(r,fn),zax); tq_t += np.dot(np.cross(r,ft),zax)
    act = d.actuator_force[ids["steer_fl"]]
    return dict(b=b, dt=dt, fl=d.qpos[jfl]/cmd, fr=d.qpos[jfr]/cmd, yaw=x[5], vx=x[3], ncon_fl=nc,
                tq_normal=tq_n, tq_friction=tq_t, servo=act, early=early)
for b, dt in ((1,0.002),(3,0.002),(1,0.0005),(3,0.0005),(9,0.002),(9,0.0005)):
    r = run(b, dt); print({k:(round(v,4) if isinstance(v,float) else v) for k,v in r.items()})
