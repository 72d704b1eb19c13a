<?xml version="1.0"?>
<!-- A small PUMA-560-like 6R arm (dimensions rounded), for launch/robot_example.launch: the tf chain
     base_link -> ... -> flange a robot driver + robot_state_publisher give. Visuals are plain cylinders. -->
<robot name="puma_like">
  <link name="base_link">
  </link>
  <link name="link_1">
    <visual><geometry><cylinder radius="0.04" length="0.2"/></geometry></visual>
  </link>
  <link name="link_2">
    <visual><geometry><cylinder radius="0.04" length="0.2"/></geometry></visual>
  </link>
  <link name="link_3">
    <visual><geometry><cylinder radius="0.04" length="0.2"/></geometry></visual>
  </link>
  <link name="link_4">
    <visual><geometry><cylinder radius="0.04" length="0.2"/></geometry></visual>
  </link>
  <link name="link_5">
    <visual><geometry><cylinder radius="0.04" length="0.2"/></geometry></visual>
  </link>
  <link name="link_6">
    <visual><geometry><cylinder radius="0.04" length="0.2"/></geometry></visual>
  </link>
  <link name="flange">
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.66" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="1.0"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0.24 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="1.0"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.43 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="1.0"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/><child link="link_4"/>
    <origin xyz="0 -0.09 0.43" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="1.0"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/><child link="link_5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="1.0"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/><child link="link_6"/>
    <origin xyz="0 0 0.056" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="1.0"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link_6"/><child link="flange"/><origin xyz="0 0 0.02" rpy="0 0 0"/>
  </joint>
</robot>
