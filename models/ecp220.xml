<!-- ECP 220 industrial plant emulator (section 6.7, Table 6.1).
     Drive disk (J_dd = 4e-4), speed-reduction (SR) assembly (J_p = J_pd + J_pl + J_pbl
     = 5.84e-4) and load disk (J_dl = 65e-4) on their own hinges, coupled by belts:
     theta_sr = theta_drive / gr' (gr' = 72/12 = 6) and theta_load = theta_sr / 4
     (gr = 6 * 72/18 = 24 overall). Rigid belts are equality constraints (near-hard
     solimp). Four brass weights of 0.5 kg (radius 0.025 m) at 0.1 m on the load disk
     are bodies, so removing or moving them changes the inertia physically.
     Damping C1 = 0.004 at the drive and C2 = 0.005 at the load give
     C_r = C1 + C2/gr^2; the drive motor's gear is k_hw = 5.81 N m/V.
     J_r = J_d + J_p/gr'^2 + J_l/gr^2 = 4.633e-4 kg m^2.
     Variants (compliant load belt, backlash in the SR assembly) are built by
     smc_mj.plants.ecp220 by editing this tree; Coulomb friction from the brake is the
     load hinge's frictionloss (0 by default). The disturbance motor drives the load
     disk through a 4:1 reduction.
     Visual only (no mass, no contact: common.xml's geom default): the base plate, the
     shafts, the motor housings, the pulleys (drive pinion 12 : SR 72 for the drive belt,
     SR 18 : load 72 for the load belt, at scale) and the belt strands between them. -->
<mujoco model="ecp220">
  <include file="common.xml"/>
  <option timestep="2e-4" integrator="RK4" gravity="0 0 -9.81"/>
  <default>
    <equality solref="0.001 1" solimp="0.9999 0.9999 0.001 0.5 2"/>
  </default>
  <worldbody>
    <light name="key" pos="0 -0.6 1.2" dir="0 0.5 -1"/>
    <geom name="floor" type="plane" size="1 1 0.1" pos="0 0 -0.16" material="floor"/>
    <camera name="top" pos="0.2 -0.62 0.5" xyaxes="1 0 0 0 0.62 0.78"/>
    <geom name="base" type="box" size="0.33 0.17 0.01" pos="0.19 0 -0.14" material="plate"/>
    <geom name="drive_motor_housing" type="cylinder" size="0.035 0.04" pos="0 0 -0.09" material="rubber"/>
    <geom name="disturbance_motor_housing" type="cylinder" size="0.03 0.035" pos="0.4 0.19 -0.095"
          material="rubber"/>
    <geom name="drive_shaft" type="cylinder" fromto="0 0 -0.05 0 0 -0.01" size="0.005" material="steel"/>
    <geom name="sr_shaft" type="cylinder" fromto="0.15 0 -0.13 0.15 0 -0.012" size="0.005" material="steel"/>
    <geom name="load_shaft" type="cylinder" fromto="0.4 0 -0.13 0.4 0 -0.008" size="0.006" material="steel"/>
    <geom name="drive_belt_upper" type="capsule" fromto="0 0.012 -0.03 0.15 0.072 -0.03" size="0.003"
          material="belt"/>
    <geom name="drive_belt_lower" type="capsule" fromto="0 -0.012 -0.03 0.15 -0.072 -0.03" size="0.003"
          material="belt"/>
    <geom name="load_belt_upper" type="capsule" fromto="0.15 0.018 -0.06 0.4 0.072 -0.06" size="0.003"
          material="belt"/>
    <geom name="load_belt_lower" type="capsule" fromto="0.15 -0.018 -0.06 0.4 -0.072 -0.06" size="0.003"
          material="belt"/>
    <geom name="disturbance_belt_upper" type="capsule" fromto="0.4 0.072 -0.09 0.4 0.19 -0.09"
          size="0.002" material="belt"/>
    <body name="drive_disk" pos="0 0 0">
      <joint name="drive" type="hinge" axis="0 0 1" damping="0.004"/>
      <inertial pos="0 0 0" mass="0.3" diaginertia="0.00025 0.00025 0.0004"/>
      <geom name="drive_geom" type="cylinder" size="0.05 0.01" material="body"/>
      <geom name="drive_mark" type="box" size="0.02 0.004 0.012" pos="0.03 0 0" material="marker"/>
      <geom name="drive_pinion" type="cylinder" size="0.012 0.008" pos="0 0 -0.03" material="steel"/>
    </body>
    <body name="sr_pulley" pos="0.15 0 0">
      <joint name="sr" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="0.2" diaginertia="0.00035 0.00035 0.000584"/>
      <geom name="sr_geom" type="cylinder" size="0.04 0.012" material="steel"/>
      <geom name="sr_mark" type="box" size="0.015 0.004 0.014" pos="0.022 0 0" material="marker"/>
      <geom name="sr_pulley_72" type="cylinder" size="0.072 0.006" pos="0 0 -0.03" material="steel"/>
      <geom name="sr_pulley_72_mark" type="box" size="0.02 0.003 0.0065" pos="0.05 0 -0.03" material="marker"/>
      <geom name="sr_pulley_18" type="cylinder" size="0.018 0.006" pos="0 0 -0.06" material="steel"/>
    </body>
    <body name="load_disk" pos="0.4 0 0">
      <joint name="load" type="hinge" axis="0 0 1" damping="0.005"/>
      <inertial pos="0 0 0" mass="1.0" diaginertia="0.004 0.004 0.0065"/>
      <geom name="load_geom" type="cylinder" size="0.13 0.008" material="steel"/>
      <geom name="load_mark" type="box" size="0.05 0.004 0.01" pos="0.07 0 0" material="marker"/>
      <geom name="load_pulley_72" type="cylinder" size="0.072 0.006" pos="0 0 -0.06" material="steel"/>
      <body name="weight_1" pos="0.1 0 0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00015625 0.00015625 0.00015625"/>
        <geom name="weight_1_geom" type="cylinder" size="0.025 0.012" material="brass"/>
      </body>
      <body name="weight_2" pos="0 0.1 0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00015625 0.00015625 0.00015625"/>
        <geom name="weight_2_geom" type="cylinder" size="0.025 0.012" material="brass"/>
      </body>
      <body name="weight_3" pos="-0.1 0 0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00015625 0.00015625 0.00015625"/>
        <geom name="weight_3_geom" type="cylinder" size="0.025 0.012" material="brass"/>
      </body>
      <body name="weight_4" pos="0 -0.1 0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.00015625 0.00015625 0.00015625"/>
        <geom name="weight_4_geom" type="cylinder" size="0.025 0.012" material="brass"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="drive_belt" joint1="sr" joint2="drive" polycoef="0 0.16666666666666666 0 0 0"/>
    <joint name="load_belt" joint1="load" joint2="sr" polycoef="0 0.25 0 0 0"/>
  </equality>
  <actuator>
    <!-- Control effort u [V]: +-10 V, the range of the ECP controller's DAC that commands
         the servo amplifiers (the thesis: "u is the control signal in volts"). -->
    <motor name="drive_motor" joint="drive" gear="5.81" ctrllimited="true" ctrlrange="-10 10"/>
    <motor name="disturbance_motor" joint="load" gear="4" ctrllimited="true" ctrlrange="-10 10"/>
  </actuator>
  <sensor>
    <jointpos name="drive_pos" joint="drive"/>
    <jointvel name="drive_vel" joint="drive"/>
    <jointpos name="sr_pos" joint="sr"/>
    <jointpos name="load_pos" joint="load"/>
    <jointvel name="load_vel" joint="load"/>
  </sensor>
</mujoco>
