<!--
  Scene for the 3-DOF Hover: a lab (gradient sky, grey tiled floor), lights that model the
  shapes, two cameras, and the set-point ghost (a translucent outline of the frame that the
  test-bed turns to the reference roll; mocap, so it adds no degree of freedom and no force).

  Cameras: "front" is fixed and looks along the roll axis, close enough that the Hover fills
  most of the frame and a roll of a few degrees shows as a plain tilt; "tracking" rides on the
  yaw link, so it keeps the same view while the Hover turns in yaw.

  Quality settings are chosen for software rendering (testbed/render.py): no shadows, no
  reflections, no multisampling, coarse tessellation; only the ghost is translucent.
-->
<mujoco model="hover3dof scene">
  <include file="hover3dof.xml"/>

  <statistic center="0 0 0.4" extent="0.8"/>

  <visual>
    <!-- a dim headlight: the directional lights below give the shading -->
    <headlight diffuse="0.25 0.25 0.25" ambient="0.3 0.3 0.32" specular="0.1 0.1 0.1"/>
    <rgba haze="0.85 0.88 0.92 1"/>
    <global azimuth="180" elevation="-15" offwidth="1280" offheight="960"/>
    <quality shadowsize="0" offsamples="0" numslices="12" numstacks="6"/>  <!-- CPU-friendly -->
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.72 0.8 0.9" rgb2="0.97 0.97 0.98"
      width="64" height="384"/>
    <texture name="tiles" type="2d" builtin="checker" mark="edge" rgb1="0.62 0.63 0.64"
      rgb2="0.58 0.59 0.6" markrgb="0.45 0.46 0.48" width="256" height="256"/>
    <material name="floor" texture="tiles" texuniform="true" texrepeat="3 3" reflectance="0"
      specular="0.1"/>
    <material name="ghost" rgba="0.1 0.8 0.3 0.45"/>
  </asset>

  <worldbody>
    <!-- key light from the front-left above, fill from the right: faces of different
         orientation get different shades -->
    <light name="key" pos="1.5 1.2 2.5" dir="-0.5 -0.4 -0.75" directional="true"
      diffuse="0.75 0.75 0.72" specular="0.35 0.35 0.35" castshadow="false"/>
    <light name="fill" pos="1 -1.5 1.5" dir="-0.4 0.7 -0.5" directional="true"
      diffuse="0.3 0.32 0.36" specular="0 0 0" castshadow="false"/>
    <!-- finite, with a coarse render grid (size[2]): an infinite plane costs most of a
         software-rendered frame -->
    <geom name="floor" class="visual" size="2 2 0.5" type="plane" material="floor"/>
    <!-- on the roll axis in front of the Hover, 17 deg above, aimed below the pivot (z = 0.4):
         the frame spans most of the width and the post reaches the bottom edge -->
    <camera name="front" pos="0.78 0 0.6" xyaxes="0 1 0 -0.3 0 0.95" fovy="45"/>
    <body name="setpoint" mocap="true" pos="0 0 0.4" childclass="visual">  <!-- the pivot -->
      <!-- a bar from shield rim to shield rim with a marker at each end: shows the set-point
           attitude without covering the propellers -->
      <geom name="ghost_arm" type="box" size="0.012 0.31 0.006" pos="0 0 0.05" material="ghost"
        group="1"/>
      <geom name="ghost_left" type="sphere" size="0.022" pos="0 0.31 0.05" material="ghost"
        group="1"/>
      <geom name="ghost_right" type="sphere" size="0.022" pos="0 -0.31 0.05" material="ghost"
        group="1"/>
    </body>
  </worldbody>
</mujoco>
