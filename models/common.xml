<!-- Shared assets, visuals and defaults, included by every smc_mj model. -->
<mujoco model="smc_mj_common">
  <compiler angle="radian" autolimits="true"/>
  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.22 0.24 0.27" rgb2="0.28 0.30 0.33"
             width="512" height="512" mark="edge" markrgb="0.4 0.4 0.4"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
    <material name="steel" rgba="0.62 0.64 0.68 1"/>
    <material name="body" rgba="0.20 0.45 0.80 1"/>
    <material name="link" rgba="0.90 0.55 0.15 1"/>
    <material name="brass" rgba="0.80 0.65 0.25 1"/>
    <material name="rubber" rgba="0.10 0.10 0.10 1"/>
    <material name="marker" rgba="0.90 0.15 0.15 1"/>
    <material name="plate" rgba="0.30 0.31 0.34 1"/>
    <material name="belt" rgba="0.08 0.08 0.08 1"/>
  </asset>
  <default>
    <!-- visual-only geoms: inertias are given explicitly by <inertial>, contacts are off -->
    <geom contype="0" conaffinity="0" density="0"/>
  </default>
</mujoco>
