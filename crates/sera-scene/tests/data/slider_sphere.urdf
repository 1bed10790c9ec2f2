<?xml version="1.0"?>
<!-- Test robot: a sphere of radius 0.05 on a prismatic joint along x, and a capsule link. -->
<robot name="slider_sphere">
  <link name="base"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/>
    <child link="ball"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/>
  </joint>
  <link name="ball">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
</robot>
