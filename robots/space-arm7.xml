<!--
  space-arm7: S1 of the seed (Nenchev 2013, Sect. 3): a redundant 7-DOF arm on a free-floating satellite,
  zero gravity. Orientation-only RNS: 7 - 3 = 4 dimensions; full spatial RNS: 7 - 6 = 1.

  Sources:
    D. Dimitrov, bmsd toolbox, models/model_7dof.m (github.com/drdv/bmsd): base mass 1000 kg, base inertia
    1200*E kg m^2, the seven link masses 35.01, 30, 22.69, 21.38, 16.75, 26.17, 18.07 kg, and the mounting point
    of joint 1, SP.J(1).t = [0.65 0 0.75] m from the base CoM.
    Everything else is chosen: bmsd's model_7dof.m has joints 3, 4, 5 parallel (not an S-R-S arm), so its joint
    geometry and link inertias are not used. Chosen here: an anthropomorphic S-R-S-like arm (axes z y z y z y z
    at q = 0, the arm pointing along the base +z axis), ETS-like link lengths 0.25, 0.2, 0.7, 0.35, 0.45, 0.15 m
    between joints plus a 0.2 m hand (reach from joint 2 to the tool 2.05 m), and link inertias of uniform solid
    cylinders along the link axis: Ixx = Iyy = m (3 r^2 + l^2) / 12, Izz = m r^2 / 2, CoM at mid-length.
  The three reaction wheels of model_7dof.m are left out: free-floating base.
-->
<mujoco model="space-arm7">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>  <!-- zero gravity: free-floating in orbit -->

  <default>
    <geom contype="0" conaffinity="0" density="0" rgba="0.85 0.85 0.85 1"/>
    <joint type="hinge"/>
    <default class="roll">
      <joint axis="0 0 1" range="-2.967 2.967"/>  <!-- roll joints +-170 deg: chosen -->
    </default>
    <default class="pitch">
      <joint axis="0 1 0" range="-2.094 2.094"/>  <!-- pitch joints +-120 deg: chosen -->
    </default>
    <motor gear="1"/>
  </default>

  <worldbody>
    <light pos="0 0 8" dir="0 0 -1" directional="true"/>
    <body name="base" pos="0 0 0">
      <freejoint name="root"/>
      <!-- bmsd model_7dof.m SP.L(1): m = 1000 kg, I = 1200*E kg m^2 about the CoM -->
      <inertial pos="0 0 0" mass="1000" diaginertia="1200 1200 1200"/>
      <geom type="box" size="0.75 0.75 0.75" rgba="0.8 0.7 0.3 1"/>  <!-- looks only: chosen -->
      <geom type="box" pos="0 2.6 0" size="0.7 1.8 0.02" rgba="0.2 0.3 0.7 1"/>  <!-- solar paddle, looks only -->
      <geom type="box" pos="0 -2.6 0" size="0.7 1.8 0.02" rgba="0.2 0.3 0.7 1"/>
      <site name="base_com" pos="0 0 0" size="0.05"/>

      <!-- joint 1 (shoulder yaw) at SP.J(1).t = [0.65 0 0.75] of bmsd model_7dof.m -->
      <body name="link1" pos="0.65 0 0.75">
        <joint name="j1" class="roll"/>
        <!-- mass 35.01 kg: bmsd model_7dof.m SP.L(2); l = 0.25, r = 0.09: chosen -->
        <inertial pos="0 0 0.125" mass="35.01" diaginertia="0.253239 0.253239 0.14179"/>
        <geom type="cylinder" fromto="0 0 0 0 0 0.25" size="0.09"/>

        <!-- joint 2 (shoulder pitch), 0.25 m above joint 1: chosen -->
        <body name="link2" pos="0 0 0.25">
          <joint name="j2" class="pitch"/>
          <!-- mass 30 kg: bmsd SP.L(3); l = 0.2, r = 0.09: chosen -->
          <inertial pos="0 0 0.1" mass="30" diaginertia="0.16075 0.16075 0.1215"/>
          <geom type="capsule" fromto="0 -0.1 0 0 0.1 0" size="0.09"/>
          <geom type="cylinder" fromto="0 0 0 0 0 0.2" size="0.08"/>

          <!-- joint 3 (upper-arm roll), 0.2 m above joint 2: chosen -->
          <body name="link3" pos="0 0 0.2">
            <joint name="j3" class="roll"/>
            <!-- mass 22.69 kg: bmsd SP.L(4); upper arm l = 0.7, r = 0.07: chosen -->
            <inertial pos="0 0 0.35" mass="22.69" diaginertia="0.954304 0.954304 0.0555905"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.7" size="0.07"/>

            <!-- joint 4 (elbow pitch), 0.7 m above joint 3 (upper arm 0.9 m from joint 2): chosen -->
            <body name="link4" pos="0 0 0.7">
              <joint name="j4" class="pitch" range="-2.618 2.618"/>  <!-- elbow +-150 deg: chosen -->
              <!-- mass 21.38 kg: bmsd SP.L(5); l = 0.35, r = 0.07: chosen -->
              <inertial pos="0 0 0.175" mass="21.38" diaginertia="0.244445 0.244445 0.052381"/>
              <geom type="capsule" fromto="0 -0.08 0 0 0.08 0" size="0.08"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.35" size="0.065"/>

              <!-- joint 5 (forearm roll), 0.35 m beyond joint 4: chosen -->
              <body name="link5" pos="0 0 0.35">
                <joint name="j5" class="roll"/>
                <!-- mass 16.75 kg: bmsd SP.L(6); l = 0.45, r = 0.06: chosen -->
                <inertial pos="0 0 0.225" mass="16.75" diaginertia="0.297731 0.297731 0.03015"/>
                <geom type="capsule" fromto="0 0 0 0 0 0.45" size="0.06"/>

                <!-- joint 6 (wrist pitch), 0.45 m beyond joint 5 (forearm 0.8 m): chosen -->
                <body name="link6" pos="0 0 0.45">
                  <joint name="j6" class="pitch"/>
                  <!-- mass 26.17 kg: bmsd SP.L(7); l = 0.15, r = 0.08: chosen -->
                  <inertial pos="0 0 0.075" mass="26.17" diaginertia="0.0909408 0.0909408 0.083744"/>
                  <geom type="capsule" fromto="0 -0.07 0 0 0.07 0" size="0.07"/>
                  <geom type="cylinder" fromto="0 0 0 0 0 0.15" size="0.06"/>

                  <!-- joint 7 (wrist roll), 0.15 m beyond joint 6: chosen -->
                  <body name="link7" pos="0 0 0.15">
                    <joint name="j7" class="roll"/>
                    <!-- mass 18.07 kg: bmsd SP.L(8); hand l = 0.2, r = 0.07: chosen -->
                    <inertial pos="0 0 0.1" mass="18.07" diaginertia="0.0823691 0.0823691 0.0442715"/>
                    <geom type="cylinder" fromto="0 0 0 0 0 0.18" size="0.07" rgba="0.6 0.6 0.65 1"/>
                    <!-- end-effector point 0.2 m beyond joint 7 on its axis: chosen -->
                    <site name="tool" pos="0 0 0.2" size="0.03" rgba="1 0.2 0.2 1"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>  <!-- torque limits: none published; unlimited -->
    <motor name="j1" joint="j1"/>
    <motor name="j2" joint="j2"/>
    <motor name="j3" joint="j3"/>
    <motor name="j4" joint="j4"/>
    <motor name="j5" joint="j5"/>
    <motor name="j6" joint="j6"/>
    <motor name="j7" joint="j7"/>
  </actuator>

  <custom>
    <!-- default: the full spatial base (6 rows; RNS of dimension 7 - 6 = 1) -->
    <text name="rnsqp:partition:base" data="base=root; active=*"/>
    <!-- orientation only (3 rows; RNS of dimension 7 - 3 = 4); the linear base rows are solved out -->
    <text name="rnsqp:partition:attitude" data="base=root[3:6]; eliminate=root[0:3]; active=*"/>
  </custom>

  <keyframe>
    <!-- home: chosen; shoulder pitched, elbow bent, wrist bent, rolls off zero (non-singular; see verification) -->
    <key name="home" qpos="0 0 0 1 0 0 0  0.2 -1.2 -0.8 1.6 0.3 1.2 0.6"/>
  </keyframe>
</mujoco>
