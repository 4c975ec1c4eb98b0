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
    <!-- the offscreen buffer holds one 800 x 800 camera image; no anti-aliasing, no shadows:
         both cost 3x and more in render time on a CPU and the cameras of the original had none -->
    <global offwidth="800" offheight="800"/>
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

    <!-- 800 x 800, 80 degree field of view. camera1 looks along -x with image u along +y;
         camera2 looks along +y with image u along +x; v grows downwards in both. -->
    <camera name="camera1" pos="18 0 6" xyaxes="0 1 0 0 0 1" fovy="80" resolution="800 800"/>
    <camera name="camera2" pos="0 -18 6" xyaxes="1 0 0 0 0 1" fovy="80" resolution="800 800"/>

    <!-- backdrops behind the arm as each camera sees it, so the black links stand out; a skybox
         would do the same at three times the render cost on llvmpipe -->
    <geom name="backdrop1" type="plane" pos="-25 0 22" xyaxes="0 1 0 0 0 1" size="50 25 5"
          rgba="0.7 0.72 0.75 1" contype="0" conaffinity="0"/>
    <geom name="backdrop2" type="plane" pos="0 25 22" xyaxes="1 0 0 0 0 1" size="50 25 5"
          rgba="0.7 0.72 0.75 1" contype="0" conaffinity="0"/>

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
