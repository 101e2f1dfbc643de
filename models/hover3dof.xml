<!--
  Quanser 3-DOF Hover: a quadrotor frame on a three-hinge pivot (yaw -> pitch -> roll), four
  motor/propeller assemblies (front, back, left, right) driven by voltage.

  Joint angles are the encoder angles. Signs follow the manual's linear model (models/README.md):
    J_r roll''  = K_f l (V_r - V_l),   J_p pitch'' = K_f l (V_f - V_b),
    J_y yaw''   = K_t (V_r + V_l - V_f - V_b).
  Body frame: x towards the front motor, y towards the left motor, z up. Thrust on the right motor
  (-y) turns the frame about -x, so the roll hinge axis is -x; likewise pitch is about -y.

  Actuators are site actuators: ctrl is the motor voltage (V), act the lagged voltage
  (first-order, dyntype="filterexact"), gear = (thrust along the rotor axis, reaction torque).
  The test-bed applies the dead zone and the saturation before ctrl (testbed/plant.py).

  Parameters marked [ours] are not published; the test-bed sets them from the scenario's
  [testbed] section at load time (damping, frictionloss, motor time constant, CoM offset).
-->
<mujoco model="hover3dof">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.005" integrator="Euler">  <!-- 200 Hz: convergence study, docs/testbed.md; testbed.physics_timestep -->
    <flag contact="disable"/>  <!-- the frame touches nothing inside its mechanical range -->
  </option>

  <default>
    <default class="hover3dof">
      <joint damping="0.002" frictionloss="0" armature="0"/>  <!-- pivot damping N*m*s/rad [ours] -->
      <general dyntype="filterexact" dynprm="0.05" gaintype="fixed" gainprm="1" biastype="none"
        ctrlrange="-10 10"/>  <!-- time constant 0.05 s [ours]; +-10 V (paper, Section 7) -->
      <!-- every geom is drawn only: no mass (the moving mass is in <inertial>), no contact,
           group 2 -->
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0" material="aluminium"/>
        <default class="arm">
          <geom type="capsule" size="0.008"/>
        </default>
        <default class="motor">
          <geom type="cylinder" size="0.018 0.025" material="motor"/>
        </default>
        <default class="propeller">
          <geom type="cylinder" size="0.1 0.002" material="propeller"/>  <!-- 8 in propeller -->
        </default>
        <default class="shield">
          <geom type="mesh" mesh="shield" material="shield"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <!-- propeller shield: a ring wall of 12 facets (0.1115-0.1165 m radius, 24 mm high) around
         each propeller, one mesh so that it is one draw call in software rendering -->
    <mesh name="shield"
      vertex="0.1165 0 -0.012 0.1165 0 0.012 0.1115 0 -0.012 0.1115 0 0.012 0.10089 0.05825 -0.012 0.10089
        0.05825 0.012 0.096562 0.05575 -0.012 0.096562 0.05575 0.012 0.05825 0.10089 -0.012 0.05825
        0.10089 0.012 0.05575 0.096562 -0.012 0.05575 0.096562 0.012 7.1336e-18 0.1165 -0.012
        7.1336e-18 0.1165 0.012 6.8274e-18 0.1115 -0.012 6.8274e-18 0.1115 0.012 -0.05825 0.10089
        -0.012 -0.05825 0.10089 0.012 -0.05575 0.096562 -0.012 -0.05575 0.096562 0.012 -0.10089
        0.05825 -0.012 -0.10089 0.05825 0.012 -0.096562 0.05575 -0.012 -0.096562 0.05575 0.012
        -0.1165 1.4267e-17 -0.012 -0.1165 1.4267e-17 0.012 -0.1115 1.3655e-17 -0.012 -0.1115
        1.3655e-17 0.012 -0.10089 -0.05825 -0.012 -0.10089 -0.05825 0.012 -0.096562 -0.05575 -0.012
        -0.096562 -0.05575 0.012 -0.05825 -0.10089 -0.012 -0.05825 -0.10089 0.012 -0.05575 -0.096562
        -0.012 -0.05575 -0.096562 0.012 -2.1401e-17 -0.1165 -0.012 -2.1401e-17 -0.1165 0.012
        -2.0482e-17 -0.1115 -0.012 -2.0482e-17 -0.1115 0.012 0.05825 -0.10089 -0.012 0.05825
        -0.10089 0.012 0.05575 -0.096562 -0.012 0.05575 -0.096562 0.012 0.10089 -0.05825 -0.012
        0.10089 -0.05825 0.012 0.096562 -0.05575 -0.012 0.096562 -0.05575 0.012"
      face="0 4 5 0 5 1 2 7 6 2 3 7 1 5 7 1 7 3 0 6 4 0 2 6 4 8 9 4 9 5 6 11 10 6 7 11 5 9 11 5 11 7 4
        10 8 4 6 10 8 12 13 8 13 9 10 15 14 10 11 15 9 13 15 9 15 11 8 14 12 8 10 14 12 16 17 12 17
        13 14 19 18 14 15 19 13 17 19 13 19 15 12 18 16 12 14 18 16 20 21 16 21 17 18 23 22 18 19 23
        17 21 23 17 23 19 16 22 20 16 18 22 20 24 25 20 25 21 22 27 26 22 23 27 21 25 27 21 27 23 20
        26 24 20 22 26 24 28 29 24 29 25 26 31 30 26 27 31 25 29 31 25 31 27 24 30 28 24 26 30 28 32
        33 28 33 29 30 35 34 30 31 35 29 33 35 29 35 31 28 34 32 28 30 34 32 36 37 32 37 33 34 39 38
        34 35 39 33 37 39 33 39 35 32 38 36 32 34 38 36 40 41 36 41 37 38 43 42 38 39 43 37 41 43 37
        43 39 36 42 40 36 38 42 40 44 45 40 45 41 42 47 46 42 43 47 41 45 47 41 47 43 40 46 44 40 42
        46 44 0 1 44 1 45 46 3 2 46 47 3 45 1 3 45 3 47 44 2 0 44 46 2"/>
    <material name="aluminium" rgba="0.78 0.79 0.82 1" specular="0.6" shininess="0.6"/>
    <material name="motor" rgba="0.22 0.22 0.25 1" specular="0.5" shininess="0.5"/>
    <material name="propeller" rgba="0.1 0.1 0.12 1" specular="0.4" shininess="0.5"/>
    <material name="shield" rgba="0.2 0.33 0.6 1" specular="0.4" shininess="0.5"/>
    <material name="front" rgba="0.85 0.2 0.15 1" specular="0.5" shininess="0.5"/>
    <material name="base" rgba="0.18 0.22 0.28 1" specular="0.3" shininess="0.3"/>
  </asset>

  <worldbody>
    <body name="base" childclass="visual">
      <geom name="base_plate" type="box" size="0.2 0.2 0.02" pos="0 0 0.02" material="base"/>
      <geom name="post" type="cylinder" size="0.02 0.16" pos="0 0 0.19" material="aluminium"/>
      <body name="yaw_link" pos="0 0 0.4">  <!-- pivot 0.4 m above the floor [ours] -->
        <!-- the yaw link (slip ring, yoke) carries J_y minus the frame's share 0.088 (ours): a
             flat frame has I_zz = I_xx + I_yy, so J_y could not grow if the frame held it all.
             It turns about yaw only, so its other two moments never act. The test-bed sets
             I_zz (all three) to testbed.yaw_inertia - 0.088. -->
        <inertial pos="0 0 0" mass="0.01" diaginertia="0.022 0.022 0.022"/>
        <joint name="yaw" axis="0 0 1"/>  <!-- unlimited: slip ring -->
        <!-- video camera that turns with yaw (models/scene.xml's "front" stays fixed) -->
        <camera name="tracking" pos="0.78 0 0.2" xyaxes="0 1 0 -0.3 0 0.95" fovy="45"/>
        <geom name="yaw_hub" type="cylinder" size="0.025 0.02" material="aluminium"/>
        <body name="pitch_link">
          <!-- token mass: the published J_p and J_r are the frame's -->
          <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
          <joint name="pitch" axis="0 -1 0" range="-0.6545 0.6545"/>  <!-- +-37.5 deg stops [ours] -->
          <body name="frame">
            <!-- moving mass 2.85 kg; J_r = J_p = 0.0552 kg m^2 (Quanser user manual); I_zz
                 0.088 is the frame's share of J_y = 0.110 (the rest is on yaw_link, ours), far
                 enough from J_r + J_p that +-10 % on each inertia keeps the triangle
                 inequality; pos is the CoM offset below the pivot (testbed.com_offset) -->
            <inertial pos="0 0 0" mass="2.85" diaginertia="0.0552 0.0552 0.088"/>
            <joint name="roll" axis="-1 0 0" range="-0.6545 0.6545"/>  <!-- +-37.5 deg stops [ours] -->
            <geom name="hub" type="box" size="0.045 0.045 0.02" material="aluminium"/>
            <geom name="arm_x" class="arm" fromto="-0.197 0 0 0.197 0 0"/>  <!-- l = 0.197 m -->
            <geom name="arm_y" class="arm" fromto="0 -0.197 0 0 0.197 0"/>
            <geom name="motor_front" class="motor" pos="0.197 0 0.02" material="front"/>
            <geom name="motor_back" class="motor" pos="-0.197 0 0.02"/>
            <geom name="motor_left" class="motor" pos="0 0.197 0.02"/>
            <geom name="motor_right" class="motor" pos="0 -0.197 0.02"/>
            <geom name="prop_front" class="propeller" pos="0.197 0 0.05"/>
            <geom name="prop_back" class="propeller" pos="-0.197 0 0.05"/>
            <geom name="prop_left" class="propeller" pos="0 0.197 0.05"/>
            <geom name="prop_right" class="propeller" pos="0 -0.197 0.05"/>
            <geom name="shield_front" class="shield" pos="0.197 0 0.05"/>
            <geom name="shield_back" class="shield" pos="-0.197 0 0.05"/>
            <geom name="shield_left" class="shield" pos="0 0.197 0.05"/>
            <geom name="shield_right" class="shield" pos="0 -0.197 0.05"/>
            <!-- rotor axes at l = 0.197 m from the pivot (Quanser user manual) -->
            <site name="front" pos="0.197 0 0"/>
            <site name="back" pos="-0.197 0 0"/>
            <site name="left" pos="0 0.197 0"/>
            <site name="right" pos="0 -0.197 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear = (0, 0, K_f, 0, 0, +-K_t): K_f = 0.1188 N/V, K_t = 0.0036 N m/V, front/back
         negative, left/right positive (Quanser user manual) -->
    <general name="front" class="hover3dof" site="front" gear="0 0 0.1188 0 0 -0.0036"/>
    <general name="back" class="hover3dof" site="back" gear="0 0 0.1188 0 0 -0.0036"/>
    <general name="left" class="hover3dof" site="left" gear="0 0 0.1188 0 0 0.0036"/>
    <general name="right" class="hover3dof" site="right" gear="0 0 0.1188 0 0 0.0036"/>
  </actuator>

  <sensor>
    <!-- The three optical encoders, unquantised (the test-bed rounds them to 8192 counts per
         revolution). MuJoCo evaluates them in the position stage of mj_step, before it
         integrates: after a step, sensordata holds the angles at that step's start, so a
         rollout's sensordata row i is the encoders at state row i - 1 (exact, no lag inside
         a sample: docs/testbed.md). -->
    <jointpos name="yaw_encoder" joint="yaw"/>
    <jointpos name="pitch_encoder" joint="pitch"/>
    <jointpos name="roll_encoder" joint="roll"/>
  </sensor>
</mujoco>
