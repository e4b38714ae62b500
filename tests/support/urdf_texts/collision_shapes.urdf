<?xml version="1.0"?>
<robot name="two">
  <link name="base">
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.1 0.1 0.04"/></geometry></collision>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="2" effort="1"/>
  </joint>
  <link name="l1">
    <collision><origin xyz="0 0 0.1" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.2"/></geometry></collision>
  </link>
  <joint name="bracket" type="fixed">
    <parent link="l1"/><child link="l1b"/><origin xyz="0 0 0.2"/>
  </joint>
  <link name="l1b">
    <collision><origin xyz="0.01 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1b"/><child link="l2"/><origin xyz="0.15 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" velocity="2" effort="1"/>
  </joint>
  <link name="l2">
    <collision><geometry><mesh filename="package://two/l2.stl"/></geometry></collision>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="l2"/><child link="tip"/><origin xyz="0.1 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
