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

  <option timestep="0.001" integrator="Euler">  <!-- 1 kHz physics [ours]; testbed.physics_timestep -->
    <flag contact="disable"/>  <!-- the frame touches nothing inside its mechanical range -->
  </option>

  <default>
    <default class="hover3dof">
      <joint damping="0.002" frictionloss="0" armature="0"/>  <!-- pivot damping N*m*s/rad [ours] -->
      <geom contype="0" conaffinity="0" group="2"/>  <!-- visual only: mass is in <inertial> -->
      <general dyntype="filterexact" dynprm="0.05" gaintype="fixed" gainprm="1" biastype="none"
        ctrlrange="-10 10"/>  <!-- time constant 0.05 s [ours]; +-10 V (paper, Section 7) -->
      <default class="arm">
        <geom type="capsule" size="0.008" material="aluminium"/>
      </default>
      <default class="motor">
        <geom type="cylinder" size="0.018 0.025" material="motor"/>
      </default>
      <default class="propeller">
        <geom type="cylinder" size="0.1 0.002" material="propeller"/>  <!-- 8 in propeller -->
      </default>
    </default>
  </default>

  <asset>
    <material name="aluminium" rgba="0.75 0.75 0.78 1"/>
    <material name="motor" rgba="0.15 0.15 0.15 1"/>
    <material name="propeller" rgba="0.1 0.1 0.1 1"/>
    <material name="front" rgba="0.85 0.2 0.15 1"/>
    <material name="base" rgba="0.2 0.25 0.3 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="hover3dof">
      <geom name="base_plate" type="box" size="0.2 0.2 0.02" pos="0 0 0.02" material="base"/>
      <geom name="post" type="cylinder" size="0.02 0.16" pos="0 0 0.19" material="aluminium"/>
      <body name="yaw_link" pos="0 0 0.4">  <!-- pivot 0.4 m above the floor [ours] -->
        <!-- the yaw link (slip ring, yoke) carries J_y minus the frame's share 0.088 (ours): a
             flat frame has I_zz = I_xx + I_yy, so J_y could not grow if the frame held it all.
             It turns about yaw only, so its other two moments never act. The test-bed sets
             I_zz (all three) to testbed.yaw_inertia - 0.088. -->
        <inertial pos="0 0 0" mass="0.01" diaginertia="0.022 0.022 0.022"/>
        <joint name="yaw" axis="0 0 1"/>  <!-- unlimited: slip ring -->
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
</mujoco>
