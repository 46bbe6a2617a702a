<!-- S6 (sagittal): HOAP-2 class humanoid, three links (foot, leg, upper body), two joints (ankle, hip),
     for the hip strategy under a push on the back (Nenchev 2013, Sect. 6.1, Eqs. 40-41, Fig. 11).
     The foot is the unfixed base: planar unactuated joints foot_x, foot_z (slides) and foot_pitch (hinge about
     y at the sole centre), on the rigid body "foot"; the sole box is the only geom that touches the floor.
     Bodies named *_carrierN carry one joint each with negligible inertia (1e-6 kg, 1e-9 kg m2),
     per robots/CONVENTIONS.md (one joint per body, pinocchio#2053); layout of scripts/split_joints.py.
     Foot = both feet, leg = both legs (hip yaw, hip pitch, thigh, shank and ankle links), upper body = trunk +
     waist + arms + head.
     Masses, COMs, inertias and lengths: Webots Hoap2.proto (cyberbotics/webots,
     projects/robots/fujitsu/hoap2/protos/Hoap2.proto, modelled by P. Cominoli; not datasheet values;
     summarised in reference/parameters.md), lumped by the parallel-axis theorem (script-computed, chosen
     lumping). Each foot includes its 0.02 kg TouchSensor sole plate (Hoap2.proto), which brings the total to
     7.16 kg (parameters.md: about 7.16 kg). Arms hang down (shoulder pitch +pi/2 in Hoap2.proto's frame,
     other arm joints 0, chosen) and are lumped into the upper body. Leg geometry: hips 0.055 m below the
     waist joint at y = +-0.039 m, thigh 0.100 m, shank 0.100 m; the ankle axis is 0.0405 m above the sole
     (TouchSensor plate bottom) and 0.01 m behind the sole centre (FOOT_BO offset) (Hoap2.proto). -->
<mujoco model="balance-sagittal">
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
    <!-- foot (both feet): 0.313506 kg; origin = sole bottom centre, on the floor at home -->
    <body name="foot_carrier0" pos="0 0 0">
      <joint name="foot_x" type="slide" axis="1 0 0" />
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9" />
      <body name="foot_carrier1">
        <joint name="foot_z" type="slide" axis="0 0 1" />
        <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9" />
        <body name="foot">
          <joint name="foot_pitch" type="hinge" axis="0 1 0" />
          <inertial pos="-0.00523405 0 0.0145899" mass="0.313506" fullinertia="0.000649474 0.000312203 0.000831068 0 -1.39085e-05 0" />
          <!-- sole 0.095 x 0.065 m (Hoap2.proto FOOT_BO, parameters.md), thickness 0.02 m (chosen) -->
          <geom name="sole" type="box" size="0.0475 0.0325 0.01" pos="0 0 0.01" contype="1" conaffinity="1" condim="3" friction="1 0.005 0.0001" solref="0.005 1" rgba="0.2 0.2 0.2 1" />
          <site name="sole_center" pos="0 0 0" size="0.005" />
          <!-- leg (both legs lumped): 2.21519 kg; ankle pitch axis 0.0405 m above the sole, 0.01 m behind its centre -->
          <body name="leg" pos="-0.01 0 0.0405">
            <joint name="ankle" type="hinge" axis="0 1 0" actuatorfrcrange="-9 9" />
            <inertial pos="0.0042874 0.000894836 0.132198" mass="2.21519" fullinertia="0.0202707 0.0169284 0.00389317 -1.09172e-05 0.00090721 0.000150238" />
            <geom type="box" size="0.03 0.07 0.1" pos="0.008 0 0.1" />
            <!-- upper body (trunk, waist, head, both arms hanging): 4.63119 kg; hip pitch axis at the hip midpoint,
             0.2 m above the ankle -->
            <body name="upper_body" pos="0 0 0.2">
              <joint name="hip" type="hinge" axis="0 1 0" actuatorfrcrange="-9 9" />
              <inertial pos="0.00248423 0.000126522 0.103325" mass="4.631194" fullinertia="0.0357213 0.0231636 0.0268773 -1.13155e-05 0.000337656 -3.21482e-06" />
              <geom type="box" size="0.05 0.067 0.0675" pos="0.013 0 0.111" />
              <geom type="box" size="0.0315 0.067 0.0665" pos="-0.065 0 0.145" />
              <geom type="sphere" size="0.038" pos="0.008 0 0.219" />
              <geom type="capsule" fromto="0 0.0995 0.145 0 0.0995 -0.056" size="0.018" />
              <geom type="capsule" fromto="0 -0.0995 0.145 0 -0.0995 -0.056" size="0.018" />
              <!-- push point on the back: rear face of Hoap2.proto's BODY_BO battery box at shoulder height -->
              <site name="back" pos="-0.0965 0 0.145" size="0.006" />
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <!-- torque limits +-9 N m: Hoap2.proto RotationalMotor maxTorque (parameters.md); kept per lumped joint
       although a lumped joint stands for two motors in parallel (conservative) -->
  <actuator>
    <motor name="ankle" joint="ankle" gear="1" forcerange="-9 9" />
    <motor name="hip" joint="hip" gear="1" forcerange="-9 9" />
  </actuator>
  <custom>
    <!-- Sect. 6.1: only the foot moment is kept in the CRB dynamics (M_fm is 1 x 2) -->
    <text name="rnsqp:partition:foot-moment" data="base=foot_pitch; active=ankle hip" />
    <text name="rnsqp:partition:foot" data="base=foot_x foot_z foot_pitch; active=ankle hip" />
  </custom>
  <keyframe>
    <!-- standing upright, sole on the floor (foot_x foot_z foot_pitch ankle hip) -->
    <key name="home" qpos="0 0 0 0 0" />
  </keyframe>
</mujoco>
