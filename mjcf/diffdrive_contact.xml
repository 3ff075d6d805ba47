<!-- generated from diffdrive.xml by transmpc_mjx/plants/contact.py; do not edit -->
<mujoco model="diffdrive_contact">
  <compiler angle="radian" inertiafromgeom="false"/>

  <option integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wheel">
      <geom size="0.13 0.03 0" type="cylinder" material="tyre"/>
    </default>
    <default class="caster">
      <geom size="0.04 0 0" material="rim"/>
    </default>
  </default>

  <asset>
    <texture type="skybox" colorspace="auto" name="sky" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25" width="512" height="3072"/>
    <texture type="2d" colorspace="auto" name="ground" builtin="checker" mark="edge" rgb1="0.62 0.62 0.6" rgb2="0.55 0.55 0.53" markrgb="0.7 0.7 0.7" width="512" height="512"/>
    <material name="ground" texture="ground" texrepeat="20 20" reflectance="0.05"/>
    <material name="shell" specular="0.4" rgba="0.95 0.95 0.93 1"/>
    <material name="trim" rgba="0.12 0.12 0.14 1"/>
    <material name="accent" rgba="0.95 0.45 0.05 1"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
    <material name="rim" specular="0.8" rgba="0.6 0.6 0.62 1"/>
    <material name="lamp" emission="0.8" rgba="0.3 0.9 1 1"/>
  </asset>

  <worldbody>
    <geom name="floor" size="0 0 0.05" type="plane" contype="1" conaffinity="1" material="ground"/>
    <light name="sun" pos="0 0 10" dir="0.276172 0.276172 -0.920575" type="directional"/>
    <light name="fill" castshadow="false" pos="0 0 8" dir="-0.282216 -0.188144 -0.940721" diffuse="0.2 0.2 0.2" type="directional"/>
    <body name="chassis" pos="0 0 0.13">
      <inertial pos="0 0 0.0465" mass="46" diaginertia="1.745 2.30615 3.47977"/>
      <joint name="root" type="free"/>
      <geom name="body" size="0.363 0.3085 0.1365" pos="0 0 0.0465" type="box" material="shell"/>
      <geom name="bumper_front" size="0.012 0.3 0.03" pos="0.369 0 -0.03" type="box" material="trim"/>
      <geom name="bumper_rear" size="0.012 0.3 0.03" pos="-0.369 0 -0.03" type="box" material="trim"/>
      <geom name="stripe" size="0.364 0.3095 0.012" pos="0 0 0.1" type="box" material="accent"/>
      <geom name="lidar_base" size="0.05 0.02" pos="0.2 0 0.203" type="cylinder" material="trim"/>
      <geom name="lidar" size="0.04 0.025" pos="0.2 0 0.248" type="cylinder" material="lamp"/>
      <geom name="caster_front" class="caster" pos="0.28 0 -0.09" contype="1" conaffinity="1" condim="1" priority="1"/>
      <geom name="caster_rear" class="caster" pos="-0.28 0 -0.09" contype="1" conaffinity="1" condim="1" priority="1"/>
      <site name="axle" size="0.02" pos="0 0 -0.13"/>
      <site name="contact_left" size="0.02" pos="0 0.2615 -0.13"/>
      <site name="contact_right" size="0.02" pos="0 -0.2615 -0.13"/>
      <camera name="track" quat="0.7575 0.481578 -0.236474 -0.371963" pos="-2.2 -1.7 1.3" mode="trackcom"/>
      <body name="wheel_left" pos="0 0.2615 0">
        <inertial pos="0 0 0" mass="2" diaginertia="0.00905 0.0169 0.00905"/>
        <joint name="spin_left" axis="0 1 0"/>
        <geom name="tyre_left" class="wheel" quat="0.707107 -0.707107 0 0" contype="1" conaffinity="1"/>
        <geom name="rim_left" size="0.07 0.032" quat="0.707107 -0.707107 0 0" type="cylinder" material="rim"/>
      </body>
      <body name="wheel_right" pos="0 -0.2615 0">
        <inertial pos="0 0 0" mass="2" diaginertia="0.00905 0.0169 0.00905"/>
        <joint name="spin_right" axis="0 1 0"/>
        <geom name="tyre_right" class="wheel" quat="0.707107 -0.707107 0 0" contype="1" conaffinity="1"/>
        <geom name="rim_right" size="0.07 0.032" quat="0.707107 -0.707107 0 0" type="cylinder" material="rim"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <general name="wheel_left" joint="spin_left" input="vel" biastype="affine" gainprm="200" biasprm="0 0 -200"/>
    <general name="wheel_right" joint="spin_right" input="vel" biastype="affine" gainprm="200" biasprm="0 0 -200"/>
  </actuator>
</mujoco>
