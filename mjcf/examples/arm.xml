<!--
  A planar two-link arm for the plant-spec example arm.toml: it lies in the horizontal plane
  (hinge axes vertical, so gravity does no work) and its hand site tracks a moving target.
  Links of 0.5 m and 1 kg each; joint `shoulder` at the origin, joint `elbow` at the end of the
  upper link; torque motors `shoulder_motor` and `elbow_motor` (gear 1 N m). Contacts are off:
  MJX integrates the rigid-body dynamics only. No external assets.
-->
<mujoco model="arm">
  <compiler angle="radian" inertiafromgeom="true"/>
  <option timestep="0.01" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25" width="512" height="512"/>
    <texture name="ground" type="2d" builtin="checker" rgb1="0.6 0.6 0.6" rgb2="0.5 0.5 0.5" width="512" height="512"/>
    <material name="ground" texture="ground" texrepeat="10 10"/>
    <material name="link" rgba="0.2 0.4 0.8 1"/>
    <material name="joint" rgba="0.9 0.6 0.1 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint type="hinge" axis="0 0 1" damping="0.05"/>
  </default>
  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="2 2 0.05" pos="0 0 -0.05" material="ground"/>
    <camera name="top" pos="0 0.3 2.5" xyaxes="1 0 0 0 1 0"/>
    <geom name="mount" type="cylinder" size="0.06 0.03" material="joint"/>
    <body name="upper">
      <joint name="shoulder"/>
      <geom name="upper" type="capsule" fromto="0 0 0 0.5 0 0" size="0.025" mass="1" material="link"/>
      <body name="fore" pos="0.5 0 0">
        <joint name="elbow"/>
        <geom name="elbow" type="cylinder" size="0.04 0.03" mass="0.01" material="joint"/>
        <geom name="fore" type="capsule" fromto="0 0 0 0.5 0 0" size="0.02" mass="1" material="link"/>
        <site name="hand" pos="0.5 0 0" size="0.03" rgba="0.9 0.1 0.1 1"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder_motor" joint="shoulder" gear="1"/>
    <motor name="elbow_motor" joint="elbow" gear="1"/>
  </actuator>
</mujoco>
