<!--
  A small differential-drive rover for the plant-spec example rover.toml, on a free joint.

  Chassis 0.5 x 0.4 m, 20 kg, its centre of mass 0.1 m above the floor; two drive wheels on a
  0.4 m track. Contacts and gravity are off, so the free body moves in its plane: every force
  acts horizontally at the height of the centre of mass and tilts nothing. The drive is written
  as actuators: `left` / `right` are velocity servos at the wheels along the chassis x axis
  (their targets are the wheel speeds in m/s), `grip` a stiff damper on the lateral velocity of
  the axle (rolling without side slip). The velocity gains enter MuJoCo's implicitfast step.
  No external assets.
-->
<mujoco model="rover">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="0.02" integrator="implicitfast">
    <flag contact="disable" gravity="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.7 0.9" rgb2="0.1 0.15 0.25" width="512" height="512"/>
    <texture name="ground" type="2d" builtin="checker" rgb1="0.62 0.62 0.6" rgb2="0.55 0.55 0.53" width="512" height="512"/>
    <material name="ground" texture="ground" texrepeat="20 20"/>
    <material name="shell" rgba="0.2 0.6 0.3 1"/>
    <material name="tyre" rgba="0.08 0.08 0.08 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light name="sun" pos="0 0 6" dir="0.2 0.2 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="ground"/>
    <body name="chassis" pos="0 0 0.1">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="20" diaginertia="0.35 0.45 0.7"/>
      <camera name="track" mode="trackcom" pos="-1.5 -1.2 1.0" xyaxes="1.2 -1.5 0 1 0.8 2.5"/>
      <site name="centre" pos="0 0 0" size="0.02"/>
      <site name="wheel_left" pos="0 0.2 0" size="0.02"/>
      <site name="wheel_right" pos="0 -0.2 0" size="0.02"/>
      <geom name="body" type="box" size="0.25 0.16 0.06" pos="0 0 0.02" material="shell"/>
      <geom name="nose" type="box" size="0.03 0.1 0.02" pos="0.24 0 0.09" rgba="0.95 0.45 0.05 1"/>
      <geom name="tyre_left" type="cylinder" size="0.1 0.025" pos="0 0.2 0" zaxis="0 1 0" material="tyre"/>
      <geom name="tyre_right" type="cylinder" size="0.1 0.025" pos="0 -0.2 0" zaxis="0 1 0" material="tyre"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="left" site="wheel_left" gear="1 0 0 0 0 0" kv="1000"/>
    <velocity name="right" site="wheel_right" gear="1 0 0 0 0 0" kv="1000"/>
    <general name="grip" site="centre" gear="0 1 0 0 0 0" gainprm="0" biastype="affine" biasprm="0 0 -20000"/>
  </actuator>
</mujoco>
