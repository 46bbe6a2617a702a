<!--
  space-ets7: S1 of the seed (Nenchev 2013, Sect. 3): an ETS-VII-class free-floating space robot,
  a 2552 kg satellite carrying a 6-DOF arm, zero gravity.

  Sources:
    D. Dimitrov, bmsd toolbox, models/model_ETS7.m ("the exact model of ETS VII"), github.com/drdv/bmsd;
    K. Yoshida, K. Abiko, AIAA GNC 2002 (inertias, as traced by S. Vyas's ETS-VII URDF, 2020);
    K. Yoshida, IJRR 22(5), 2003 (kinematics).
  The three 1 kg reaction wheels of model_ETS7.m (links 8-10) are left out: free-floating base.

  How the bmsd numbers map to this file (bmsd struct_def.m, calc_pos.m):
    bmsd link i+1 has its frame at joint i, z = joint axis, orientation R = R_parent * Rx(r1) Ry(r2) Rz(r3 + q)
    with rpy = SP.J(i).rpy; the base frame is at the base CoM. J(i).t = parent CoM -> joint i (parent frame),
    J(i).f = joint i -> CoM of link i+1 (link frame). Hence here: body pos = f_parent + t (parent frame),
    body quat = rpy2R(rpy) (written as a quaternion), inertial pos = f, fullinertia = SP.L(i+1).I about the CoM
    in the link frame (bmsd gives the full 3x3 matrices, so the off-diagonal terms are placed exactly as in
    model_ETS7.m: L2-L5 have them in xz, L6 in xy/xz/yz; fullinertia order is Ixx Iyy Izz Ixy Ixz Iyz).
  Joint ranges, geoms, colours: chosen (bmsd/Yoshida give none).
-->
<mujoco model="space-ets7">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>  <!-- zero gravity: free-floating in orbit -->

  <default>
    <geom contype="0" conaffinity="0" density="0"/>
    <joint type="hinge" axis="0 0 1" range="-2.967 2.967"/>  <!-- range +-170 deg: chosen -->
    <motor gear="1"/>
  </default>

  <worldbody>
    <light pos="0 0 8" dir="0 0 -1" directional="true"/>
    <body name="base" pos="0 0 0">
      <freejoint name="root"/>
      <!-- bmsd model_ETS7.m SP.L(1): m = 2552 kg, I about the CoM in the base frame (kg m^2) -->
      <inertial pos="0 0 0" mass="2552" fullinertia="6206 3541 7087 48.16 78.52 -29.22"/>
      <geom type="box" size="1.25 1.1 0.98" rgba="0.8 0.7 0.3 1"/>  <!-- looks only: chosen -->
      <geom type="box" pos="0 3.2 0" size="0.9 1.9 0.02" rgba="0.2 0.3 0.7 1"/>  <!-- solar paddle, looks only -->
      <geom type="box" pos="0 -3.2 0" size="0.9 1.9 0.02" rgba="0.2 0.3 0.7 1"/>
      <site name="base_com" pos="0 0 0" size="0.05"/>

      <!-- joint 1: SP.J(1).t = [-0.785 -0.295 1.0] from the base CoM; rpy = [0 0 0] -->
      <body name="link1" pos="-0.785 -0.295 1.0">
        <joint name="j1"/>
        <!-- SP.L(2): 35.01 kg; CoM SP.J(1).f = [0 0 0.175] -->
        <inertial pos="0 0 0.175" mass="35.01" fullinertia="1.218 0.5132 1.692 -0.07309 0.00071 0.1132"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.35" size="0.08" rgba="0.85 0.85 0.85 1"/>
        <geom type="capsule" fromto="0 0 0.35 0 0.275 0.35" size="0.07" rgba="0.85 0.85 0.85 1"/>

        <!-- joint 2: f1 + SP.J(2).t = [0 0 0.175] + [0 0.275 0.175]; rpy = [-pi/2 0 -pi/2] -->
        <body name="link2" pos="0 0.275 0.35" quat="0.5 -0.5 -0.5 -0.5">
          <joint name="j2"/>
          <!-- SP.L(3): 22.45 kg; CoM SP.J(2).f = [0.435 0 0]. model_ETS7.m gives diag(0.102, 3.378, 3.752), I_xz = -0.00214,
               which violates the triangle inequality (principal 0.102 + 3.378 < 3.752). Fix (chosen): largest principal
               moment lowered to the sum of the other two minus 0.001, same principal axes (Izz -7.3 %). -->
          <inertial pos="0.435 0 0" mass="22.45" fullinertia="0.102 3.378 3.479 0 -0.00197994 0"/>
          <geom type="capsule" fromto="0 0 0 0.87 0 0" size="0.07" rgba="0.85 0.85 0.85 1"/>

          <!-- joint 3: f2 + SP.J(3).t = [0.435 0 0] + [0.435 0 0]; rpy = [0 0 pi/2] -->
          <body name="link3" pos="0.87 0 0" quat="0.7071067811865476 0 0 0.7071067811865476">
            <joint name="j3"/>
            <!-- SP.L(4): 21.89 kg; CoM SP.J(3).f = [0.315 0 0.275]. model_ETS7.m gives diag(0.4327, 2.266, 2.528),
                 I_xz = -0.6328: principal moments 0.2564, 2.266, 2.7043 violate the triangle inequality. Fix (chosen):
                 largest principal moment lowered to 2.5214 (sum of the others - 0.001), same principal axes. -->
            <inertial pos="0.315 0 0.275" mass="21.89" fullinertia="0.419531 2.266 2.35831 0 -0.585528 0"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.275" size="0.06" rgba="0.85 0.85 0.85 1"/>
            <geom type="capsule" fromto="0 0 0.275 0.63 0 0.275" size="0.06" rgba="0.85 0.85 0.85 1"/>

            <!-- joint 4: f3 + SP.J(4).t = [0.315 0 0.275] + [0.315 0 0]; rpy = [0 0 -pi/2] -->
            <body name="link4" pos="0.63 0 0.275" quat="0.7071067811865476 0 0 -0.7071067811865476">
              <joint name="j4"/>
              <!-- SP.L(5): 16.54 kg; CoM SP.J(4).f = [0 0 -0.1335]; I_xz = 0.01675 -->
              <inertial pos="0 0 -0.1335" mass="16.54" fullinertia="0.3878 0.3963 0.07271 0 0.01675 0"/>
              <geom type="capsule" fromto="0 0 0 0 0 -0.267" size="0.055" rgba="0.85 0.85 0.85 1"/>

              <!-- joint 5: f4 + SP.J(5).t = [0 0 -0.1335] + [0 0 -0.1335]; rpy = [pi/2 pi/2 0] -->
              <body name="link5" pos="0 0 -0.267" quat="0.5 0.5 0.5 0.5">
                <joint name="j5"/>
                <!-- SP.L(6): 26 kg; CoM SP.J(5).f = [0 0 0.1385]. model_ETS7.m gives diag(0.5727, 0.5987, 0.1290),
                     I_xz = -0.2313: principal moments 0.0304, 0.5987, 0.6714 violate the triangle inequality. Fix (chosen):
                     largest principal moment lowered to 0.6281 (sum of the others - 0.001), same principal axes. -->
                <inertial pos="0 0 0.1385" mass="26" fullinertia="0.536072 0.5987 0.122338 0 -0.215679 0"/>
                <geom type="capsule" fromto="0 0 0 0 0 0.277" size="0.055" rgba="0.85 0.85 0.85 1"/>

                <!-- joint 6: f5 + SP.J(6).t = [0 0 0.1385] + [0 0 0.1385]; rpy = [pi pi/2 0] -->
                <body name="link6" pos="0 0 0.277" quat="0 0.7071067811865476 0 0.7071067811865476">
                  <joint name="j6"/>
                  <!-- SP.L(7): 18.49 kg (hand); CoM SP.J(6).f = [0 0 0.266]; full tensor of model_ETS7.m -->
                  <inertial pos="0 0 0.266" mass="18.49" fullinertia="0.165 0.241 0.2590 0.000781 -0.0145 -0.000137"/>
                  <geom type="cylinder" fromto="0 0 0 0 0 0.24" size="0.06" rgba="0.6 0.6 0.65 1"/>
                  <!-- tool point 0.266 m beyond joint 6 along its axis (reference/parameters.md). Note: bmsd's own
                       end-effector (SP.bN = 7, SP.bP = [0 0.266 0] from the link CoM) would sit at [0 0.266 0.266]. -->
                  <site name="tool" pos="0 0 0.266" size="0.03" rgba="1 0.2 0.2 1"/>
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
  </actuator>

  <custom>
    <!-- default: orientation-only RNS (3 rows, rank n-3 = 3); base linear rows solved out (momentum) -->
    <text name="rnsqp:partition:attitude" data="base=root[3:6]; eliminate=root[0:3]; active=*"/>
    <!-- full spatial base (6 rows): for a 6-DOF arm the RNS is generically empty (n-6 = 0) -->
    <text name="rnsqp:partition:base" data="base=root; active=*"/>
  </custom>

  <keyframe>
    <!-- home: chosen; a bent, non-singular configuration, arm above the satellite (q = 0 is the bmsd zero, an L-shaped arm) -->
    <key name="home" qpos="0 0 0 1 0 0 0  0.4 0.8 0.2 -0.7 0.5 -1.2"/>
  </keyframe>
</mujoco>
