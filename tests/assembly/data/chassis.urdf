<?xml version="1.0"?>
<!-- Test chassis: a box body with two driven wheels and a top plate where the torso attaches. -->
<robot name="test_chassis">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="chassis_body">
    <inertial><mass value="10"/><inertia ixx="0.2" ixy="0" ixz="0" iyy="0.3" iyz="0" izz="0.4"/></inertial>
    <visual><geometry><box size="0.6 0.4 0.2"/></geometry><material name="grey"/></visual>
    <collision><geometry><box size="0.6 0.4 0.2"/></geometry></collision>
  </link>
  <link name="left_wheel">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><cylinder radius="0.1" length="0.05"/></geometry><material name="grey"/></visual>
    <collision><geometry><cylinder radius="0.1" length="0.05"/></geometry></collision>
  </link>
  <link name="right_wheel">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><cylinder radius="0.1" length="0.05"/></geometry><material name="grey"/></visual>
    <collision><geometry><cylinder radius="0.1" length="0.05"/></geometry></collision>
  </link>
  <link name="top_plate"/>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="chassis_body"/><child link="left_wheel"/>
    <origin xyz="0 0.225 -0.05" rpy="-1.5707963 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="chassis_body"/><child link="right_wheel"/>
    <origin xyz="0 -0.225 -0.05" rpy="-1.5707963 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="top_plate_joint" type="fixed">
    <parent link="chassis_body"/><child link="top_plate"/>
    <origin xyz="0.05 0 0.1" rpy="0 0 0.2"/>
  </joint>
  <transmission name="left_wheel_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="left_wheel_joint"><hardwareInterface>VelocityJointInterface</hardwareInterface></joint>
    <actuator name="left_wheel_motor"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="left_wheel"><mu1>1.0</mu1></gazebo>
  <gazebo reference="left_wheel_joint"><implicitSpringDamper>1</implicitSpringDamper></gazebo>
</robot>
