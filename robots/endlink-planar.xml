<!-- S5: planar redundant arm for the end-link RNS vs Operational Space comparison
     (Nenchev 2013, Sect. 5, Figs. 9-10; Hara, Handa and Nenchev, ICRA 2012).
     Five links, four joints (Fig. 9): fixed base link, three actuated links (a1 a2 a3) and the
     end-link A behind the passive joint p4 ("the passive joint at the end-link appears since the
     end-link orientation is ignored", Fig. 9 caption).
     Hara, Handa and Nenchev (ICRA 2012) link lengths and masses are not public
     (reference/parameters.md): all lengths, masses and inertias below are chosen.
     The arm moves in the vertical x-z plane (all axes along y); gravity is zero (chosen) so that the
     model behaves as the horizontal-plane arm of Figs. 9-10.
     Contacts: only the hand sphere and the wall collide (contype/conaffinity bit 1); links never collide. -->
<mujoco model="endlink-planar">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <!-- zero gravity: chosen (horizontal-plane arm) -->
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 0"/>

  <default>
    <joint damping="0"/>
    <geom contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>
  </default>

  <worldbody>
    <light pos="0.5 -1.5 1.5" dir="0 1 -1"/>
    <!-- fixed base link (link 0 of Fig. 9a): visual only -->
    <geom name="base" type="cylinder" size="0.05 0.03" pos="0 0 0" zaxis="0 1 0" rgba="0.3 0.3 0.3 1"/>
    <!-- the wall ("surface" of the motion/force task): a fixed box whose face at x = 0.711265 m
         touches the hand sphere in the home key; position chosen; friction 0.5 chosen -->
    <geom name="wall" type="box" size="0.02 0.2 0.3" pos="0.731265 0 -0.112033" contype="1" conaffinity="1"
          condim="3" friction="0.5 0.005 0.0001" solref="0.005 1" rgba="0.6 0.5 0.4 0.6"/>

    <!-- link 1: length 0.4 m, mass 2.0 kg (chosen); inertia of a solid cylinder of radius 0.03 m (chosen) -->
    <body name="link1" pos="0 0 0">
      <joint name="a1" type="hinge" axis="0 1 0"/>
      <inertial pos="0.2 0 0" mass="2" diaginertia="0.0009 0.0271167 0.0271167"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.025"/>
      <!-- link 2: length 0.35 m, mass 1.5 kg (chosen) -->
      <body name="link2" pos="0.4 0 0">
        <joint name="a2" type="hinge" axis="0 1 0"/>
        <inertial pos="0.175 0 0" mass="1.5" diaginertia="0.000675 0.01565 0.01565"/>
        <geom type="capsule" fromto="0 0 0 0.35 0 0" size="0.022"/>
        <!-- link 3: length 0.3 m, mass 1.0 kg (chosen) -->
        <body name="link3" pos="0.35 0 0">
          <joint name="a3" type="hinge" axis="0 1 0"/>
          <inertial pos="0.15 0 0" mass="1" diaginertia="0.00045 0.007725 0.007725"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
          <!-- end-link A (Fig. 9a) behind the passive joint p4 (no actuator, damping 0: chosen);
               length 0.05 m to the sphere centre, mass 0.2 kg, radius 0.01 m (chosen) -->
          <body name="endlink" pos="0.3 0 0">
            <joint name="p4" type="hinge" axis="0 1 0" damping="0"/>
            <inertial pos="0.025 0 0" mass="0.2" diaginertia="1e-05 4.66667e-05 4.66667e-05"/>
            <geom type="capsule" fromto="0 0 0 0.05 0 0" size="0.008" rgba="0.8 0.4 0.2 1"/>
            <!-- contact sphere at the tip, radius 0.01 m (chosen), collides with the wall only -->
            <geom name="hand_sphere" type="sphere" size="0.01" pos="0.05 0 0" contype="1" conaffinity="1"
                  condim="3" friction="0.5 0.005 0.0001" solref="0.005 1" rgba="0.9 0.2 0.2 1"/>
            <site name="hand" pos="0.05 0 0" size="0.005"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- torque limits: none published (Hara et al. 2012 parameters not public) -->
  <actuator>
    <motor name="a1" joint="a1" gear="1"/>
    <motor name="a2" joint="a2" gear="1"/>
    <motor name="a3" joint="a3" gear="1"/>
  </actuator>

  <custom>
    <!-- end-link RNS (Sect. 5.2): the end-link A (body "endlink") is the reference link; the engine
         changes coordinates to it; a1 a2 a3 active, p4 passive -->
    <text name="rnsqp:partition:endlink" data="link=endlink; active=a1 a2 a3; passive=p4"/>
  </custom>

  <keyframe>
    <!-- generic bent, non-singular configuration (chosen); p4 = -(a1+a2+a3) keeps the end-link
         along +x, normal to the wall, with the hand sphere touching it -->
    <key name="home" qpos="-0.9 1.3 0.9 -1.3"/>
  </keyframe>
</mujoco>
