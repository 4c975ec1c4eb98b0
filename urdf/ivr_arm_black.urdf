<?xml version="1.0"?>
<!--
  ivr_arm_black: the black-joint variant of ivr_arm.urdf, written by scripts/make-black-urdf:
  every joint sphere black, yellow and blue radius 0.5, green and red 0.3, their masses and
  inertias at the same density; the joints, links and frames, so the kinematics, identical.
  What follows is ivr_arm.urdf's own header.

  ivr_arm: the 4-DOF arm of the 2020 IVR coursework, rebuilt as the single source of truth for
  Pinocchio (kinematics), MuJoCo (simulation) and yourdfpy (validation).

  Frames: the root link "base" is the frame of joint 1, where the report's K(q) lives; the 0.5 m
  base cylinder hangs below it, so the floor is at z = -0.5 in this frame.
  Chain: p = Rz(q1)[0,0,2.5] + Rz(q1)Rx(q2)Ry(q3)[0,0,3.5] + Rz(q1)Rx(q2)Ry(q3)Rx(q4)[0,0,3].
  Every joint origin has zero rpy; joint axes are z, x, y, x.

  Each coloured sphere is its own link (yellow, blue, green, red), fixed to the arm and centred on
  its joint, so its frame origin is the sphere centre; end_effector coincides with red.

  Masses and inertias are those of uniform solids of the drawn geometry at a density of
  10 kg/m^3 (a light composite shell; with it the 1000 N m effort holds the stretched arm
  horizontal, about 290 N m, even without gravity compensation). tests/unit/test_urdf.py checks them.
-->
<robot name="ivr_arm_black">
  <mujoco>
    <!-- keep fixed-joint links as bodies (the marker frames) and the visual geoms -->
    <compiler discardvisual="false" fusestatic="false" strippath="false"/>
  </mujoco>

  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="black"><color rgba="0 0 0 1"/></material>
  <material name="yellow"><color rgba="1 1 0 1"/></material>
  <material name="blue"><color rgba="0 0 1 1"/></material>
  <material name="green"><color rgba="0 1 0 1"/></material>
  <material name="red"><color rgba="1 0 0 1"/></material>

  <!-- base cylinder, 0.5 m tall, radius 1.5, below joint 1 -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <mass value="35.34291735"/>
      <inertia ixx="20.61670179" ixy="0" ixz="0" iyy="20.61670179" iyz="0" izz="39.76078202"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="1.5" length="0.5"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="1.5" length="0.5"/>
      </geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="5" effort="1000"/>
  </joint>
  <!-- link 1: joint 1 to joint 2, 2.5 m -->
  <link name="link1">
    <inertial>
      <origin xyz="0 0 1.25" rpy="0 0 0"/>
      <mass value="9.621127502"/>
      <inertia ixx="5.305650937" ixy="0" ixz="0" iyy="5.305650937" iyz="0" izz="0.5892940595"/>
    </inertial>
    <visual>
      <origin xyz="0 0 1.25" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.35" length="2.5"/>
      </geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 1.25" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.35" length="2.5"/>
      </geometry>
    </collision>
  </link>
  <joint name="yellow_mount" type="fixed">
    <parent link="link1"/>
    <child link="yellow"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- yellow sphere on joint 1 -->
  <link name="yellow">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5.235987756"/>
      <inertia ixx="0.5235987756" ixy="0" ixz="0" iyy="0.5235987756" iyz="0" izz="0.5235987756"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.5"/>
      </geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.5"/>
      </geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 2.5" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="5" effort="1000"/>
  </joint>
  <!-- between joint 2 and joint 3, which share one point: no geometry of its own -->
  <link name="link2"/>
  <joint name="blue_mount" type="fixed">
    <parent link="link2"/>
    <child link="blue"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- blue sphere on joints 2 and 3 -->
  <link name="blue">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5.235987756"/>
      <inertia ixx="0.5235987756" ixy="0" ixz="0" iyy="0.5235987756" iyz="0" izz="0.5235987756"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.5"/>
      </geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.5"/>
      </geometry>
    </collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="5" effort="1000"/>
  </joint>
  <!-- link 3: joints 2/3 to joint 4, 3.5 m -->
  <link name="link3">
    <inertial>
      <origin xyz="0 0 1.75" rpy="0 0 0"/>
      <mass value="4.398229715"/>
      <inertia ixx="4.533841798" ixy="0" ixz="0" iyy="4.533841798" iyz="0" izz="0.0879645943"/>
    </inertial>
    <visual>
      <origin xyz="0 0 1.75" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.2" length="3.5"/>
      </geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 1.75" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.2" length="3.5"/>
      </geometry>
    </collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 3.5" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" velocity="5" effort="1000"/>
  </joint>
  <!-- link 4: joint 4 to the end effector, 3 m -->
  <link name="link4">
    <inertial>
      <origin xyz="0 0 1.5" rpy="0 0 0"/>
      <mass value="0.9424777961"/>
      <inertia ixx="0.7092145415" ixy="0" ixz="0" iyy="0.7092145415" iyz="0" izz="0.00471238898"/>
    </inertial>
    <visual>
      <origin xyz="0 0 1.5" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.1" length="3"/>
      </geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 1.5" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.1" length="3"/>
      </geometry>
    </collision>
  </link>
  <joint name="green_mount" type="fixed">
    <parent link="link4"/>
    <child link="green"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- green sphere on joint 4 -->
  <link name="green">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.130973355"/>
      <inertia ixx="0.04071504079" ixy="0" ixz="0" iyy="0.04071504079" iyz="0" izz="0.04071504079"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.3"/>
      </geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.3"/>
      </geometry>
    </collision>
  </link>
  <joint name="red_mount" type="fixed">
    <parent link="link4"/>
    <child link="red"/>
    <origin xyz="0 0 3" rpy="0 0 0"/>
  </joint>
  <!-- red sphere on the end effector -->
  <link name="red">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.130973355"/>
      <inertia ixx="0.04071504079" ixy="0" ixz="0" iyy="0.04071504079" iyz="0" izz="0.04071504079"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.3"/>
      </geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.3"/>
      </geometry>
    </collision>
  </link>
  <joint name="end_effector_mount" type="fixed">
    <parent link="red"/>
    <child link="end_effector"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- the tool point: the red sphere centre -->
  <link name="end_effector"/>
</robot>
