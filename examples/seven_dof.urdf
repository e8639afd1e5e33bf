<?xml version="1.0"?>
<!-- flexarm's spatial example: a 7-DoF arm in the layout of the common 7-axis collaborative
     arms (joint axes alternating z, y, z, y, z, y, z; 0.15 m base, 0.2 m shoulder, 0.40 m upper
     arm, 0.38 m forearm, a 0.2 m wrist and flange), 0.35-3.7 kg per link.  The upper arm (link3)
     and the forearm (link5) are aluminium tubes, 60 mm outer and 52 mm inner diameter, each
     with its joint's motor housing at its base; their <flexarm:beam> element gives the section
     and the material.  Every <inertial> is the whole link (motor and tube) as solid or hollow
     cylinders; the elbow and the wrist are slightly offset and the fifth and seventh joints
     turned, so that no two frames are trivially aligned.  Written for flexarm's tests
     (tests/test_spatial.py): flexarm.spatial.urdf.import_spatial_urdf reads it. -->
<robot name="seven-dof" xmlns:flexarm="https://flexarm.readthedocs.io/urdf">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.017375" iyy="0.017375" izz="0.016" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.00864865 0.122162" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0176717792793" iyy="0.0176743693694" izz="0.00638240990991" ixy="0" ixz="0" iyz="-0.000389189189189"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0 0.015 0.03" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.00450666666667" iyy="0.00468" izz="0.00450666666667" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link3">
    <flexarm:beam shape="tube" outer_diameter="0.06" inner_diameter="0.052"
                  material="aluminium" poisson="0.33" modes="2" torsion_modes="1"/>
    <inertial>
      <origin xyz="0.0029714 0 0.0875423" rpy="0 0 0"/>
      <mass value="2.56096351935"/>
      <inertia ixx="0.0267151875184" iyy="0.0267932904062" izz="0.00340024214104" ixy="0" ixz="-0.00134811728768" iyz="0"/>
    </inertial>
  </link>
  <link name="link4">
    <inertial>
      <origin xyz="0 0.012 0.03" rpy="0 0 0"/>
      <mass value="2.4"/>
      <inertia ixx="0.003815" iyy="0.00363" izz="0.003815" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link5">
    <flexarm:beam shape="tube" outer_diameter="0.06" inner_diameter="0.052"
                  material="aluminium" poisson="0.33" modes="2" torsion_modes="1"/>
    <inertial>
      <origin xyz="0 0.00187868 0.0963604" rpy="0 0 0"/>
      <mass value="1.92226335139"/>
      <inertia ixx="0.0205279676747" iyy="0.0205108736719" izz="0.0020862375237" ixy="0" ixz="0" iyz="-0.000559395490389"/>
    </inertial>
  </link>
  <link name="link6">
    <inertial>
      <origin xyz="0 -0.008 0.04" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00166333333333" iyy="0.00162" izz="0.00166333333333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.00056" iyy="0.00056" izz="0.00064" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="tool0">
    <inertial>
      <origin xyz="0.01 0 0.025" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.000151666666667" iyy="0.000151666666667" izz="0.0001575" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" velocity="1.71" effort="320"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" velocity="1.71" effort="320"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" velocity="1.75" effort="176"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.02 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" velocity="2.27" effort="176"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.06" rpy="0 0 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.97" upper="2.97" velocity="2.44" effort="110"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0.01 0.38" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.09" upper="2.09" velocity="3.14" effort="40"/>
  </joint>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0 0.08" rpy="0.2 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05" upper="3.05" velocity="3.14" effort="40"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="link7"/>
    <child link="tool0"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
</robot>
