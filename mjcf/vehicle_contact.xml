<!-- generated from vehicle.xml by transmpc_mjx/plants/contact.py; do not edit -->
<mujoco model="vehicle_contact">
  <compiler angle="radian" inertiafromgeom="false"/>

  <option integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wheel">
      <geom size="0.33 0.11 0" type="cylinder" material="tyre"/>
    </default>
    <default class="rim">
      <geom size="0.2 0.112 0" type="cylinder" material="rim"/>
    </default>
  </default>

  <asset>
    <texture type="skybox" colorspace="auto" name="sky" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25" width="512" height="3072"/>
    <texture type="2d" colorspace="auto" name="ground" builtin="checker" mark="edge" rgb1="0.32 0.34 0.36" rgb2="0.26 0.28 0.3" markrgb="0.45 0.45 0.45" width="512" height="512"/>
    <material name="ground" texture="ground" texrepeat="40 40" reflectance="0.05"/>
    <material name="paint" specular="0.6" shininess="0.6" rgba="0.75 0.1 0.1 1"/>
    <material name="glass" specular="0.9" shininess="0.9" rgba="0.15 0.2 0.28 0.9"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
    <material name="rim" specular="0.8" rgba="0.7 0.7 0.72 1"/>
    <material name="headlight" emission="0.8" rgba="1 0.95 0.7 1"/>
    <material name="taillight" emission="0.5" rgba="0.9 0.05 0.05 1"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.1" type="plane" contype="1" conaffinity="1" material="ground"/>
    <light name="sun" pos="0 0 30" dir="0.276172 0.276172 -0.920575" type="directional"/>
    <light name="fill" castshadow="false" pos="0 0 20" dir="-0.282216 -0.188144 -0.940721" diffuse="0.2 0.2 0.2" type="directional"/>
    <body name="chassis" pos="0 0 0.33">
      <inertial pos="0.0237237 0 0" mass="1332" diaginertia="540 1300.41 1300.41"/>
      <joint name="root" type="free"/>
      <geom name="body" size="2.35 0.88 0.3" pos="-0.395 0 0.27" type="box" material="paint"/>
      <geom name="hood" size="0.5 0.86 0.06" pos="1.3 0 0.6" quat="0.998201 0 0.059964 0" type="box" material="paint"/>
      <geom name="cabin" size="1.2 0.8 0.27" pos="-0.7 0 0.82" type="box" material="glass"/>
      <geom name="roof" size="1.05 0.82 0.04" pos="-0.75 0 1.1" type="box" material="paint"/>
      <geom name="headlight_l" size="0.02 0.18 0.06" pos="1.95 0.6 0.4" type="box" material="headlight"/>
      <geom name="headlight_r" size="0.02 0.18 0.06" pos="1.95 -0.6 0.4" type="box" material="headlight"/>
      <geom name="taillight_l" size="0.02 0.16 0.06" pos="-2.745 0.65 0.42" type="box" material="taillight"/>
      <geom name="taillight_r" size="0.02 0.16 0.06" pos="-2.745 -0.65 0.42" type="box" material="taillight"/>
      <site name="cog" size="0.05"/>
      <site name="front_axle" size="0.05" pos="1.06 0 0"/>
      <site name="rear_axle" size="0.05" pos="-1.85 0 0"/>
      <camera name="track" quat="0.752016 0.491367 -0.24032 -0.367799" pos="-9 -7 5" mode="trackcom"/>
      <body name="wheel_fl" pos="1.06 0.8 0">
        <inertial pos="0 0 0" mass="20" diaginertia="0.625167 1.089 0.625167"/>
        <joint name="steer_fl"/>
        <joint name="spin_fl" axis="0 1 0"/>
        <geom name="tyre_fl" class="wheel" quat="0.707107 -0.707107 0 0" contype="1" conaffinity="1"/>
        <geom name="rim_fl" class="rim" quat="0.707107 -0.707107 0 0"/>
      </body>
      <body name="wheel_fr" pos="1.06 -0.8 0">
        <inertial pos="0 0 0" mass="20" diaginertia="0.625167 1.089 0.625167"/>
        <joint name="steer_fr"/>
        <joint name="spin_fr" axis="0 1 0"/>
        <geom name="tyre_fr" class="wheel" quat="0.707107 -0.707107 0 0" contype="1" conaffinity="1"/>
        <geom name="rim_fr" class="rim" quat="0.707107 -0.707107 0 0"/>
      </body>
      <body name="wheel_rl" pos="-1.85 0.8 0">
        <inertial pos="0 0 0" mass="20" diaginertia="0.625167 1.089 0.625167"/>
        <joint name="spin_rl" axis="0 1 0"/>
        <geom name="tyre_rl" class="wheel" quat="0.707107 -0.707107 0 0" contype="1" conaffinity="1"/>
        <geom name="rim_rl" class="rim" quat="0.707107 -0.707107 0 0"/>
      </body>
      <body name="wheel_rr" pos="-1.85 -0.8 0">
        <inertial pos="0 0 0" mass="20" diaginertia="0.625167 1.089 0.625167"/>
        <joint name="spin_rr" axis="0 1 0"/>
        <geom name="tyre_rr" class="wheel" quat="0.707107 -0.707107 0 0" contype="1" conaffinity="1"/>
        <geom name="rim_rr" class="rim" quat="0.707107 -0.707107 0 0"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="steer_fl" joint="steer_fl" input="pos" biastype="affine" gainprm="20000" biasprm="0 -20000 -250"/>
    <general name="steer_fr" joint="steer_fr" input="pos" biastype="affine" gainprm="20000" biasprm="0 -20000 -250"/>
    <general name="drive_rl" joint="spin_rl"/>
    <general name="drive_rr" joint="spin_rr"/>
  </actuator>
</mujoco>
