<!--
  The passenger car of docs/problem.md (vehicle) as a planar rigid body for MJX training.

  Chassis: slide x, slide y, hinge yaw (world frame): qpos = [px, py, phi, steer_fl, steer_fr].
  Total mass 1412 kg and yaw inertia 1536.7 kg m^2 about the CoG, which sits on the yaw axis
  (the chassis inertial is offset 23.7 mm forward to balance the four 20 kg wheels); front axle
  lf = 1.06 m ahead of the CoG, rear axle lr = 1.85 m behind it, track 1.6 m.

  Contacts are disabled: tyre forces come from the linear tyre law of
  transmpc_mjx/plants/mjx_robots.py, written as actuators acting at the axle sites:
    drive        force m*ax along the chassis x axis at the CoG
    front_slip   affine gain: F = kf * v_lat(front axle) * ctrl, ctrl = 1/vx
    front_steer  F = kf * ctrl, ctrl = -delta       (front_slip + front_steer = kf * slip angle)
    rear_slip    affine gain: F = kr * v_lat(rear axle) * ctrl, ctrl = 1/vx
    steer_fl/fr  steering servos that turn the front wheels to delta (viewer, renders and the
                 contact twin; the MJX plant welds them: the tyre law steers with delta itself)
  The velocity-dependent gains enter MuJoCo's implicitfast step, which keeps the stiff lateral
  tyre dynamics stable at low speed. vehicle_contact.xml is generated from this file
  (transmpc_mjx/plants/contact.py) with a free chassis and wheels rolling on the floor.
-->
<mujoco model="vehicle">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.01" integrator="implicitfast">
    <flag contact="disable" gravity="disable"/>
  </option>

  <visual>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="4096"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25" width="512" height="512"/>
    <texture name="ground" type="2d" builtin="checker" rgb1="0.32 0.34 0.36" rgb2="0.26 0.28 0.3" width="512" height="512" mark="edge" markrgb="0.45 0.45 0.45"/>
    <material name="ground" texture="ground" texrepeat="40 40" reflectance="0.05"/>
    <material name="paint" rgba="0.75 0.1 0.1 1" specular="0.6" shininess="0.6"/>
    <material name="glass" rgba="0.15 0.2 0.28 0.9" specular="0.9" shininess="0.9"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
    <material name="rim" rgba="0.7 0.7 0.72 1" specular="0.8"/>
    <material name="headlight" rgba="1 0.95 0.7 1" emission="0.8"/>
    <material name="taillight" rgba="0.9 0.05 0.05 1" emission="0.5"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wheel">
      <geom type="cylinder" size="0.33 0.11" zaxis="0 1 0" material="tyre"/>
    </default>
    <default class="rim">
      <geom type="cylinder" size="0.2 0.112" zaxis="0 1 0" material="rim"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 30" dir="0.3 0.3 -1" directional="true" diffuse="0.7 0.7 0.7" castshadow="true"/>
    <light name="fill" pos="0 0 20" dir="-0.3 -0.2 -1" directional="true" diffuse="0.2 0.2 0.2" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.1" material="ground" contype="1" conaffinity="1"/>

    <body name="chassis" pos="0 0 0.33">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0.0237237 0 0" mass="1332" diaginertia="540 1300.4057 1300.4057"/>
      <camera name="track" mode="trackcom" pos="-9 -7 5" xyaxes="7 -9 0 45 35 130"/>
      <site name="cog" pos="0 0 0" size="0.05"/>
      <site name="front_axle" pos="1.06 0 0" size="0.05"/>
      <site name="rear_axle" pos="-1.85 0 0" size="0.05"/>
      <geom name="body" type="box" size="2.35 0.88 0.3" pos="-0.395 0 0.27" material="paint"/>
      <geom name="hood" type="box" size="0.5 0.86 0.06" pos="1.3 0 0.6" euler="0 0.12 0" material="paint"/>
      <geom name="cabin" type="box" size="1.2 0.8 0.27" pos="-0.7 0 0.82" material="glass"/>
      <geom name="roof" type="box" size="1.05 0.82 0.04" pos="-0.75 0 1.1" material="paint"/>
      <geom name="headlight_l" type="box" size="0.02 0.18 0.06" pos="1.95 0.6 0.4" material="headlight"/>
      <geom name="headlight_r" type="box" size="0.02 0.18 0.06" pos="1.95 -0.6 0.4" material="headlight"/>
      <geom name="taillight_l" type="box" size="0.02 0.16 0.06" pos="-2.745 0.65 0.42" material="taillight"/>
      <geom name="taillight_r" type="box" size="0.02 0.16 0.06" pos="-2.745 -0.65 0.42" material="taillight"/>

      <body name="wheel_fl" pos="1.06 0.8 0">
        <joint name="steer_fl" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="20" diaginertia="0.6251667 1.089 0.6251667"/>
        <geom name="tyre_fl" class="wheel"/>
        <geom name="rim_fl" class="rim"/>
      </body>
      <body name="wheel_fr" pos="1.06 -0.8 0">
        <joint name="steer_fr" type="hinge" axis="0 0 1"/>
        <inertial pos="0 0 0" mass="20" diaginertia="0.6251667 1.089 0.6251667"/>
        <geom name="tyre_fr" class="wheel"/>
        <geom name="rim_fr" class="rim"/>
      </body>
      <body name="wheel_rl" pos="-1.85 0.8 0">
        <inertial pos="0 0 0" mass="20" diaginertia="0.6251667 1.089 0.6251667"/>
        <geom name="tyre_rl" class="wheel"/>
        <geom name="rim_rl" class="rim"/>
      </body>
      <body name="wheel_rr" pos="-1.85 -0.8 0">
        <inertial pos="0 0 0" mass="20" diaginertia="0.6251667 1.089 0.6251667"/>
        <geom name="tyre_rr" class="wheel"/>
        <geom name="rim_rr" class="rim"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="drive" site="cog" gear="1 0 0 0 0 0"/>
    <general name="front_slip" site="front_axle" gear="0 1 0 0 0 0" gaintype="affine" gainprm="0 0 -128915.5"/>
    <general name="front_steer" site="front_axle" gear="0 1 0 0 0 0" gainprm="-128915.5"/>
    <general name="rear_slip" site="rear_axle" gear="0 1 0 0 0 0" gaintype="affine" gainprm="0 0 -85943.6"/>
    <position name="steer_fl" joint="steer_fl" kp="400" kv="32"/>
    <position name="steer_fr" joint="steer_fr" kp="400" kv="32"/>
  </actuator>
</mujoco>
