<!-- S4: humanoid upper body on a flexible base, Rollin' Justin class (Nenchev 2013, Sect. 4.3, Fig. 7;
     Wimbock et al. 2009; Borst et al. ICRA 2009).
     Structure (Fig. 7): flexible base = one rigid body "platform" with two elastic DOFs (pitch, roll) on the
     fixed world; 3-DOF torso; two 7-DOF arms. All torso and arm joints are actuated.
     Bodies named *_carrierN carry one joint each with negligible inertia (1e-6 kg, 1e-9 kg m2),
     per robots/CONVENTIONS.md (one joint per body, pinocchio#2053); layout of scripts/split_joints.py.
     Masses: ~200 kg in all, 150 kg platform, ~45 kg upper body (reference/parameters.md, Rollin' Justin).
     Arm link masses and torso geometry: SpaceDyn JustinS.def (parameters.md); its base and torso masses are
     placeholders, so the torso masses here are chosen to make the upper body 45 kg.
     The suspension is not public: stiffness chosen for 3.0 Hz (pitch) and 3.5 Hz (roll) base natural
     frequencies with the upper body locked in the home posture, damping ratio 0.05 (chosen); the
     elastic pivot is at the floor (z = 0) under the platform (chosen).
     springref is chosen so that the home key is the static equilibrium (zero deflection) under
     gravity: springref = gravity torque at home / stiffness.
     No geom collides (contype = conaffinity = 0 everywhere). -->
<mujoco model="upper-body">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81" />
  <default>
    <joint damping="0" />
    <geom contype="0" conaffinity="0" rgba="0.75 0.75 0.8 1" />
  </default>
  <worldbody>
    <light pos="1 -2 3" dir="-0.3 0.6 -1" />
    <geom name="floor" type="plane" size="2 2 0.05" rgba="0.4 0.45 0.5 1" />
    <!-- flexible base (Fig. 7): mass 150 kg (parameters.md); COM 0.25 m above the pivot and box
         0.8 x 0.8 x 0.5 m inertia (chosen) -->
    <body name="platform_carrier0" pos="0 0 0">
      <joint name="base_pitch" type="hinge" axis="0 1 0" stiffness="21528.25" damping="118.314" springref="-0.00282294" />
      <inertial pos="0 0 0" mass="1e-6" diaginertia="1e-9 1e-9 1e-9" />
      <body name="platform">
        <joint name="base_roll" type="hinge" axis="1 0 0" stiffness="28913.3" damping="134.994" springref="0" />
        <!-- elastic pitch (about y) and roll (about x): stiffness [N m/rad], damping [N m s/rad] chosen for
           3.0 Hz / 3.5 Hz and damping ratio 0.05; springref [rad] = static sag compensation (chosen) -->
        <inertial pos="0 0 0.25" mass="150" diaginertia="11.125 11.125 16" />
        <geom type="box" size="0.4 0.4 0.25" pos="0 0 0.25" rgba="0.35 0.35 0.4 1" />
        <geom type="cylinder" size="0.08 0.0535" pos="0 0 0.5535" rgba="0.35 0.35 0.4 1" />
        <!-- torso (3 DOF): t1 about z and t2 about y at the torso joint 0.607 m above the base (JustinS.def) -->
        <body name="torso1" pos="0 0 0.607">
          <!-- torso link 1 (yaw hub): mass 8.0 kg (chosen), cylinder L=0.1 r=0.12 m (chosen) -->
          <joint name="t1" type="hinge" axis="0 0 1" />
          <inertial pos="0 0 0.05" mass="8" diaginertia="0.0354667 0.0354667 0.0576" />
          <geom type="cylinder" size="0.12 0.05" pos="0 0 0.05" />
          <body name="torso2" pos="0 0 0">
            <!-- torso link 2: 0.3 m (JustinS.def), mass 8.5 kg (chosen), cylinder r=0.1 m (chosen) -->
            <joint name="t2" type="hinge" axis="0 1 0" />
            <inertial pos="0 0 0.15" mass="8.5" diaginertia="0.085 0.085 0.0425" />
            <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.09" />
            <body name="torso3" pos="0 0 0.3">
              <!-- torso link 3 (chest and head): 0.3 m to the shoulders (JustinS.def), mass 10.0 kg (chosen),
                 box 0.25 x 0.45 x 0.36 m inertia (chosen); shoulders at y = +-0.22 m (chosen) -->
              <joint name="t3" type="hinge" axis="0 1 0" />
              <inertial pos="0 0 0.18" mass="10" diaginertia="0.27675 0.160083 0.220833" />
              <geom type="box" size="0.12 0.2 0.15" pos="0 0 0.15" />
              <geom type="sphere" size="0.11" pos="0 0 0.45" />
              <!-- right arm (7 DOF): link masses SpaceDyn JustinS.def (parameters.md); lengths 0.4 m upper arm, 0.4 m forearm (chosen); link COMs and cylinder inertias chosen -->
              <body name="r1_link" pos="0 -0.22 0.3">
                <!-- shoulder 1 (flexion, about y); mass 1.06488 kg JustinS.def; inertia: solid cylinder L=0.1 r=0.06 m (chosen) -->
                <joint name="r1" type="hinge" axis="0 1 0" />
                <inertial pos="0 0 -0.03" mass="1.06488" diaginertia="0.00184579 0.00184579 0.00191678" />
                <geom type="sphere" size="0.06" />
                <body name="r2_link" pos="0 0 0">
                  <!-- shoulder 2 (abduction, about x); mass 1.78201 kg JustinS.def; inertia: solid cylinder L=0.16 r=0.06 m (chosen) -->
                  <joint name="r2" type="hinge" axis="1 0 0" />
                  <inertial pos="0 0 -0.08" mass="1.78201" diaginertia="0.00540543 0.00540543 0.00320762" />
                  <body name="r3_link" pos="0 0 0">
                    <!-- upper arm (rotation about its axis z); mass 1.78201 kg JustinS.def; inertia: solid cylinder L=0.24 r=0.05 m (chosen) -->
                    <joint name="r3" type="hinge" axis="0 0 1" />
                    <inertial pos="0 0 -0.25" mass="1.78201" diaginertia="0.0096674 0.0096674 0.00222751" />
                    <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.045" />
                    <body name="r4_link" pos="0 0 -0.4">
                      <!-- elbow (about y); mass 1.76068 kg JustinS.def; inertia: solid cylinder L=0.16 r=0.05 m (chosen) -->
                      <joint name="r4" type="hinge" axis="0 1 0" />
                      <inertial pos="0 0 -0.08" mass="1.76068" diaginertia="0.00485654 0.00485654 0.00220085" />
                      <body name="r5_link" pos="0 0 0">
                        <!-- forearm (rotation about its axis z); mass 1.05615 kg JustinS.def; inertia: solid cylinder L=0.2 r=0.045 m (chosen) -->
                        <joint name="r5" type="hinge" axis="0 0 1" />
                        <inertial pos="0 0 -0.26" mass="1.05615" diaginertia="0.00405518 0.00405518 0.00106935" />
                        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" />
                        <body name="r6_link" pos="0 0 -0.4">
                          <!-- wrist 1 (about y); mass 1.59936 kg JustinS.def; inertia: solid cylinder L=0.08 r=0.05 m (chosen) -->
                          <joint name="r6" type="hinge" axis="0 1 0" />
                          <inertial pos="0 0 -0.03" mass="1.59936" diaginertia="0.00185259 0.00185259 0.0019992" />
                          <body name="r7_link" pos="0 0 0">
                            <!-- wrist 2 / flange (about x); mass 0.221118 kg JustinS.def; inertia: solid cylinder L=0.06 r=0.04 m (chosen) -->
                            <joint name="r7" type="hinge" axis="1 0 0" />
                            <inertial pos="0 0 -0.05" mass="0.221118" diaginertia="0.000154783 0.000154783 0.000176894" />
                            <geom type="cylinder" fromto="0 0 0 0 0 -0.1" size="0.035" />
                            <!-- tool centre point 0.1 m beyond the wrist (chosen) -->
                            <site name="right_hand" pos="0 0 -0.1" size="0.01" />
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
              <!-- left arm (7 DOF): link masses SpaceDyn JustinS.def (parameters.md); lengths 0.4 m upper arm, 0.4 m forearm (chosen); link COMs and cylinder inertias chosen -->
              <body name="l1_link" pos="0 0.22 0.3">
                <!-- shoulder 1 (flexion, about y); mass 1.06488 kg JustinS.def; inertia: solid cylinder L=0.1 r=0.06 m (chosen) -->
                <joint name="l1" type="hinge" axis="0 1 0" />
                <inertial pos="0 0 -0.03" mass="1.06488" diaginertia="0.00184579 0.00184579 0.00191678" />
                <geom type="sphere" size="0.06" />
                <body name="l2_link" pos="0 0 0">
                  <!-- shoulder 2 (abduction, about x); mass 1.78201 kg JustinS.def; inertia: solid cylinder L=0.16 r=0.06 m (chosen) -->
                  <joint name="l2" type="hinge" axis="1 0 0" />
                  <inertial pos="0 0 -0.08" mass="1.78201" diaginertia="0.00540543 0.00540543 0.00320762" />
                  <body name="l3_link" pos="0 0 0">
                    <!-- upper arm (rotation about its axis z); mass 1.78201 kg JustinS.def; inertia: solid cylinder L=0.24 r=0.05 m (chosen) -->
                    <joint name="l3" type="hinge" axis="0 0 1" />
                    <inertial pos="0 0 -0.25" mass="1.78201" diaginertia="0.0096674 0.0096674 0.00222751" />
                    <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.045" />
                    <body name="l4_link" pos="0 0 -0.4">
                      <!-- elbow (about y); mass 1.76068 kg JustinS.def; inertia: solid cylinder L=0.16 r=0.05 m (chosen) -->
                      <joint name="l4" type="hinge" axis="0 1 0" />
                      <inertial pos="0 0 -0.08" mass="1.76068" diaginertia="0.00485654 0.00485654 0.00220085" />
                      <body name="l5_link" pos="0 0 0">
                        <!-- forearm (rotation about its axis z); mass 1.05615 kg JustinS.def; inertia: solid cylinder L=0.2 r=0.045 m (chosen) -->
                        <joint name="l5" type="hinge" axis="0 0 1" />
                        <inertial pos="0 0 -0.26" mass="1.05615" diaginertia="0.00405518 0.00405518 0.00106935" />
                        <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" />
                        <body name="l6_link" pos="0 0 -0.4">
                          <!-- wrist 1 (about y); mass 1.59936 kg JustinS.def; inertia: solid cylinder L=0.08 r=0.05 m (chosen) -->
                          <joint name="l6" type="hinge" axis="0 1 0" />
                          <inertial pos="0 0 -0.03" mass="1.59936" diaginertia="0.00185259 0.00185259 0.0019992" />
                          <body name="l7_link" pos="0 0 0">
                            <!-- wrist 2 / flange (about x); mass 0.221118 kg JustinS.def; inertia: solid cylinder L=0.06 r=0.04 m (chosen) -->
                            <joint name="l7" type="hinge" axis="1 0 0" />
                            <inertial pos="0 0 -0.05" mass="0.221118" diaginertia="0.000154783 0.000154783 0.000176894" />
                            <geom type="cylinder" fromto="0 0 0 0 0 -0.1" size="0.035" />
                            <!-- tool centre point 0.1 m beyond the wrist (chosen) -->
                            <site name="left_hand" pos="0 0 -0.1" size="0.01" />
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
  <!-- all torso and arm joints actuated; no torque limits published (parameters.md) -->
  <actuator>
    <motor name="t1" joint="t1" gear="1" />
    <motor name="t2" joint="t2" gear="1" />
    <motor name="t3" joint="t3" gear="1" />
    <motor name="r1" joint="r1" gear="1" />
    <motor name="r2" joint="r2" gear="1" />
    <motor name="r3" joint="r3" gear="1" />
    <motor name="r4" joint="r4" gear="1" />
    <motor name="r5" joint="r5" gear="1" />
    <motor name="r6" joint="r6" gear="1" />
    <motor name="r7" joint="r7" gear="1" />
    <motor name="l1" joint="l1" gear="1" />
    <motor name="l2" joint="l2" gear="1" />
    <motor name="l3" joint="l3" gear="1" />
    <motor name="l4" joint="l4" gear="1" />
    <motor name="l5" joint="l5" gear="1" />
    <motor name="l6" joint="l6" gear="1" />
    <motor name="l7" joint="l7" gear="1" />
  </actuator>
  <custom>
    <!-- Sect. 4.3 / Eq. (30): the right arm does its task, the left arm (or left arm + torso) compensates -->
    <text name="rnsqp:partition:compensate-left" data="base=base_pitch base_roll; active=l1 l2 l3 l4 l5 l6 l7" />
    <text name="rnsqp:partition:compensate-left-torso" data="base=base_pitch base_roll; active=t1 t2 t3 l1 l2 l3 l4 l5 l6 l7" />
    <text name="rnsqp:partition:all" data="base=base_pitch base_roll; active=*" />
  </custom>
  <keyframe>
    <!-- home (chosen): zero base deflection, torso slightly bent, both arms bent forward (mirror-symmetric,
         non-singular); order: base_pitch base_roll t1 t2 t3 r1..r7 l1..l7 -->
    <key name="home" qpos="0 0 0 0.2 -0.3 -0.5 -0.2 0.3 -1.3 0.2 -0.4 0.1 -0.5 0.2 -0.3 -1.3 -0.2 -0.4 -0.1" />
  </keyframe>
</mujoco>
