<!-- S6 (frontal, lift-leg strategy): HOAP-2 class humanoid, five links (right foot, right leg, upper body
     with pelvis, left leg, left foot), four joints (r_ankle_roll, r_hip_roll, l_hip_roll, l_ankle_roll), for a persisting
     push at the left shoulder towards -y: the CoM shifts over the right foot and the left leg lifts
     (Nenchev 2013, Sect. 6.1, Fig. 12 d-g; Yoshida et al. 2011).
     The paper's two frontal models are both this robot: on two soles the four roll joints close a parallelogram
     through the floor (hips 0.078 m apart as the ankles), whose one free coordinate is the legs' parallel sway,
     the paper's ankle-strategy model ("three-link two-joint", the legs "considered as a single-link motion",
     Fig. 12 a-c); with the left sole lifted and l_ankle_roll held by the posture it is the paper's lift-leg model
     ("four-link three-joint", Fig. 12 d-g). No knees: a knee is a pitch joint, out of this frontal plane.
     The right foot is the unfixed base: planar unactuated joints foot_y, foot_z (slides) and foot_roll (hinge
     about x at the right sole centre), on the rigid body "foot".
     Bodies named *_carrierN carry one joint each with negligible inertia (1e-6 kg, 1e-9 kg m2),
     per robots/CONVENTIONS.md (one joint per body, pinocchio#2053); layout of scripts/split_joints.py. Both soles collide with the floor; at home both feet stand
     on it (a closed loop through the floor).
     Masses, COMs, inertias and lengths: Webots Hoap2.proto (cyberbotics/webots,
     projects/robots/fujitsu/hoap2/protos/Hoap2.proto, modelled by P. Cominoli; not datasheet values;
     summarised in reference/parameters.md), lumped by the parallel-axis theorem (script-computed, chosen
     lumping). Each foot includes its 0.02 kg TouchSensor sole plate (Hoap2.proto), which brings the total to
     7.16 kg (parameters.md: about 7.16 kg). Arms hang down (shoulder pitch +pi/2 in Hoap2.proto's frame,
     other arm joints 0, chosen) and are lumped into the upper body. Leg geometry: hips 0.055 m below the
     waist joint at y = +-0.039 m, thigh 0.100 m, shank 0.100 m; the ankle axis is 0.0405 m above the sole
     (TouchSensor plate bottom) and 0.01 m behind the sole centre (FOOT_BO offset) (Hoap2.proto).
     World frame: robot midline at y = 0, right foot at y = -0.039 m. -->
<mujoco model="balance-frontal-liftleg">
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
    <!-- right foot: 0.156753 kg; origin = right sole bottom centre -->
    <body name="foot_carrier0" pos="0 -0.039 0">
      <joint name="foot_y" type="slide" axis="0 1 0" />
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9" />
      <body name="foot_carrier1">
        <joint name="foot_z" type="slide" axis="0 0 1" />
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9" />
        <body name="foot">
          <joint name="foot_roll" type="hinge" axis="1 0 0" />
          <inertial pos="-0.00523405 6.84895e-05 0.0145899" mass="0.156753" fullinertia="8.71525e-05 0.000156101 0.000177949 1.01022e-08 -6.95424e-06 -1.1132e-08" />
          <!-- right sole 0.095 x 0.065 m (Hoap2.proto FOOT_BO), thickness 0.02 m (chosen) -->
          <geom name="sole" type="box" size="0.0475 0.0325 0.01" pos="0 0 0.01" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001" solref="0.005 1" rgba="0.2 0.2 0.2 1" />
          <site name="sole_center" pos="0 0 0" size="0.005" />
          <!-- right leg: 1.10761 kg; right ankle roll axis -->
          <body name="r_leg" pos="-0.01 0 0.0405">
            <joint name="r_ankle_roll" type="hinge" axis="1 0 0" actuatorfrcrange="-9 9" />
            <inertial pos="0.00428512 0.000809655 0.1322" mass="1.107614" fullinertia="0.00844364 0.00846442 0.000254671 -6.43823e-06 0.000453769 8.56683e-05" />
            <geom type="box" size="0.03 0.03 0.1" pos="0.008 0 0.1" />
            <!-- upper body with pelvis (trunk, waist, head, both arms hanging): 4.63119 kg; right hip roll axis -->
            <body name="upper_body" pos="0 0 0.2">
              <joint name="r_hip_roll" type="hinge" axis="1 0 0" actuatorfrcrange="-9 9" />
              <inertial pos="0.00248423 0.0391265 0.103325" mass="4.631194" fullinertia="0.0357213 0.0231636 0.0268773 -1.13155e-05 0.000337656 -3.21482e-06" />
              <geom type="box" size="0.05 0.067 0.0675" pos="0.013 0.039 0.111" />
              <geom type="box" size="0.0315 0.067 0.0665" pos="-0.065 0.039 0.145" />
              <geom type="sphere" size="0.038" pos="0.008 0.039 0.219" />
              <geom type="capsule" fromto="0 0.1385 0.145 0 0.1385 -0.056" size="0.018" />
              <geom type="capsule" fromto="0 -0.0605 0.145 0 -0.0605 -0.056" size="0.018" />
              <!-- push point: outer side of the left shoulder (Hoap2.proto shoulder y = 0.0995 m + 0.021 m) -->
              <site name="shoulder" pos="0 0.1595 0.145" size="0.006" />
              <!-- left leg: 1.107576 kg; left hip roll axis 0.078 m from the right one (Hoap2.proto). Mass, COM and
                   inertia: the earlier left leg with its foot (1.264329 kg, the same lumping as the right side) minus
                   the left foot below (parallel-axis theorem, script-computed); it matches the right leg mirrored
                   (1.107614 kg, COM 0.1322 m above the ankle) to 4e-5 kg and 0.2 mm -->
              <body name="l_leg" pos="0 0.078 0">
                <joint name="l_hip_roll" type="hinge" axis="1 0 0" actuatorfrcrange="-9 9" />
                <inertial pos="0.00428968 0.00098136 -0.06780425" mass="1.107576" fullinertia="0.00844288 0.00846405 0.000254342 -4.28154e-06 0.000453441 6.43989e-05" />
                <geom type="box" size="0.03 0.03 0.1" pos="0.008 0 -0.1" />
                <!-- left foot: 0.156753 kg (Hoap2.proto foot 0.136753 kg + its 0.02 kg TouchSensor sole plate), the
                     right foot mirrored in y; left ankle roll axis 0.2 m below the hip (thigh + shank, Hoap2.proto),
                     0.0405 m above the sole and 0.01 m behind its centre as on the right (Hoap2.proto). HOAP-2 has this
                     joint (six joints a leg, the ankle roll last before the foot: parameters.md's six leg bodies); the
                     paper's ankle phase on both feet (Fig. 12 a-c: "parallel motion of the legs") needs it: without it
                     the chain is locked through the floor on two soles -->
                <body name="l_foot" pos="0 0 -0.2">
                  <joint name="l_ankle_roll" type="hinge" axis="1 0 0" actuatorfrcrange="-9 9" />
                  <inertial pos="0.00476595 -6.84895e-05 -0.0259101" mass="0.156753" fullinertia="8.71525e-05 0.000156101 0.000177949 -1.01022e-08 -6.95424e-06 1.1132e-08" />
                  <!-- left sole 0.095 x 0.065 m (Hoap2.proto FOOT_BO), thickness 0.02 m (chosen, as the right) -->
                  <geom name="l_sole" type="box" size="0.0475 0.0325 0.01" pos="0.01 0 -0.0305" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001" solref="0.005 1" rgba="0.2 0.2 0.2 1" />
                  <site name="l_sole_center" pos="0.01 0 -0.0405" size="0.005" />
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <!-- torque limits +-9 N m: Hoap2.proto RotationalMotor maxTorque (parameters.md);
       one motor per joint here -->
  <actuator>
    <motor name="r_ankle_roll" joint="r_ankle_roll" gear="1" forcerange="-9 9" />
    <motor name="r_hip_roll" joint="r_hip_roll" gear="1" forcerange="-9 9" />
    <motor name="l_hip_roll" joint="l_hip_roll" gear="1" forcerange="-9 9" />
    <motor name="l_ankle_roll" joint="l_ankle_roll" gear="1" forcerange="-9 9" />
  </actuator>
  <custom>
    <text name="rnsqp:partition:foot-moment" data="base=foot_roll; active=*" />
    <text name="rnsqp:partition:foot" data="base=foot_y foot_z foot_roll; active=*" />
  </custom>
  <keyframe>
    <!-- standing upright on both feet (foot_y foot_z foot_roll r_ankle_roll r_hip_roll l_hip_roll l_ankle_roll) -->
    <key name="home" qpos="0 0 0 0 0 0 0" />
  </keyframe>
</mujoco>
