<?xml version="1.0"?>
<!-- Fixture for armd's tests, made up (not a real arm): every joint type armd imports, with fixed
     joints before, between and after the moving ones, tilted origins and a branch off the chain. -->
<robot name="mixed_chain">
  <link name="world"/>
  <link name="mount"/>
  <link name="a"/>
  <link name="a_bracket"/>
  <link name="a_bracket2"/>
  <link name="b"/>
  <link name="c"/>
  <link name="d"/>
  <link name="flange"/>
  <link name="tcp"/>
  <link name="camera"/>
  <link name="finger"/>

  <joint name="world_to_mount" type="fixed">
    <parent link="world"/>
    <child link="mount"/>
    <origin xyz="0.1 -0.2 0.05" rpy="0 0 0.7"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="mount"/>
    <child link="a"/>
    <origin xyz="0 0 0.08" rpy="0.1 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="2" velocity="3.0"/>
  </joint>
  <joint name="bracket" type="fixed">
    <parent link="a"/>
    <child link="a_bracket"/>
    <origin xyz="0.03 0 0.02" rpy="0 0.4 0"/>
  </joint>
  <joint name="bracket2" type="fixed">
    <parent link="a_bracket"/>
    <child link="a_bracket2"/>
    <origin xyz="0 0.01 0" rpy="-0.3 0 0.2"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="a_bracket2"/>
    <child link="b"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="2" lower="-1.2" upper="2.0" velocity="2.5"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="b"/>
    <child link="c"/>
    <origin xyz="0.2 0 0" rpy="0 0 0.3"/>
    <axis xyz="1 0 0"/>
    <limit effort="10" lower="0.0" upper="0.15" velocity="0.1"/>
  </joint>
  <joint name="camera_mount" type="fixed">
    <parent link="c"/>
    <child link="camera"/>
    <origin xyz="0 0.05 0"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="c"/>
    <child link="d"/>
    <origin xyz="0.1 0 0.01" rpy="0.2 -0.1 0.05"/>
    <axis xyz="0 0.6 0.8"/>
    <limit effort="1" lower="-2.5" upper="2.5" velocity="4.0"/>
  </joint>
  <joint name="d_to_flange" type="fixed">
    <parent link="d"/>
    <child link="flange"/>
    <origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <joint name="finger_joint" type="prismatic">
    <parent link="flange"/>
    <child link="finger"/>
    <axis xyz="0 1 0"/>
    <limit effort="1" lower="0" upper="0.02" velocity="0.05"/>
  </joint>
  <joint name="flange_to_tcp" type="fixed">
    <parent link="flange"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.06" rpy="0 0 0.5"/>
  </joint>
</robot>
