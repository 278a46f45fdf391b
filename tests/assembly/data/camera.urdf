<?xml version="1.0"?>
<!-- Test camera: a housing and an optical frame (z forward, x right, y down). -->
<robot name="test_camera">
  <link name="camera_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <visual><geometry><box size="0.02 0.08 0.02"/></geometry></visual>
    <collision><geometry><box size="0.02 0.08 0.02"/></geometry></collision>
  </link>
  <link name="optical_frame"/>
  <joint name="optical_joint" type="fixed">
    <parent link="camera_link"/><child link="optical_frame"/>
    <origin xyz="0.01 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
</robot>
