<?xml version="1.0"?>
<!-- The source paper's three-link arm (examples/paper.toml) as a URDF: two steel links
     (1 m, 0.05 x 0.05 m, 19.625 kg, thin-rod inertia) and a flexible aluminium strip
     (1 m, 0.05 m high x 0.005 m wide) in the horizontal plane, joints about z.
     flexarm import-urdf examples/paper_arm.urdf with link3 flexible gives the paper's arm;
     the <flexarm:beam> element carries what URDF cannot say (section, material, modes). -->
<robot name="paper-3link" xmlns:flexarm="https://flexarm.readthedocs.io/urdf">
  <link name="base_link"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0"/>
      <mass value="19.625"/>
      <inertia ixx="0" iyy="1.6354166666666667" izz="1.6354166666666667" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0"/>
      <mass value="19.625"/>
      <inertia ixx="0" iyy="1.6354166666666667" izz="1.6354166666666667" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link3">
    <flexarm:beam shape="rectangle" height="0.05" width="0.005" E="71e9" density="2710"
                  modes="2" damping_ratio="0.005"/>
    <inertial>
      <origin xyz="0.5 0 0"/>
      <mass value="0.6775"/>
      <inertia ixx="0" iyy="0.05645833333333333" izz="0.05645833333333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="tool0"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" velocity="1.5707963267948966" effort="60"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" velocity="1.5707963267948966" effort="30"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" velocity="1.5707963267948966" effort="5"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link3"/>
    <child link="tool0"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
