<?xml version="1.0" encoding="utf-8"?>
<!--
  Project-made 6-DoF floating mount (used as the `arm` component by sim_eval).
  Joint order: prismatic x, y, z, then revolute about x, y, z. Every joint origin is the identity,
  so at joint values q = (x, y, z, r, p, w) the flange pose in the mount_base frame is
  Trans(x, y, z) @ Rx(r) @ Ry(p) @ Rz(w). The gripper attaches to `flange`.
  The intermediate links carry small inertias only so that physics engines accept them.
-->
<robot name="floating_6dof">
  <link name="mount_base"/>
  <link name="mount_x_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="mount_y_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="mount_z_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="mount_roll_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="mount_pitch_link">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>
  <link name="flange">
    <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
  </link>

  <joint name="mount_x_joint" type="prismatic">
    <parent link="mount_base"/><child link="mount_x_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-2.0" upper="2.0" effort="2000" velocity="2.0"/>
  </joint>
  <joint name="mount_y_joint" type="prismatic">
    <parent link="mount_x_link"/><child link="mount_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="2000" velocity="2.0"/>
  </joint>
  <joint name="mount_z_joint" type="prismatic">
    <parent link="mount_y_link"/><child link="mount_z_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="2000" velocity="2.0"/>
  </joint>
  <joint name="mount_roll_joint" type="revolute">
    <parent link="mount_z_link"/><child link="mount_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="200" velocity="6.0"/>
  </joint>
  <joint name="mount_pitch_joint" type="revolute">
    <parent link="mount_roll_link"/><child link="mount_pitch_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="200" velocity="6.0"/>
  </joint>
  <joint name="mount_yaw_joint" type="revolute">
    <parent link="mount_pitch_link"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="200" velocity="6.0"/>
  </joint>
</robot>
