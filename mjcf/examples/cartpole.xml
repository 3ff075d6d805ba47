<!--
  A cart-pole for the plant-spec example (cartpole.toml): a cart on a rail (slide joint `slider`)
  carrying a pole on a hinge (`hinge`, 0 = upright), pushed by the motor `push` (gear 10 N).
  Contacts are off: MJX integrates the rigid-body dynamics and gravity only.
-->
<mujoco model="cartpole">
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
    <material name="cart" rgba="0.2 0.4 0.8 1"/>
    <material name="pole" rgba="0.9 0.6 0.1 1"/>
  </asset>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <light name="sun" pos="0 0 6" dir="0 0.3 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" pos="0 0 -0.3" material="ground"/>
    <geom name="rail" type="capsule" fromto="-3 0 0 3 0 0" size="0.02" rgba="0.3 0.3 0.3 1"/>
    <camera name="track" pos="0 -5 1" xyaxes="1 0 0 0 0.2 1"/>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0" damping="0.1"/>
      <geom name="cart" type="box" size="0.2 0.15 0.1" mass="1" material="cart"/>
      <body name="pole">
        <joint name="hinge" type="hinge" axis="0 1 0" damping="0.01"/>
        <geom name="pole" type="capsule" fromto="0 0 0 0 0 1" size="0.03" mass="0.1" material="pole"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slider" gear="10"/>
  </actuator>
</mujoco>
