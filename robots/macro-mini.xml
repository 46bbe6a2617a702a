<!--
  macro-mini: S3 of the seed (Nenchev 2013, Sect. 4.2, Figs. 4 and 6): a macro/mini system of the JEMRMS /
  Small Fine Arm class, fixed to the world (the ISS), zero gravity. Paper's model (footnote 3, Hara et al.
  2010): k = 3 passive elastic macro joints q1..q3 and n = 9 mini joints q4..q12, so M_Mm is 3 x 9 and the
  RNS of the macro/mini system is 6-dimensional.

  Sources for the class: JAXA, "Kibo" robot arm specification (humans-in-space.jaxa.jp glossary, JEMRMS):
  main arm about 10 m, 780 kg, 6 joints; small fine arm 6 joints (JAXA MFD page iss.jaxa.jp: about 1.5 m).
  Hara et al. (2010) link masses and joint stiffness/damping are not public: every number below is chosen.
  Macro (chosen): yaw q1 about the world z axis, pitch q2, elbow pitch q3; a 0.8 m shoulder column and booms
  of 4.5 m and 4.7 m (10.0 m in all), 130 + 330 + 320 = 780 kg (the JAXA main-arm mass), uniform solid
  cylinders of radius 0.2 m. The home bend (boom 1 pitched up 0.5 rad, elbow bent 1.6 rad) is built into the
  body orientations, so home is q1 = q2 = q3 = 0 = springref (no static load in zero gravity).
  Joint stiffness k_i (N m/rad) chosen so that the macro modes with the mini arm locked at home are a few
  tenths of a Hz, damping d_i (N m s/rad) = 2 zeta sqrt(k_i M_ii) with zeta = 0.02. Resulting coupled modes:
  0.30 Hz (zeta 0.020, mostly q1), 0.37 Hz (zeta 0.017), 0.78 Hz (zeta 0.028).
  Mini (chosen, SFA class): 9 joints roll/pitch alternating (z y z y z y z y z), links 0.15, 0.15, 0.3, 0.1,
  0.3, 0.1, 0.15, 0.1, 0.15 m (1.5 m), masses 20, 20, 18, 16, 14, 12, 10, 6, 4 kg (120 kg; JAXA gives 190 kg
  for its 6-joint small arm), uniform solid cylinders along the link axis: Ixx = Iyy = m (3 r^2 + l^2)/12,
  Izz = m r^2 / 2, CoM at mid-length.
-->
<mujoco model="macro-mini">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0"/>  <!-- zero gravity: on orbit -->

  <default>
    <geom contype="0" conaffinity="0" density="0" rgba="0.85 0.85 0.85 1"/>
    <joint type="hinge"/>
    <default class="macro">
      <joint axis="0 1 0"/>  <!-- passive elastic joints: unlimited (deflections stay small) -->
    </default>
    <default class="roll">
      <joint axis="0 0 1" range="-2.967 2.967"/>  <!-- +-170 deg: chosen -->
    </default>
    <default class="pitch">
      <joint axis="0 1 0" range="-2.094 2.094"/>  <!-- +-120 deg: chosen -->
    </default>
    <motor gear="1"/>
  </default>

  <worldbody>
    <light pos="0 0 12" dir="0 0 -1" directional="true"/>
    <!-- the JEM module (looks only): the macro arm is fixed to it -->
    <geom name="jem" type="box" pos="-2.5 0 -1.0" size="2.5 2.2 1.0" rgba="0.75 0.75 0.7 1"/>

    <!-- q1: shoulder yaw about the world z axis at the attachment point (chosen) -->
    <body name="macro1" pos="0 0 0">
      <joint name="q1" class="macro" axis="0 0 1" stiffness="50000" damping="1060" springref="0"/>
      <!-- 130 kg shoulder column, l = 0.8, r = 0.2: chosen -->
      <inertial pos="0 0 0.4" mass="130" diaginertia="8.23333 8.23333 2.6"/>
      <geom type="cylinder" fromto="0 0 0 0 0 0.8" size="0.2" rgba="0.9 0.9 0.9 1"/>

      <!-- q2: shoulder pitch 0.8 m up; boom 1 along local x, pitched up 0.5 rad at home (quat = Ry(-0.5)) -->
      <body name="macro2" pos="0 0 0.8" quat="0.9689124217106448 0 -0.2474039592545229 0">
        <joint name="q2" class="macro" stiffness="100000" damping="1590" springref="0"/>
        <!-- 330 kg boom, l = 4.5, r = 0.2 (axis x): chosen -->
        <inertial pos="2.25 0 0" mass="330" diaginertia="6.6 560.175 560.175"/>
        <geom type="capsule" fromto="0 0 0 4.5 0 0" size="0.2"/>

        <!-- q3: elbow pitch at the end of boom 1; boom 2 bent down 1.6 rad at home (quat = Ry(1.6)) -->
        <body name="macro3" pos="4.5 0 0" quat="0.6967067093471654 0 0.7173560908995228 0">
          <joint name="q3" class="macro" stiffness="76000" damping="807" springref="0"/>
          <!-- 320 kg boom with wrist, l = 4.7, r = 0.2 (axis x): chosen -->
          <inertial pos="2.35 0 0" mass="320" diaginertia="6.4 592.267 592.267"/>
          <geom type="capsule" fromto="0 0 0 4.7 0 0" size="0.2"/>
          <site name="macro_tip" pos="4.7 0 0" size="0.06"/>

          <!-- mini arm mounted at the macro tip, its z axis along boom 2 (quat = Ry(pi/2)) -->
          <body name="mini1" pos="4.7 0 0" quat="0.7071067811865476 0 0.7071067811865475 0">
            <joint name="q4" class="roll"/>
            <!-- 20 kg, l = 0.15, r = 0.1: chosen -->
            <inertial pos="0 0 0.075" mass="20" diaginertia="0.0875 0.0875 0.1"/>
            <geom type="cylinder" fromto="0 0 0 0 0 0.15" size="0.1" rgba="0.6 0.65 0.75 1"/>
            <body name="mini2" pos="0 0 0.15">
              <joint name="q5" class="pitch"/>
              <!-- 20 kg, l = 0.15, r = 0.1: chosen -->
              <inertial pos="0 0 0.075" mass="20" diaginertia="0.0875 0.0875 0.1"/>
              <geom type="capsule" fromto="0 -0.09 0 0 0.09 0" size="0.09" rgba="0.6 0.65 0.75 1"/>
              <geom type="cylinder" fromto="0 0 0 0 0 0.15" size="0.08" rgba="0.6 0.65 0.75 1"/>
              <body name="mini3" pos="0 0 0.15">
                <joint name="q6" class="roll"/>
                <!-- 18 kg, l = 0.3, r = 0.09: chosen -->
                <inertial pos="0 0 0.15" mass="18" diaginertia="0.17145 0.17145 0.0729"/>
                <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.07" rgba="0.6 0.65 0.75 1"/>
                <body name="mini4" pos="0 0 0.3">
                  <joint name="q7" class="pitch" range="-2.618 2.618"/>  <!-- elbow +-150 deg: chosen -->
                  <!-- 16 kg, l = 0.1, r = 0.09: chosen -->
                  <inertial pos="0 0 0.05" mass="16" diaginertia="0.0457333 0.0457333 0.0648"/>
                  <geom type="capsule" fromto="0 -0.08 0 0 0.08 0" size="0.08" rgba="0.6 0.65 0.75 1"/>
                  <body name="mini5" pos="0 0 0.1">
                    <joint name="q8" class="roll"/>
                    <!-- 14 kg, l = 0.3, r = 0.08: chosen -->
                    <inertial pos="0 0 0.15" mass="14" diaginertia="0.1274 0.1274 0.0448"/>
                    <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.06" rgba="0.6 0.65 0.75 1"/>
                    <body name="mini6" pos="0 0 0.3">
                      <joint name="q9" class="pitch"/>
                      <!-- 12 kg, l = 0.1, r = 0.08: chosen -->
                      <inertial pos="0 0 0.05" mass="12" diaginertia="0.0292 0.0292 0.0384"/>
                      <geom type="capsule" fromto="0 -0.07 0 0 0.07 0" size="0.07" rgba="0.6 0.65 0.75 1"/>
                      <body name="mini7" pos="0 0 0.1">
                        <joint name="q10" class="roll"/>
                        <!-- 10 kg, l = 0.15, r = 0.07: chosen -->
                        <inertial pos="0 0 0.075" mass="10" diaginertia="0.031 0.031 0.0245"/>
                        <geom type="capsule" fromto="0 0 0 0 0 0.15" size="0.055" rgba="0.6 0.65 0.75 1"/>
                        <body name="mini8" pos="0 0 0.15">
                          <joint name="q11" class="pitch"/>
                          <!-- 6 kg, l = 0.1, r = 0.06: chosen -->
                          <inertial pos="0 0 0.05" mass="6" diaginertia="0.0104 0.0104 0.0108"/>
                          <geom type="capsule" fromto="0 -0.06 0 0 0.06 0" size="0.06" rgba="0.6 0.65 0.75 1"/>
                          <body name="mini9" pos="0 0 0.1">
                            <joint name="q12" class="roll"/>
                            <!-- 4 kg hand, l = 0.15, r = 0.05: chosen -->
                            <inertial pos="0 0 0.075" mass="4" diaginertia="0.01 0.01 0.005"/>
                            <geom type="cylinder" fromto="0 0 0 0 0 0.14" size="0.05" rgba="0.5 0.5 0.55 1"/>
                            <!-- mini tip 0.15 m beyond q12 on its axis: chosen -->
                            <site name="tool" pos="0 0 0.15" size="0.03" rgba="1 0.2 0.2 1"/>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>  <!-- mini joints only; q1..q3 are passive (elastic). Torque limits: none given -->
    <motor name="q4" joint="q4"/>
    <motor name="q5" joint="q5"/>
    <motor name="q6" joint="q6"/>
    <motor name="q7" joint="q7"/>
    <motor name="q8" joint="q8"/>
    <motor name="q9" joint="q9"/>
    <motor name="q10" joint="q10"/>
    <motor name="q11" joint="q11"/>
    <motor name="q12" joint="q12"/>
  </actuator>

  <custom>
    <!-- the macro part as composite-rigid-body flexible base: 3 rows; 9 active joints leave a 6-D RNS -->
    <text name="rnsqp:partition:macro" data="base=q1 q2 q3; active=*"/>
  </custom>

  <keyframe>
    <!-- home: macro at its spring rest (bend built into the geometry); mini arm bent, rolls off zero (chosen) -->
    <key name="home" qpos="0 0 0  0.3 0.8 -0.4 1.4 0.5 -0.9 0.3 0.7 0.2"/>
  </keyframe>
</mujoco>
