<!--
  The Autolabor-class differential-drive robot of docs/problem.md as a planar rigid body for MJX training.

  Body 726 x 617 x 273 mm (its diagonal, 953 mm, is the rotation diameter), total mass 50 kg,
  two drive wheels of 260 mm diameter on a 523 mm track, centred under the CoG, and two casters.
  Chassis joints: slide x, slide y, hinge yaw (world frame): qpos = [px, py, phi].

  Contacts are disabled; the wheel law (transmpc_mjx/plants/mjx_plant.py) is written as
  actuators: `left` / `right` are velocity servos at the wheel contact points along the chassis
  x axis (targets v -/+ w * track / 2), `grip` a stiff damper on the lateral velocity of the axle
  (rolling without side slip). The velocity gains enter MuJoCo's implicitfast step.
  diffdrive_contact.xml is generated from this file (transmpc_mjx/plants/contact.py) with a free
  chassis, spinning wheels in frictional contact and frictionless casters.
-->
<mujoco model="diffdrive">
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
    <texture name="ground" type="2d" builtin="checker" rgb1="0.62 0.62 0.6" rgb2="0.55 0.55 0.53" width="512" height="512" mark="edge" markrgb="0.7 0.7 0.7"/>
    <material name="ground" texture="ground" texrepeat="20 20" reflectance="0.05"/>
    <material name="shell" rgba="0.95 0.95 0.93 1" specular="0.4"/>
    <material name="trim" rgba="0.12 0.12 0.14 1"/>
    <material name="accent" rgba="0.95 0.45 0.05 1"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
    <material name="rim" rgba="0.6 0.6 0.62 1" specular="0.8"/>
    <material name="lamp" rgba="0.3 0.9 1 1" emission="0.8"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="wheel">
      <geom type="cylinder" size="0.13 0.03" zaxis="0 1 0" material="tyre"/>
    </default>
    <default class="caster">
      <geom type="sphere" size="0.04" material="rim"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" pos="0 0 10" dir="0.3 0.3 -1" directional="true" diffuse="0.7 0.7 0.7" castshadow="true"/>
    <light name="fill" pos="0 0 8" dir="-0.3 -0.2 -1" directional="true" diffuse="0.2 0.2 0.2" castshadow="false"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="ground" contype="1" conaffinity="1"/>

    <body name="chassis" pos="0 0 0.13">
      <joint name="x" type="slide" axis="1 0 0"/>
      <joint name="y" type="slide" axis="0 1 0"/>
      <joint name="yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0.0465" mass="46" diaginertia="1.7450023 2.3061525 3.4797658"/>
      <camera name="track" mode="trackcom" pos="-2.2 -1.7 1.3" xyaxes="1.7 -2.2 0 1.3 1 3.5"/>
      <site name="axle" pos="0 0 -0.13" size="0.02"/>
      <site name="contact_left" pos="0 0.2615 -0.13" size="0.02"/>
      <site name="contact_right" pos="0 -0.2615 -0.13" size="0.02"/>
      <geom name="body" type="box" size="0.363 0.3085 0.1365" pos="0 0 0.0465" material="shell"/>
      <geom name="bumper_front" type="box" size="0.012 0.3 0.03" pos="0.369 0 -0.03" material="trim"/>
      <geom name="bumper_rear" type="box" size="0.012 0.3 0.03" pos="-0.369 0 -0.03" material="trim"/>
      <geom name="stripe" type="box" size="0.364 0.3095 0.012" pos="0 0 0.1" material="accent"/>
      <geom name="lidar_base" type="cylinder" size="0.05 0.02" pos="0.2 0 0.203" material="trim"/>
      <geom name="lidar" type="cylinder" size="0.04 0.025" pos="0.2 0 0.248" material="lamp"/>
      <geom name="caster_front" class="caster" pos="0.28 0 -0.09"/>
      <geom name="caster_rear" class="caster" pos="-0.28 0 -0.09"/>
      <body name="wheel_left" pos="0 0.2615 0">
        <inertial pos="0 0 0" mass="2" diaginertia="0.00905 0.0169 0.00905"/>
        <geom name="tyre_left" class="wheel"/>
        <geom name="rim_left" type="cylinder" size="0.07 0.032" zaxis="0 1 0" material="rim"/>
      </body>
      <body name="wheel_right" pos="0 -0.2615 0">
        <inertial pos="0 0 0" mass="2" diaginertia="0.00905 0.0169 0.00905"/>
        <geom name="tyre_right" class="wheel"/>
        <geom name="rim_right" type="cylinder" size="0.07 0.032" zaxis="0 1 0" material="rim"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="left" site="contact_left" gear="1 0 0 0 0 0" kv="2500"/>
    <velocity name="right" site="contact_right" gear="1 0 0 0 0 0" kv="2500"/>
    <general name="grip" site="axle" gear="0 1 0 0 0 0" gainprm="0" biastype="affine" biasprm="0 0 -50000"/>
  </actuator>
</mujoco>
