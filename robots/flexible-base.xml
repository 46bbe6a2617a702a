<!--
  flexible-base: S2 of the seed (Nenchev 2013, Sect. 4.1, Fig. 5): a redundant 7-DOF arm on a single-body
  flexible base, the base held to the fixed world by a 6-D spring-damper (Eq. 20: F_b = -D_b V_b - K_b dX_b),
  gravity on.

  The base: ONE body "base" with six joints, slides bx by bz (world x y z) then hinges brx bry brz (about the
  base CoM, which is the body origin), each with stiffness, damping and springref; no actuators. For small
  deflections these six coordinates are the spatial base displacement dX_b of Eq. (20) and K_b, D_b are
  diagonal. Base mass, size, stiffness and damping: chosen (no source models a specific system):
    base 50 kg box 0.6 x 0.6 x 0.3 m (solid-box inertia); stiffness chosen so that the six modes of the base
    with the arm locked at home lie between about 1 and 3 Hz, damping d_i = 2 zeta sqrt(k_i M_ii) with
    zeta = 0.03 (light, so vibration is visible). Coupled modes with the arm locked at home (gravity
    stiffness included; tilt and sway mix through the arm's height): 1.35, 1.35 Hz (zeta 0.029, rocking
    brx/bry + sway), 2.17, 2.17 Hz (zeta 0.035, sway bx/by + rocking), 2.57 Hz (zeta 0.031, yaw brz),
    2.93 Hz (zeta 0.030, heave bz).
  Static sag: springref is set so that at home, with the arm held by its motors, the base rests at exactly
  zero deflection under gravity (springref_i = g_i(home) / k_i, g = gravity generalized force on the base
  joints at home: g = [0, 0, 581.40 N, 6.377 N m, -7.726 N m, 0]). If the arm moves, its weight shifts and
  the rest deflection changes a little (the brx/bry springrefs are those of home only). Without this offset
  (springref = 0) the static sag at home would be bz -29.1 mm, brx -0.58 deg, bry 0.70 deg (linearized).

  The arm: a redundant 7-DOF S-R-S arm of the DLR LWR / Rollin' Justin class.
    Link masses: SpaceDyn JustinS.def arm link masses 1.06488, 1.78201, 1.78201, 1.76068, 1.05615, 1.59936,
    0.221118 kg (9.27 kg an arm), as listed in reference/parameters.md.
    Link lengths (0.31, 0.2, 0.2, 0.2, 0.19, 0.078 m between joints, 0.1 m hand; LWR-like), axes z y z y z y z,
    joint ranges and inertias (uniform solid cylinders, Ixx = Iyy = m (3 r^2 + l^2)/12, Izz = m r^2/2): chosen.
-->
<mujoco model="flexible-base">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81"/>

  <default>
    <geom contype="0" conaffinity="0" density="0" rgba="0.85 0.85 0.85 1"/>
    <joint type="hinge"/>
    <default class="roll">
      <joint axis="0 0 1" range="-2.967 2.967"/>  <!-- +-170 deg: chosen -->
    </default>
    <default class="pitch">
      <joint axis="0 1 0" range="-2.094 2.094"/>  <!-- +-120 deg: chosen -->
    </default>
    <motor gear="1"/>
  </default>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="3 3 0.05" rgba="0.4 0.45 0.5 1"/>  <!-- looks only -->
    <geom name="pedestal" type="cylinder" fromto="0 0 0 0 0 0.33" size="0.2" rgba="0.35 0.35 0.35 1"/>  <!-- looks only -->

    <!-- base CoM 0.5 m above the floor: chosen -->
    <!-- One joint per body (robots/CONVENTIONS.md): the six base coordinates are a chain of massless-in-effect
         carrier bodies (1e-6 kg, 1e-9 kg m^2: MuJoCo needs a positive mass), then the base body itself. -->
    <body name="base_carrier_x" pos="0 0 0.5">
      <!-- 6-D spring-damper (Eq. 20), all chosen; k in N/m or N m/rad, damping in N s/m or N m s/rad;
           springref = g_i(home) / k_i (zero rest deflection at home under gravity) -->
      <joint name="bx" type="slide" axis="1 0 0" stiffness="9000" damping="43.82" springref="0"/>
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
    <body name="base_carrier_y">
      <joint name="by" type="slide" axis="0 1 0" stiffness="9000" damping="43.82" springref="0"/>
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
    <body name="base_carrier_z">
      <joint name="bz" type="slide" axis="0 0 1" stiffness="20000" damping="65.32" springref="0.029070075"/>
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
    <body name="base_carrier_rx">
      <joint name="brx" type="hinge" axis="1 0 0" stiffness="700" damping="4.46" springref="0.00911052083"/>
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
    <body name="base_carrier_ry">
      <joint name="bry" type="hinge" axis="0 1 0" stiffness="700" damping="4.48" springref="-0.0110365229"/>
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9"/>
    <body name="base">
      <joint name="brz" type="hinge" axis="0 0 1" stiffness="800" damping="3.04" springref="0"/>
      <!-- 50 kg, solid box 0.6 x 0.6 x 0.3 m: chosen -->
      <inertial pos="0 0 0" mass="50" diaginertia="1.875 1.875 3"/>
      <geom type="box" size="0.3 0.3 0.15" rgba="0.8 0.7 0.3 1"/>
      <site name="base_com" pos="0 0 0" size="0.02"/>

      <!-- joint 1 on the top face of the base, on its axis: chosen -->
      <body name="link1" pos="0 0 0.15">
        <joint name="j1" class="roll"/>
        <!-- 1.06488 kg: SpaceDyn JustinS.def; l = 0.31, r = 0.06: chosen -->
        <inertial pos="0 0 0.155" mass="1.06488" diaginertia="0.00948631 0.00948631 0.00191678"/>
        <geom type="cylinder" fromto="0 0 0 0 0 0.31" size="0.06"/>
        <body name="link2" pos="0 0 0.31">
          <joint name="j2" class="pitch"/>
          <!-- 1.78201 kg: JustinS.def; l = 0.2, r = 0.06: chosen -->
          <inertial pos="0 0 0.1" mass="1.78201" diaginertia="0.00754384 0.00754384 0.00320762"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.06"/>
          <body name="link3" pos="0 0 0.2">
            <joint name="j3" class="roll"/>
            <!-- 1.78201 kg: JustinS.def; l = 0.2, r = 0.06: chosen -->
            <inertial pos="0 0 0.1" mass="1.78201" diaginertia="0.00754384 0.00754384 0.00320762"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.06"/>
            <body name="link4" pos="0 0 0.2">
              <joint name="j4" class="pitch" range="-2.618 2.618"/>  <!-- elbow +-150 deg: chosen -->
              <!-- 1.76068 kg: JustinS.def; l = 0.2, r = 0.06: chosen -->
              <inertial pos="0 0 0.1" mass="1.76068" diaginertia="0.00745355 0.00745355 0.00316922"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.055"/>
              <body name="link5" pos="0 0 0.2">
                <joint name="j5" class="roll"/>
                <!-- 1.05615 kg: JustinS.def; l = 0.19, r = 0.05: chosen -->
                <inertial pos="0 0 0.095" mass="1.05615" diaginertia="0.00383734 0.00383734 0.00132019"/>
                <geom type="capsule" fromto="0 0 0 0 0 0.19" size="0.05"/>
                <body name="link6" pos="0 0 0.19">
                  <joint name="j6" class="pitch"/>
                  <!-- 1.59936 kg: JustinS.def; l = 0.078, r = 0.05: chosen -->
                  <inertial pos="0 0 0.039" mass="1.59936" diaginertia="0.00181048 0.00181048 0.0019992"/>
                  <geom type="sphere" size="0.055"/>
                  <body name="link7" pos="0 0 0.078">
                    <joint name="j7" class="roll"/>
                    <!-- 0.221118 kg: JustinS.def; l = 0.1, r = 0.04: chosen -->
                    <inertial pos="0 0 0.05" mass="0.221118" diaginertia="0.000272712 0.000272712 0.000176894"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 0.09" size="0.04" rgba="0.6 0.6 0.65 1"/>
                    <!-- end-effector point 0.1 m beyond joint 7 on its axis: chosen -->
                    <site name="tool" pos="0 0 0.1" size="0.02" rgba="1 0.2 0.2 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    </body></body></body></body></body>
  </worldbody>

  <actuator>  <!-- arm joints only; the six base joints are passive (elastic). Torque limits: none given -->
    <motor name="j1" joint="j1"/>
    <motor name="j2" joint="j2"/>
    <motor name="j3" joint="j3"/>
    <motor name="j4" joint="j4"/>
    <motor name="j5" joint="j5"/>
    <motor name="j6" joint="j6"/>
    <motor name="j7" joint="j7"/>
  </actuator>

  <custom>
    <!-- the flexible base: 6 rows; 7 active joints leave a 1-dimensional RNS -->
    <text name="rnsqp:partition:base" data="base=bx by bz brx bry brz; active=*"/>
  </custom>

  <keyframe>
    <!-- home: base at zero deflection; arm bent, non-singular (chosen) -->
    <key name="home" qpos="0 0 0 0 0 0  0.3 0.7 -0.3 -1.4 0.4 0.9 0.2"/>
  </keyframe>
</mujoco>
