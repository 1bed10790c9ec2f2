<?xml version="1.0"?>
<!-- sera built-in model: ROBOTIS Manipulator-H (6 DoF), written for sera from the kinematic
     facts in the ROBOTIS description (manipulator_h.xacro, master 36397f8): the same joint
     origins, axes and position limits, so FK equals the ROBOTIS URDF for the six arm joints.
     Collision: one cuboid per link, the minimum-volume box of that link's mesh (trimesh
     bounding_box_oriented on the STL x 0.001); for link3 and link4 the box is tilted about y
     (0.162 and -0.110 rad), elsewhere it is the mesh AABB. The cuboid faces are the planar
     faces the SERA paper places proximity sensors on.
     Velocity limits: the DYNAMIXEL PRO no-load speeds of the actuators (datasheets),
     effort: their continuous torque. Visual meshes (mm, scale 0.001) are ROBOTIS' STLs
     (Apache-2.0, LICENSE.ROBOTIS). -->
<robot name="manipulator_h">
  <link name="world"/>
  <joint name="world_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="world"/>
    <child link="link1"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.00023 0 0.06223" rpy="0 0 0"/>
      <mass value="0.85644"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/link_1.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision name="link1_box">
      <origin xyz="0 0 0.063" rpy="0 0 0"/>
      <geometry><box size="0.054 0.054 0.126"/></geometry>
    </collision>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.126" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.570796327" upper="1.570796327" velocity="3.47" effort="44.7"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0 0.0008 0.03183" rpy="0 0 0"/>
      <mass value="0.94658"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/link_2.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision name="link2_box">
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.06 0.138 0.06"/></geometry>
    </collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0.069 0.033" rpy="0 0 0"/>
    <axis xyz="0 1.0 0"/>
    <limit lower="-1.570796327" upper="1.570796327" velocity="3.47" effort="44.7"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.01768 -0.06881 0.20524" rpy="0 0 0"/>
      <mass value="1.3026"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/link_3.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision name="link3_box">
      <origin xyz="0.00023399118725574963 -0.069 0.14101030929650907" rpy="0 0.16217260394587033 0"/>
      <geometry><box size="0.09206527056946967 0.14400000000000002 0.3253949291777733"/></geometry>
    </collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.03 -0.0115 0.264" rpy="0 0 0"/>
    <axis xyz="0 1.0 0"/>
    <limit lower="-1.570796327" upper="1.570796327" velocity="3.49" effort="25.3"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.12475 -0.05716 0.02979" rpy="0 0 0"/>
      <mass value="1.15977"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/link_4.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision name="link4_box">
      <origin xyz="0.10028191777398746 -0.0575 0.02630599019641957" rpy="0 -0.10980572769730938 0"/>
      <geometry><box size="0.25211753875432125 0.12000000000000001 0.07731292151078771"/></geometry>
    </collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.195 -0.0575 0.03" rpy="0 0 0"/>
    <axis xyz="1.0 0 0"/>
    <limit lower="-1.570796327" upper="1.570796327" velocity="3.49" effort="25.3"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.05642 -0.00217 2e-05" rpy="0 0 0"/>
      <mass value="0.44688"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/link_5.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision name="link5_box">
      <origin xyz="0.041 0 -0.00025" rpy="0 0 0"/>
      <geometry><box size="0.086 0.09 0.0485"/></geometry>
    </collision>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.063 0.045 0" rpy="0 0 0"/>
    <axis xyz="0 1.0 0"/>
    <limit lower="-1.570796327" upper="1.570796327" velocity="3.42" effort="5.1"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0.06831 -0.04457 0" rpy="0 0 0"/>
      <mass value="0.43273"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/link_6.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision name="link6_box">
      <origin xyz="0.05275847053527832 -0.045 0" rpy="0 0 0"/>
      <geometry><box size="0.14048305892944335 0.096 0.042"/></geometry>
    </collision>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link6"/>
    <child link="end_link"/>
    <origin xyz="0.123 -0.045 0" rpy="0 0 0"/>
    <axis xyz="1.0 0 0"/>
    <limit lower="-1.570796327" upper="1.570796327" velocity="3.42" effort="5.1"/>
  </joint>
  <link name="end_link">
    <inertial>
      <origin xyz="0.00337 0 0" rpy="0 0 0"/>
      <mass value="0.01919"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/end_link.stl" scale="0.001 0.001 0.001"/></geometry>
    </visual>
    <collision name="end_link_box">
      <origin xyz="0.00575 0 0" rpy="0 0 0"/>
      <geometry><box size="0.0115 0.048 0.042"/></geometry>
    </collision>
  </link>
</robot>
