<!--
  The world around the arm, in the floor frame (z up, floor at z = 0). The arm itself comes from
  urdf/ivr_arm.urdf: ivr_pin.sim attaches it at the site "arm_mount" with the prefix "arm/", so
  its base frame (joint 1) sits 0.5 m above the floor. The original world's numbers (cameras,
  targets, arm) and how this one departs from them: docs/original-world.md; the design of the
  whole: docs/design.md.
-->
<mujoco model="ivr_world">
  <!-- implicitfast: the servos' damping is integrated implicitly, stable at 2 ms steps -->
  <option timestep="0.002" integrator="implicitfast" gravity="0 0 -9.81"/>

  <visual>
    <!-- no anti-aliasing, no shadows: both cost 3x and more in render time on a CPU and the
         cameras of the original had none; the offscreen buffer is sized to the cameras when
         the world is built -->
    <quality offsamples="0" shadowsize="0"/>
    <!-- the headlight carries the ambient light that ivr_pin.sim sweeps between 0.1 and 0.7 -->
    <headlight ambient="0.4 0.4 0.4" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.85 0.85 0.85" rgb2="0.75 0.75 0.75"/>
    <material name="floor" texture="grid" texrepeat="8 8"/>
    <material name="orange" rgba="1 0.5 0 1" specular="0.1"/>
  </asset>

  <!-- servo gains: each joint is a critically damped second-order system with this natural
       frequency (rad/s) at the largest inertia that joint sees over the workspace; ivr_pin.sim
       computes kp and kv from it and from the arm's masses -->
  <custom>
    <numeric name="servo_natural_frequency" data="30"/>
  </custom>

  <worldbody>
    <!-- grid spacing 2 m: a finer grid costs llvmpipe twice the render time for the same look -->
    <geom name="floor" type="plane" size="30 30 2" material="floor"/>
    <light name="sun" pos="4 -4 30" dir="-0.1 0.1 -1" directional="true"
           diffuse="0.6 0.6 0.6" specular="0.2 0.2 0.2" castshadow="false"/>

    <!-- no cameras here: they come from the scenario (ivr_pin.camera_placement; the original
         world's two are ORIGINAL_CAMERAS there) -->

    <!-- no backdrops here either: ivr_pin.sim.build stands one behind the arm as each camera
         sees it, so the black links stand out (a skybox would do the same at three times the
         render cost on llvmpipe) -->

    <site name="arm_mount" pos="0 0 0.5"/>

    <!-- the targets move along their trajectories and touch nothing -->
    <body name="sphere" mocap="true" pos="3 0 7">
      <geom name="sphere" type="sphere" size="0.4" material="orange" contype="0" conaffinity="0"/>
    </body>
    <body name="box" mocap="true" pos="4 2.5 7.5">
      <geom name="box" type="box" size="0.2 0.2 0.4" material="orange" contype="0" conaffinity="0"/>
    </body>
  </worldbody>

  <!-- each joint's drive: a position servo (gains from servo_natural_frequency, see above) and
       a torque input that carries the inverse-dynamics feedforward M(q) a + c(q, v) of the
       servo reference; the URDF's effort limit bounds their sum -->
  <actuator>
    <position name="joint1" joint="arm/joint1" kp="0" inheritrange="1"/>
    <position name="joint2" joint="arm/joint2" kp="0" inheritrange="1"/>
    <position name="joint3" joint="arm/joint3" kp="0" inheritrange="1"/>
    <position name="joint4" joint="arm/joint4" kp="0" inheritrange="1"/>
    <motor name="joint1_feedforward" joint="arm/joint1"/>
    <motor name="joint2_feedforward" joint="arm/joint2"/>
    <motor name="joint3_feedforward" joint="arm/joint3"/>
    <motor name="joint4_feedforward" joint="arm/joint4"/>
  </actuator>
</mujoco>
