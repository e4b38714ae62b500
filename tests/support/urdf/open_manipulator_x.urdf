<?xml version="1.0"?>
<!-- Fixture for armd's tests: the ROBOTIS OpenMANIPULATOR-X (4 DOF + gripper, DYNAMIXEL XM430-W350-T).
     Written for armd from the kinematic numbers (joint origins, axes, limits, velocities) published
     in ROBOTIS-GIT/open_manipulator, open_manipulator_x_description/urdf/open_manipulator_x.urdf.xacro,
     with the xacro expanded by hand (${pi} = 3.141592653589793, prefix empty) and the world link of
     the robot file added. Meshes, inertias and ros2_control tags are left out: armd reads kinematics. -->
<robot name="open_manipulator_x">
  <link name="world"/>

  <joint name="world_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="world"/>
    <child link="link1"/>
  </joint>

  <link name="link1"/>

  <joint name="joint1" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.012 0.0 0.017" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit velocity="4.8" effort="1" lower="-3.141592653589793" upper="3.141592653589793"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="link2"/>

  <joint name="joint2" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.0 0.0 0.0595" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit velocity="4.8" effort="1" lower="-1.5" upper="1.5"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="link3"/>

  <joint name="joint3" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.024 0 0.128" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit velocity="4.8" effort="1" lower="-1.5" upper="1.4"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="link4"/>

  <joint name="joint4" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.124 0.0 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit velocity="4.8" effort="1" lower="-1.7" upper="1.97"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="link5"/>

  <joint name="gripper_left_joint" type="prismatic">
    <parent link="link5"/>
    <child link="gripper_left_link"/>
    <origin xyz="0.0817 0.021 0.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit velocity="4.8" effort="1" lower="-0.010" upper="0.019"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="gripper_left_link"/>

  <joint name="gripper_right_joint" type="prismatic">
    <parent link="link5"/>
    <child link="gripper_right_link"/>
    <origin xyz="0.0817 -0.021 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit velocity="4.8" effort="1" lower="-0.010" upper="0.019"/>
    <mimic joint="gripper_left_joint" multiplier="1"/>
    <dynamics damping="0.1"/>
  </joint>

  <link name="gripper_right_link"/>

  <joint name="end_effector_joint" type="fixed">
    <parent link="link5"/>
    <child link="end_effector_link"/>
    <origin xyz="0.126 0.0 0.0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector_link"/>
</robot>
