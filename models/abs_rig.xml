<!-- Inteco two-wheel ABS rig (section 4.7, Figure 4.2, Table 4.1).

     Lower wheel ("road", r2 = 0.099 m, J2 = 2.56e-2 kg m^2, viscous q2 = 2.14e-4,
     static friction M20 = 9.25e-2 N m as the hinge's frictionloss) on a fixed hinge;
     it stands for the road and, through its inertia, for the vehicle's mass.
     Upper wheel ("wheel", hinge axis -y so that rolling with the road is positive; the car wheel: r1 = 0.0995 m, J1 = 7.53e-3, q1 = 1.18e-4,
     M10 = 3.2e-3) on a bearing in the balance lever. The lever pivots about "lever"
     at L = 0.370 m from the contact point, the line L making phi = 65.61 deg with the
     contact normal (vertical here): pivot = contact + L (sin phi, 0, cos phi), downstream of the
     road surface (which moves +x at the contact), so that braking friction presses the
     lever down as in (4.64). Its
     mass, 5.935 kg at the wheel centre, gives the gravitational torque about the pivot
     M_g = m g L sin(phi) = 19.62 N m of Table 4.1; with M_g (and the brake's reaction,
     the bearing friction and the tangential force) the lever presses the car wheel on
     the road wheel, and the normal force F_n is MuJoCo's contact force (4.64 is then a
     consequence, not an input).

     Vehicle mass and road gradient (cases 2-3 of the thesis): the road wheel's inertia
     stands for the vehicle's mass and the lever's weight for the wheel load; a mass
     change scales both, an uphill gradient theta scales the load by cos(theta) and adds
     a torque -J2 g sin(theta) / r2 on the road wheel (smc_mj.plants.abs_rig applies these).

     Contact: frictionless (condim 1); the tangential force mu(lambda) F_n is applied
     to both wheels each physics step by smc_mj.plants.abs_rig. The car wheel's
     collision geom is a sphere of radius r1 (the visual is the cylinder): MuJoCo
     collides sphere-cylinder analytically, with the normal along the line of centres,
     while cylinder-cylinder goes through the general convex collider, whose normal
     tilts step to step (+-3e-3 rad here); the slip velocity projected on that normal
     is a spurious normal velocity the contact damping turns into a force swing every
     step (8 N at 20 % slip, 43-83 N with the tangential force; see abs_rig.py).

     Brake: first-order actuator (4.73), T_b' = c31 (b(u) - T_b), c31 = 20.37 1/s
     (filterexact, time constant 1/c31); ctrl is b(u) of (4.74), computed by the plant
     from the command u with the dead zone u0 = 0.415, b1 = 15.264, b2 = -6.21 (the
     custom numerics below), limited to u <= 1. The torque opposes the car wheel's
     rotation (gear -1, valid while the wheel turns forwards; runs end before it stops). -->
<mujoco model="abs_rig">
  <include file="common.xml"/>
  <option timestep="1e-4" integrator="implicitfast" gravity="0 0 -9.81"/>
  <custom>
    <numeric name="brake_b1" data="15.264"/>
    <numeric name="brake_b2" data="-6.21"/>
    <numeric name="brake_u0" data="0.415"/>
    <numeric name="lever_L" data="0.370"/>
    <numeric name="lever_phi" data="1.14511"/>
  </custom>
  <default>
    <default class="contact">
      <geom contype="1" conaffinity="1" condim="1" solref="0.002 1" solimp="0.95 0.99 0.001"
            rgba="0 0 0 0" group="3"/>
    </default>
  </default>
  <worldbody>
    <light name="key" pos="0 -1.2 1.2" dir="0 1 -1"/>
    <geom name="floor" type="plane" size="1 1 0.1" pos="0 0 -0.15" material="floor"/>
    <geom name="stand" type="box" size="0.03 0.04 0.07" pos="0 0.06 -0.08" material="steel"/>
    <geom name="pivot_post" type="box" size="0.02 0.02 0.2" pos="0.33698 0.06 0.05179" material="steel"/>
    <camera name="front" pos="0.12 -1.1 0.12" xyaxes="1 0 0 0 0 1"/>
    <body name="road_wheel" pos="0 0 0">
      <joint name="road" type="hinge" axis="0 1 0" damping="2.14e-4" frictionloss="9.25e-2"/>
      <inertial pos="0 0 0" mass="5" diaginertia="0.0128 0.0256 0.0128"/>
      <geom name="road_geom" type="cylinder" size="0.099 0.02" euler="1.5707963 0 0" material="steel"/>
      <geom name="road_mark" type="box" size="0.012 0.021 0.004" pos="0.08 0 0" material="marker"/>
      <geom name="road_contact" class="contact" type="cylinder" size="0.099 0.02" euler="1.5707963 0 0"/>
    </body>
    <body name="lever_arm" pos="0.33698 0 0.25179">
      <joint name="lever" type="hinge" axis="0 1 0"/>
      <inertial pos="-0.33698 0 -0.05329" mass="5.935" diaginertia="0.01 0.01 0.01"/>
      <geom name="lever_geom" type="capsule" fromto="0 -0.04 0 -0.33698 -0.04 -0.05329" size="0.008" material="link"/>
      <body name="car_wheel" pos="-0.33698 0 -0.05329">
        <joint name="wheel" type="hinge" axis="0 -1 0" damping="1.18e-4" frictionloss="3.2e-3"/>
        <inertial pos="0 0 0" mass="0.001" diaginertia="0.004 7.53e-3 0.004"/>
        <geom name="wheel_geom" type="cylinder" size="0.0995 0.02" euler="1.5707963 0 0" material="rubber"/>
        <geom name="wheel_mark" type="box" size="0.012 0.021 0.004" pos="0.08 0 0" material="marker"/>
        <geom name="wheel_contact" class="contact" type="sphere" size="0.0995"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="brake" joint="wheel" dyntype="filterexact" dynprm="0.0490918" gear="-1"
             ctrlrange="0 9.054"/>
  </actuator>
  <sensor>
    <jointvel name="car_speed" joint="wheel"/>
    <jointvel name="road_speed" joint="road"/>
    <jointvel name="lever_rate" joint="lever"/>
    <!-- the wheel contact's normal force [N] (found, then the contact-frame force): what
         the tangential force law reads, kept in sensordata for the compiled loop -->
    <contact name="wheel_normal_force" geom1="road_contact" geom2="wheel_contact" num="1" data="found force"
             reduce="none"/>
  </sensor>
</mujoco>
