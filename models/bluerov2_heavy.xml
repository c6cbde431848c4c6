<!--
  BlueROV2 Heavy (Blue Robotics; 8 T200 thrusters) in Fossen's marine convention.

  Parameters: von Benzon, Sørensen, Uth, Jouffroy, Liniger, Pedersen, "An Open-Source Benchmark
  Simulator: Control of a BlueROV2 Underwater Robot", J. Mar. Sci. Eng. 10(12):1898, 2022,
  doi 10.3390/jmse10121898, Table A1 (Heavy) and its thruster layout; T200 limits from Blue
  Robotics' public performance data (16 V). The source is already NED/FRD: no conversion.
  models/README.md gives every number's source, the alternative data set (Wu 2018), the
  disagreements between sources and the approximations.

  World frame NED (gravity +z), body frame FRD (x forward, y starboard, z down), SI units.
  MuJoCo integrates only the rigid body and the thrusters; added mass, damping, buoyancy and current
  are applied by the project (uvdp_mj) from the <custom> numerics, read back from the compiled model.
  The geoms are display and seabed contact only: the explicit <inertial> is the mass distribution.
-->
<mujoco model="bluerov2_heavy">
  <compiler angle="radian" autolimits="true"/>

  <!-- g = 9.82 m/s^2 is von Benzon's value (W = m g, B = rho g V both use |gravity|): the model
       reproduces the published W - B. Euler: the project splits mj_step1/mj_step2 (exact added
       mass). density/viscosity 0: MuJoCo's own fluid models are off. -->
  <option timestep="0.001" gravity="0 0 9.82" integrator="Euler" density="0" viscosity="0"/>

  <!-- actuator user fields (models/README.md, "Bring your own vehicle"):
        1 deadzone_lower (N, linear only)   2 deadzone_upper (N, linear only)
        3 time_constant (s; 0 = derived from K(s) when field 6 = 1)
        4 model: 0 = linear, 1 = t200       5 deadband d (normalised command, t200)
        6 dynamics: 0 = none, 1 = first-order lag, 3 = K(s) of fields 7-11
        7-11 K(s) = (b1 s + b0) / (s^3 + a2 s^2 + a1 s + a0): b1 b0 a2 a1 a0 -->
  <size nuser_actuator="11"/>

  <default>
    <default class="bluerov2">
      <site group="4" size="0.01" rgba="0.9 0.1 0.1 1"/>
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" material="frame"/>
        <default class="thruster_housing">
          <!-- T200: 100 mm diameter, 113 mm long -->
          <geom type="cylinder" size="0.05 0.0565" material="thruster"/>
        </default>
      </default>
      <default class="collision">
        <geom group="3" type="box" material="collision"/>
      </default>
      <default class="thruster">
        <site size="0.015" rgba="1 0.3 0 1"/>
        <!-- T200 at 16 V: ctrl = thrust (N) along the site's z axis, -40.2 (4.1 kgf reverse) to
             +51.5 N (5.25 kgf forward). t200 curve with dead-band 0.075; von Benzon's third-order
             rotor dynamics K(s) (unity DC gain). For its dominant first-order lag instead
             (tau = 1/13.16 s = 0.076 s, derived), set field 6 to 1. -->
        <motor gear="0 0 1 0 0 0" ctrlrange="-40.2 51.5"
          user="0 0 0 1 0.075 3 6136 108700 89 9258 108700"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="frame" rgba="0.1 0.1 0.12 1"/>
    <material name="foam" rgba="0.1 0.3 0.75 1"/>
    <material name="tube" rgba="0.8 0.85 0.9 0.6"/>
    <material name="cap" rgba="0.35 0.35 0.38 1"/>
    <material name="thruster" rgba="0.12 0.12 0.12 1"/>
    <material name="collision" rgba="0.4 0.5 0.9 0.3"/>
  </asset>

  <!-- Hydrodynamic parameters (MuJoCo has no element for them), body FRD, SI: von Benzon 2022
       Table A1 (Heavy); the paper prints the derivatives without their minus signs. -->
  <custom>
    <!-- M_A = diag(X_u', Y_v', Z_w', K_p', M_q', N_r') magnitudes, 6x6 row-major.
         kg, kg m^2. -->
    <numeric name="added_mass" size="36" data="
      6.36  0     0      0      0      0
      0     7.12  0      0      0      0
      0     0     18.68  0      0      0
      0     0     0      0.189  0      0
      0     0     0      0      0.135  0
      0     0     0      0      0      0.222"/>
    <!-- D_l, positive: D(nu_r) = diag(D_l) + diag(D_q)|nu_r|. N s/m, N m s/rad. -->
    <numeric name="damping_linear" size="6" data="13.7 0 33.0 0 0.8 0"/>
    <!-- D_q, positive. N s^2/m^2, N m s^2/rad^2. -->
    <numeric name="damping_quadratic" size="6" data="141 217 190 1.19 0.47 1.5"/>
    <!-- displaced volume, m^3 -->
    <numeric name="volume" size="1" data="0.0134"/>
    <!-- fresh water (von Benzon), kg/m^3 -->
    <numeric name="fluid_density" size="1" data="1000"/>
    <!-- r_b from the body origin (= CG), body FRD, m: 1 cm above the CG -->
    <numeric name="center_of_buoyancy" size="3" data="0 0 -0.01"/>
  </custom>

  <worldbody>
    <body name="bluerov2" childclass="bluerov2">
      <freejoint name="root"/>
      <!-- the body origin is the CG; principal axes = body axes (no products published) -->
      <inertial pos="0 0 0" mass="13.5" diaginertia="0.26 0.23 0.37"/>

      <!-- display: the Heavy frame (two side panels, cross members), the 4" electronics tube,
           a battery tube, the buoyancy foam on top (z down: top is -z) -->
      <geom name="panel_port" class="visual" type="box" pos="0 -0.19 0" size="0.2285 0.006 0.127"/>
      <geom name="panel_starboard" class="visual" type="box" pos="0 0.19 0"
        size="0.2285 0.006 0.127"/>
      <geom name="crossbar_front" class="visual" type="box" pos="0.2 0 0.11"
        size="0.012 0.19 0.012"/>
      <geom name="crossbar_aft" class="visual" type="box" pos="-0.2 0 0.11"
        size="0.012 0.19 0.012"/>
      <geom name="foam_port" class="visual" type="box" pos="0 -0.12 -0.085"
        size="0.2 0.065 0.042" material="foam"/>
      <geom name="foam_starboard" class="visual" type="box" pos="0 0.12 -0.085"
        size="0.2 0.065 0.042" material="foam"/>
      <geom name="electronics_tube" class="visual" type="cylinder" size="0.057"
        fromto="-0.15 0 0 0.17 0 0" material="tube"/>
      <geom name="dome" class="visual" type="sphere" pos="0.17 0 0" size="0.05" material="tube"/>
      <geom name="battery_tube" class="visual" type="cylinder" size="0.035"
        fromto="-0.12 0 0.09 0.12 0 0.09" material="cap"/>

      <!-- contact with a seabed (the scene adds it): the 457 x 575 x 254 mm outline (Heavy) -->
      <geom name="hull_collision" class="collision" size="0.2285 0.2875 0.127"/>

      <site name="imu" pos="0 0 0"/>

      <!-- Thrusters (von Benzon 2022; reference/bluerov2_heavy.md §2): thrust along each site's
           z axis = the published unit direction of positive thrust; positions from the CG. -->
      <site name="thruster_1" class="thruster" pos="0.156 0.111 0.085"
        zaxis="0.707106781187 -0.707106781187 0"/>
      <site name="thruster_2" class="thruster" pos="0.156 -0.111 0.085"
        zaxis="0.707106781187 0.707106781187 0"/>
      <site name="thruster_3" class="thruster" pos="-0.156 0.111 0.085"
        zaxis="-0.707106781187 -0.707106781187 0"/>
      <site name="thruster_4" class="thruster" pos="-0.156 -0.111 0.085"
        zaxis="-0.707106781187 0.707106781187 0"/>
      <site name="thruster_5" class="thruster" pos="0.12 0.218 0" zaxis="0 0 -1"/>
      <site name="thruster_6" class="thruster" pos="0.12 -0.218 0" zaxis="0 0 -1"/>
      <site name="thruster_7" class="thruster" pos="-0.12 0.218 0" zaxis="0 0 -1"/>
      <site name="thruster_8" class="thruster" pos="-0.12 -0.218 0" zaxis="0 0 -1"/>

      <geom name="thruster_1_housing" class="thruster_housing" pos="0.156 0.111 0.085"
        zaxis="0.707106781187 -0.707106781187 0"/>
      <geom name="thruster_2_housing" class="thruster_housing" pos="0.156 -0.111 0.085"
        zaxis="0.707106781187 0.707106781187 0"/>
      <geom name="thruster_3_housing" class="thruster_housing" pos="-0.156 0.111 0.085"
        zaxis="-0.707106781187 -0.707106781187 0"/>
      <geom name="thruster_4_housing" class="thruster_housing" pos="-0.156 -0.111 0.085"
        zaxis="-0.707106781187 0.707106781187 0"/>
      <geom name="thruster_5_housing" class="thruster_housing" pos="0.12 0.218 0" zaxis="0 0 -1"/>
      <geom name="thruster_6_housing" class="thruster_housing" pos="0.12 -0.218 0" zaxis="0 0 -1"/>
      <geom name="thruster_7_housing" class="thruster_housing" pos="-0.12 0.218 0" zaxis="0 0 -1"/>
      <geom name="thruster_8_housing" class="thruster_housing" pos="-0.12 -0.218 0"
        zaxis="0 0 -1"/>
    </body>
  </worldbody>

  <!-- ctrl = thrust (N) along the site's z axis (the thruster default class) -->
  <actuator>
    <motor name="thruster_1" class="thruster" site="thruster_1"/>
    <motor name="thruster_2" class="thruster" site="thruster_2"/>
    <motor name="thruster_3" class="thruster" site="thruster_3"/>
    <motor name="thruster_4" class="thruster" site="thruster_4"/>
    <motor name="thruster_5" class="thruster" site="thruster_5"/>
    <motor name="thruster_6" class="thruster" site="thruster_6"/>
    <motor name="thruster_7" class="thruster" site="thruster_7"/>
    <motor name="thruster_8" class="thruster" site="thruster_8"/>
  </actuator>

  <sensor>
    <framepos name="rov_pos" objtype="body" objname="bluerov2"/>
    <framequat name="rov_quat" objtype="body" objname="bluerov2"/>
    <gyro name="imu_gyro" site="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0 1 0 0 0"/>
  </keyframe>
</mujoco>
