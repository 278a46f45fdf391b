<?xml version="1.0"?>
<!-- Test torso: a lift (prismatic) and a shoulder bar; one leaf chain ending in shoulder. -->
<robot name="test_torso">
  <material name="grey"><color rgba="0.3 0.3 0.3 1"/></material>
  <link name="torso_base">
    <inertial><mass value="5"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>
    <visual><origin xyz="0 0 0.2"/><geometry><box size="0.2 0.2 0.4"/></geometry><material name="grey"/></visual>
  </link>
  <link name="torso_lift">
    <inertial><mass value="2"/><inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial>
  </link>
  <link name="shoulder">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><box size="0.1 0.5 0.05"/></geometry><material name="grey"/></visual>
  </link>
  <joint name="lift_joint" type="prismatic">
    <parent link="torso_base"/><child link="torso_lift"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.3" effort="500" velocity="0.2"/>
  </joint>
  <joint name="shoulder_joint" type="fixed">
    <parent link="torso_lift"/><child link="shoulder"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
  </joint>
</robot>
