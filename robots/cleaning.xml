<!-- S7: HOAP-2 class humanoid cleaning a vertical wall (Nenchev 2013, Sect. 6.2, Figs. 13-14; Sato et al. 2011).
     Spatial model with seven joint DOFs: the ankle pitch and four right-arm joints are actuated
     (theta_1..theta_5: ankle, s1 s2 s3, e1), the wrist is a passive U-joint (theta_6, theta_7: w1 w2, on the rigid hand body
     "hand_link"; not "hand" because Pinocchio makes both bodies and sites frames and the site "hand" must keep
     a unique frame name).
     Bodies named *_carrierN carry one joint each with negligible inertia (1e-6 kg, 1e-9 kg m2),
     per robots/CONVENTIONS.md (one joint per body, pinocchio#2053); layout of scripts/split_joints.py. The chain runs foot -> ankle -> lumped legs + waist + trunk + head + left arm -> right arm.
     The foot (both feet, one body) is free (freejoint) and stands on the floor through two sole boxes; the hand
     ball touches a vertical wall (normal -x, facing the robot). Collisions: soles/floor on bit 1, hand
     ball/wall on bit 2; nothing else collides.
     Right-arm chain and link data: Hoap2.proto rarm_joint_1..4 (axes y, z, x, y in the arm-forward zero pose;
     upper arm 0.101 m, forearm 0.100 m), its hand link (0.0472 kg, COM at the wrist) carries the passive
     U-joint (chosen axes z then y, both normal to the hand axis x; chosen damping 0.001).
     Masses, COMs, inertias and lengths: Webots Hoap2.proto (cyberbotics/webots,
     projects/robots/fujitsu/hoap2/protos/Hoap2.proto, modelled by P. Cominoli; not datasheet values;
     summarised in reference/parameters.md), lumped by the parallel-axis theorem (script-computed, chosen
     lumping). Each foot includes its 0.02 kg TouchSensor sole plate (Hoap2.proto), which brings the total to
     7.16 kg (parameters.md: about 7.16 kg). The left arm hangs down (shoulder pitch +pi/2 in Hoap2.proto's frame,
     other arm joints 0, chosen) and is lumped into the body. Leg geometry: hips 0.055 m below the
     waist joint at y = +-0.039 m, thigh 0.100 m, shank 0.100 m; the ankle axis is 0.0405 m above the sole
     (TouchSensor plate bottom) and 0.01 m behind the sole centre (FOOT_BO offset) (Hoap2.proto). -->
<mujoco model="cleaning">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81" />
  <default>
    <joint damping="0" />
    <geom contype="0" conaffinity="0" rgba="0.8 0.8 0.85 1" />
  </default>
  <worldbody>
    <light pos="0.5 -1 1.5" dir="-0.3 0.6 -1" />
    <!-- floor: friction 1 (chosen), condim 3, stiff contact solref 0.005 1 (chosen) -->
    <geom name="floor" type="plane" size="1 1 0.05" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001" solref="0.005 1" rgba="0.5 0.55 0.6 1" />
    <!-- wall: vertical box, face at x = 0.215545 m touching the hand ball at home (position chosen);
         friction 0.3 (chosen), contact bit 2 (hand ball only) -->
    <geom name="wall" type="box" size="0.01 0.25 0.25" pos="0.225545 -0.0815626 0.25" contype="2" conaffinity="2" condim="3" friction="0.3 0.005 0.0001" solref="0.005 1" rgba="0.6 0.5 0.4 0.5" />
    <!-- feet (both, one free body): 0.313506 kg; origin = midpoint of the two sole bottom centres -->
    <body name="foot" pos="0 0 0">
      <freejoint name="foot_free" />
      <inertial pos="-0.00523405 0 0.0145899" mass="0.313506" fullinertia="0.000649474 0.000312203 0.000831068 0 -1.39085e-05 0" />
      <!-- soles 0.095 x 0.065 m at y = +-0.039 m (Hoap2.proto FOOT_BO and hip spacing), thickness 0.02 m (chosen) -->
      <geom name="l_sole" type="box" size="0.0475 0.0325 0.01" pos="0 0.039 0.01" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001" solref="0.005 1" rgba="0.2 0.2 0.2 1" />
      <geom name="r_sole" type="box" size="0.0475 0.0325 0.01" pos="0 -0.039 0.01" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001" solref="0.005 1" rgba="0.2 0.2 0.2 1" />
      <site name="sole_center" pos="0 0 0" size="0.005" />
      <!-- lumped body (both legs, waist, trunk, head, hanging left arm): 6.01052 kg; ankle pitch axis at the ankle
           midpoint, 0.0405 m above the soles, 0.01 m behind their centres; both ankles act as one joint -->
      <body name="body" pos="-0.01 0 0.0405">
        <joint name="ankle" type="hinge" axis="0 1 0" actuatorfrcrange="-9 9" />
        <inertial pos="0.00371553 0.0140149 0.242995" mass="6.010517" fullinertia="0.0856959 0.0787751 0.0212254 0.000405684 0.00159041 -0.00307809" />
        <geom type="box" size="0.03 0.03 0.1" pos="0.008 0.039 0.1" />
        <geom type="box" size="0.03 0.03 0.1" pos="0.008 -0.039 0.1" />
        <geom type="box" size="0.05 0.067 0.0675" pos="0.013 0 0.311" />
        <geom type="box" size="0.0315 0.067 0.0665" pos="-0.065 0 0.345" />
        <geom type="sphere" size="0.038" pos="0.008 0 0.419" />
        <geom type="capsule" fromto="0 0.0995 0.345 0 0.0995 0.144" size="0.018" />
        <!-- right shoulder at (-0.034, -0.0995, 0.09) m from the trunk origin (Hoap2.proto) -->
        <body name="r_shoulder1" pos="0 -0.0995 0.345">
          <!-- rarm_joint_1 link: 0.199031 kg at the joint (Hoap2.proto); inertia of a 0.01 m sphere (chosen) -->
          <joint name="s1" type="hinge" axis="0 1 0" actuatorfrcrange="-9 9" />
          <inertial pos="0 0 0" mass="0.199031" diaginertia="7.96124e-06 7.96124e-06 7.96124e-06" />
          <geom type="sphere" size="0.015" />
          <body name="r_shoulder2" pos="0 0 0">
            <!-- rarm_joint_2 link (Hoap2.proto RARM_JOINT2_PHYSICS) -->
            <joint name="s2" type="hinge" axis="0 0 1" actuatorfrcrange="-9 9" />
            <inertial pos="0.00991179 -1.0018e-05 -0.00228428" mass="0.201439" fullinertia="0.000258 0.000278 8.6e-05 0 -2e-05 0" />
            <body name="r_upper_arm" pos="0 0 0">
              <!-- rarm_joint_3 link, upper arm 0.101 m (Hoap2.proto RARM_JOINT3_PHYSICS) -->
              <joint name="s3" type="hinge" axis="1 0 0" actuatorfrcrange="-9 9" />
              <inertial pos="0.0686287 0.00296507 7.84781e-05" mass="0.220645" fullinertia="5.7e-05 0.000107 0.000118 -2e-06 0 0" />
              <geom type="capsule" fromto="0 0 0 0.101 0 0" size="0.018" />
              <body name="r_forearm" pos="0.101 0 0">
                <!-- rarm_joint_4 (elbow) link, forearm 0.1 m (Hoap2.proto RARM_JOINT4_PHYSICS) -->
                <joint name="e1" type="hinge" axis="0 1 0" actuatorfrcrange="-9 9" />
                <inertial pos="0.0462381 0.00506243 -0.00529577" mass="0.167552" fullinertia="4.3e-05 0.000105 0.000119 -4e-06 9e-06 3e-06" />
                <geom type="capsule" fromto="0 0 0 0.1 0 0" size="0.016" />
                <!-- hand: Hoap2.proto FINGER_PHYSICS (0.0472 kg, COM at the wrist) behind a passive U-joint -->
                <body name="hand_link_carrier0" pos="0.1 0 0">
                  <joint name="w1" type="hinge" axis="0 0 1" damping="0.001" />
                  <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9" />
                  <body name="hand_link">
                    <joint name="w2" type="hinge" axis="0 1 0" damping="0.001" />
                    <inertial pos="0 0 0" mass="0.0472" fullinertia="6e-06 2.7e-05 3.1e-05 -7e-06 0 0" />
                    <geom type="capsule" fromto="0 0 0 0.036 0 0" size="0.008" />
                    <!-- contact ball, radius 0.046 m (chosen), centred on the U-joint centre (site ball_center) so that
                       its surface reaches the tip of Hoap2.proto's FINGER_BO (0.046 m) and the wall's force passes
                       through the passive joint (a small sphere at the tip tips the wrist over:
                       docs/systems/S7-cleaning.md); collides with the wall only. Site "hand": the finger tip's
                       centre 0.036 m beyond the wrist (the pad hand's path point, sims/cleaning.py) -->
                    <geom name="hand_ball" type="sphere" size="0.046" pos="0 0 0" contype="2" conaffinity="2" condim="3" friction="0.3 0.005 0.0001" solref="0.005 1" rgba="0.9 0.2 0.2 0.6" />
                    <site name="ball_center" pos="0 0 0" size="0.004" />
                    <site name="hand" pos="0.036 0 0" size="0.004" />
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <!-- torque limits +-9 N m: Hoap2.proto RotationalMotor maxTorque (parameters.md); the lumped ankle
       (two motors in parallel) keeps +-9 N m too (conservative) -->
  <actuator>
    <motor name="ankle" joint="ankle" gear="1" forcerange="-9 9" />
    <motor name="s1" joint="s1" gear="1" forcerange="-9 9" />
    <motor name="s2" joint="s2" gear="1" forcerange="-9 9" />
    <motor name="s3" joint="s3" gear="1" forcerange="-9 9" />
    <motor name="e1" joint="e1" gear="1" forcerange="-9 9" />
  </actuator>
  <custom>
    <!-- Sect. 6.2: end-link A = the hand (body hand_link), end-link B = foot; theta_1..5 active, U-joint passive -->
    <text name="rnsqp:partition:endlink" data="link=hand_link; active=ankle s1 s2 s3 e1; passive=w1 w2" />
    <text name="rnsqp:partition:foot" data="base=foot_free; active=*; passive=w1 w2" />
  </custom>
  <keyframe>
    <!-- standing, right arm forward (chosen), U-joint angles so that the hand points along +x, normal to the wall,
         with the hand ball touching it. qpos: foot_free (x y z qw qx qy qz) ankle s1 s2 s3 e1 w1 w2 -->
    <key name="home" qpos="0 0 0 1 0 0 0 0 0.35 0.25 0.3 -0.9 -0.136887 0.485487" />
  </keyframe>
</mujoco>
