<!--
  The world around the arm, in the floor frame (z up, floor at z = 0); the arm itself comes from
  urdf/ivr_arm.urdf and is attached at run time by ivr_pin.sim, with its base frame (joint 1)
  0.5 m above the floor. Numbers: shared/reference/original-world.md.
-->
<mujoco model="ivr_world">
  <visual>
    <global offwidth="800" offheight="800"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <geom name="floor" type="plane" size="20 20 0.1" material="floor"/>
    <light name="sun" pos="0 0 30" dir="0 0 -1" directional="true"/>

    <!-- 800 x 800, 80 degree field of view. camera1 looks along -x with image u along +y;
         camera2 looks along +y with image u along +x; v grows downwards in both. -->
    <camera name="camera1" pos="18 0 6" xyaxes="0 1 0 0 0 1" fovy="80" resolution="800 800"/>
    <camera name="camera2" pos="0 -18 6" xyaxes="1 0 0 0 0 1" fovy="80" resolution="800 800"/>

    <!-- where the arm's base frame is attached -->
    <site name="arm_mount" pos="0 0 0.5"/>
  </worldbody>
</mujoco>
