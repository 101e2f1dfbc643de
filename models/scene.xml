<!--
  Scene for the 3-DOF Hover: floor, light, a fixed camera framing the hover, and the set-point
  ghost (a translucent frame the test-bed turns to the reference roll; mocap, so it adds no
  degree of freedom and no force). Quality settings are chosen for software rendering: no
  shadows, no reflections (testbed/render.py also turns them off), no multisampling, coarse
  tessellation, opaque parts (only the ghost is translucent).
-->
<mujoco model="hover3dof scene">
  <include file="hover3dof.xml"/>

  <statistic center="0 0 0.4" extent="0.8"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="150" elevation="-20" offwidth="1280" offheight="960"/>
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="6"/>  <!-- CPU-friendly -->
  </visual>

  <asset>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
      rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="5 5"
      reflectance="0"/>
    <material name="ghost" rgba="0.1 0.9 0.3 0.35"/>
  </asset>

  <worldbody>
    <light pos="0 0 2.5" dir="0 0 -1" directional="true" castshadow="false"/>
    <!-- finite, with a coarse render grid (size[2]): an infinite plane costs most of a
         software-rendered frame -->
    <geom name="floor" size="1.5 1.5 0.25" type="plane" material="groundplane" contype="0"
      conaffinity="0"/>
    <!-- looks at the pivot from just left of the front: roll turns the frame in the image plane -->
    <camera name="front" pos="1.15 0.2 0.62" mode="targetbody" target="yaw_link" fovy="45"/>
    <body name="setpoint" mocap="true" pos="0 0 0.4">  <!-- at the pivot (hover3dof.xml) -->
      <geom name="ghost_arm" type="box" size="0.01 0.2 0.004" material="ghost" contype="0"
        conaffinity="0" group="1"/>
      <geom name="ghost_left" type="cylinder" size="0.1 0.003" pos="0 0.197 0.05"
        material="ghost" contype="0" conaffinity="0" group="1"/>
      <geom name="ghost_right" type="cylinder" size="0.1 0.003" pos="0 -0.197 0.05"
        material="ghost" contype="0" conaffinity="0" group="1"/>
    </body>
  </worldbody>
</mujoco>
