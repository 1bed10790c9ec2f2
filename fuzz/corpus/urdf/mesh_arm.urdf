<robot name="mesh_arm">
  <link name="base"><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision></link>
  <link name="upper"><collision><origin xyz="0 0 0.15"/><geometry><mesh filename="cube.stl" scale="1 1 2"/></geometry></collision></link>
  <link name="tip"><collision><geometry><cylinder radius="0.03" length="0.1"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="upper"/><origin xyz="0 0 0.05"/><axis xyz="0 0 1"/><limit lower="-1.5" upper="1.5" velocity="2" effort="10"/></joint>
  <joint name="j2" type="prismatic"><parent link="upper"/><child link="tip"/><origin xyz="0 0 0.3"/><axis xyz="1 0 0"/><limit lower="0" upper="0.1" velocity="0.5" effort="10"/></joint>
</robot>
