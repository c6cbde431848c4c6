<!--
  RexROV (Berg 2012, as published by uuv_simulator) in Fossen's marine convention.

  World frame NED (gravity +z: the MuJoCo world IS NED), body frame FRD (x forward, y starboard,
  z down), SI units. Every number below comes from uuv_simulator's FLU description converted once
  with T = diag(1, -1, -1) (3-vectors) or T M T with T = diag(1, -1, -1, 1, -1, -1) (6x6); see
  models/README.md for the sources, the conversion and the known approximations.

  What MuJoCo integrates here is only the rigid body (mass, inertia) and the thrusters. Added mass,
  damping, buoyancy and current are applied by the project (uvdp_mj) from the <custom> numerics
  below, read back from the compiled model. The geoms are for display and seabed contact only:
  the explicit <inertial> is the vehicle's mass distribution.
-->
<mujoco model="rexrov">
  <compiler angle="radian" autolimits="true"/>

  <!-- Euler: the project splits mj_step1/mj_step2 (exact added mass), which RK4 cannot do.
       density/viscosity 0: MuJoCo's own fluid models are off (the project applies Fossen's). -->
  <option timestep="0.001" gravity="0 0 9.81" integrator="Euler" density="0" viscosity="0"/>

  <!-- actuator user fields: deadzone_lower (N, <= 0), deadzone_upper (N, >= 0), time_constant (s) -->
  <size nuser_actuator="3"/>

  <default>
    <default class="rexrov">
      <site group="4" size="0.03" rgba="0.9 0.1 0.1 1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" material="frame"/>
        <default class="thruster_housing">
          <geom type="cylinder" size="0.11 0.12" material="thruster"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" type="box" material="collision"/>
      </default>
      <default class="thruster">
        <site size="0.04" rgba="1 0.3 0 1"/>
        <!-- RexROV publishes no dead-zone: -60/+80 N is this project's assumption (about 3-4 % of
             the 2000 N maximum, the paper's -300/+400 asymmetry). 0.05 s is uuv's thruster
             time constant (first-order lag), applied by the project's thruster layer. -->
        <motor user="-60 80 0.05"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="foam" rgba="0.95 0.72 0.08 1"/>
    <material name="frame" rgba="0.22 0.22 0.25 1"/>
    <material name="pod" rgba="0.62 0.63 0.66 1"/>
    <material name="thruster" rgba="0.12 0.12 0.12 1"/>
    <material name="glass" rgba="0.3 0.55 0.8 1"/>
    <material name="collision" rgba="0.4 0.5 0.9 0.3"/>
  </asset>

  <!-- Hydrodynamic parameters (MuJoCo has no element for them), body FRD, SI. -->
  <custom>
    <!-- M_A (6x6, row-major, rows/cols X Y Z K M N): T M_A,FLU T, symmetrised (A + A^T)/2
         (the published (6,3) = 10.775 vs (3,6) = 10.774 gives 10.7745). kg, kg m, kg m^2. -->
    <numeric name="added_mass" size="36" data="
      779.79   6.8773   103.32    8.5426   165.54    7.8033
      6.8773   1222     51.29    -409.44  -5.8488    62.726
      103.32   51.29    3659.9   -6.1112  -386.42    10.7745
      8.5426  -409.44  -6.1112    534.9    10.027   -21.019
      165.54  -5.8488  -386.42    10.027   842.69   -1.1162
      7.8033   62.726   10.7745  -21.019  -1.1162    224.32"/>
    <!-- D_l, positive coefficients: D(nu_r) = diag(D_l) + diag(D_q)|nu_r|
         (uuv publishes -X_u ... -N_r, i.e. negative). N s/m, N m s/rad. -->
    <numeric name="damping_linear" size="6" data="74.82 69.48 728.4 268.8 309.77 105"/>
    <!-- D_q, positive. N s^2/m^2, N m s^2/rad^2. -->
    <numeric name="damping_quadratic" size="6" data="748.22 992.53 1821.01 672 774.44 523.27"/>
    <!-- displaced volume, m^3 -->
    <numeric name="volume" size="1" data="1.83826"/>
    <!-- sea water, kg/m^3 -->
    <numeric name="fluid_density" size="1" data="1028"/>
    <!-- r_b from the body origin, body FRD, m: 0.3 m above the centre of gravity -->
    <numeric name="center_of_buoyancy" size="3" data="0 0 -0.3"/>
  </custom>

  <worldbody>
    <body name="rov" childclass="rexrov">
      <freejoint name="root"/>
      <!-- FLU -> FRD: ixy and ixz flip sign, iyz keeps it. kg, kg m^2, about the CG. -->
      <inertial pos="0 0 0" mass="1862.87"
        fullinertia="525.39 794.2 691.23 -1.44 -33.41 2.6"/>

      <!-- display: a work-class frame with a buoyancy block on top (z down: top is -z) -->
      <geom name="buoyancy_block" class="visual" type="box" pos="0 0 -0.55"
        size="1.25 0.72 0.25" material="foam"/>
      <geom name="rail_port" class="visual" type="capsule" size="0.04"
        fromto="-1.2 -0.68 -0.3 1.2 -0.68 -0.3"/>
      <geom name="rail_starboard" class="visual" type="capsule" size="0.04"
        fromto="-1.2 0.68 -0.3 1.2 0.68 -0.3"/>
      <geom name="post_front_port" class="visual" type="capsule" size="0.04"
        fromto="1.2 -0.68 -0.3 1.2 -0.68 0.68"/>
      <geom name="post_front_starboard" class="visual" type="capsule" size="0.04"
        fromto="1.2 0.68 -0.3 1.2 0.68 0.68"/>
      <geom name="post_aft_port" class="visual" type="capsule" size="0.04"
        fromto="-1.2 -0.68 -0.3 -1.2 -0.68 0.68"/>
      <geom name="post_aft_starboard" class="visual" type="capsule" size="0.04"
        fromto="-1.2 0.68 -0.3 -1.2 0.68 0.68"/>
      <geom name="crossbar_front" class="visual" type="capsule" size="0.04"
        fromto="1.2 -0.68 0.68 1.2 0.68 0.68"/>
      <geom name="crossbar_aft" class="visual" type="capsule" size="0.04"
        fromto="-1.2 -0.68 0.68 -1.2 0.68 0.68"/>
      <geom name="skid_port" class="visual" type="box" pos="0 -0.68 0.74" size="1.3 0.05 0.06"/>
      <geom name="skid_starboard" class="visual" type="box" pos="0 0.68 0.74"
        size="1.3 0.05 0.06"/>
      <geom name="electronics_pod" class="visual" type="cylinder" size="0.22"
        fromto="-0.75 0 0.2 0.75 0 0.2" material="pod"/>
      <geom name="camera_housing" class="visual" type="cylinder" size="0.08"
        fromto="1.05 0 -0.1 1.28 0 -0.1" material="glass"/>

      <!-- contact with a seabed (the scene adds it): the published 2.6 x 1.5 x 1.6 m bounding box -->
      <geom name="hull_collision" class="collision" size="1.3 0.75 0.8"/>

      <site name="imu" pos="0 0 0"/>

      <!-- Thrusters (uuv rexrov_actuators.xacro): thrust along each site's z axis, which is the
           thruster link's x axis Rz(yaw) Ry(pitch) Rx(roll) [1 0 0] converted to FRD; p_FRD = T p_FLU. -->
      <site name="thruster_0" class="thruster" pos="-0.890895 -0.334385 -0.528822"
        zaxis="0.159742551440 0.213609991923 -0.963770246796"/>
      <site name="thruster_1" class="thruster" pos="-0.890895 0.334385 -0.528822"
        zaxis="0.159742551440 -0.213609991923 -0.963770246796"/>
      <site name="thruster_2" class="thruster" pos="0.890895 -0.334385 -0.528822"
        zaxis="-0.159742551440 0.213609991923 -0.963770246796"/>
      <site name="thruster_3" class="thruster" pos="0.890895 0.334385 -0.528822"
        zaxis="-0.159742551440 -0.213609991923 -0.963770246796"/>
      <site name="thruster_4" class="thruster" pos="-0.412125 -0.505415 -0.129"
        zaxis="0.707106781187 -0.707106781187 0"/>
      <site name="thruster_5" class="thruster" pos="-0.412125 0.505415 -0.129"
        zaxis="0.707106781187 0.707106781187 0"/>
      <site name="thruster_6" class="thruster" pos="0.412125 -0.505415 -0.129"
        zaxis="-0.707106781187 -0.707106781187 0"/>
      <site name="thruster_7" class="thruster" pos="0.412125 0.505415 -0.129"
        zaxis="-0.707106781187 0.707106781187 0"/>

      <geom name="thruster_0_housing" class="thruster_housing" pos="-0.890895 -0.334385 -0.528822"
        zaxis="0.159742551440 0.213609991923 -0.963770246796"/>
      <geom name="thruster_1_housing" class="thruster_housing" pos="-0.890895 0.334385 -0.528822"
        zaxis="0.159742551440 -0.213609991923 -0.963770246796"/>
      <geom name="thruster_2_housing" class="thruster_housing" pos="0.890895 -0.334385 -0.528822"
        zaxis="-0.159742551440 0.213609991923 -0.963770246796"/>
      <geom name="thruster_3_housing" class="thruster_housing" pos="0.890895 0.334385 -0.528822"
        zaxis="-0.159742551440 -0.213609991923 -0.963770246796"/>
      <geom name="thruster_4_housing" class="thruster_housing" pos="-0.412125 -0.505415 -0.129"
        zaxis="0.707106781187 -0.707106781187 0"/>
      <geom name="thruster_5_housing" class="thruster_housing" pos="-0.412125 0.505415 -0.129"
        zaxis="0.707106781187 0.707106781187 0"/>
      <geom name="thruster_6_housing" class="thruster_housing" pos="0.412125 -0.505415 -0.129"
        zaxis="-0.707106781187 -0.707106781187 0"/>
      <geom name="thruster_7_housing" class="thruster_housing" pos="0.412125 0.505415 -0.129"
        zaxis="-0.707106781187 0.707106781187 0"/>
    </body>
  </worldbody>

  <!-- ctrl = thrust (N) along the site's z axis; +-2000 N (uuv thruster_manager.yaml) -->
  <actuator>
    <motor name="thruster_0" class="thruster" site="thruster_0" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
    <motor name="thruster_1" class="thruster" site="thruster_1" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
    <motor name="thruster_2" class="thruster" site="thruster_2" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
    <motor name="thruster_3" class="thruster" site="thruster_3" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
    <motor name="thruster_4" class="thruster" site="thruster_4" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
    <motor name="thruster_5" class="thruster" site="thruster_5" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
    <motor name="thruster_6" class="thruster" site="thruster_6" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
    <motor name="thruster_7" class="thruster" site="thruster_7" gear="0 0 1 0 0 0" ctrlrange="-2000 2000"/>
  </actuator>

  <sensor>
    <framepos name="rov_pos" objtype="body" objname="rov"/>
    <framequat name="rov_quat" objtype="body" objname="rov"/>
    <gyro name="imu_gyro" site="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0 1 0 0 0"/>
  </keyframe>
</mujoco>
