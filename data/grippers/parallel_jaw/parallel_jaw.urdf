<?xml version="1.0" encoding="utf-8"?>
<!--
  Project-made parallel-jaw gripper built from boxes that are exactly the graspkit box model
  (DESIGN.md "Gripper box model") with the GripperCollisionCfg defaults:
    max_open_length 0.10, finger_length 0.08, y_thickness 0.03, x_thickness 0.01,
    root_z_width 0.08.
  Frames: `palm` origin on the palm's back face (where a flange mounts), x = closing axis,
  z = approach. The grasp frame (`tcp`) is at z = root_z_width + finger_length / 2 = 0.12.
  Fingers: each prismatic joint value q moves one finger outward from the centre, so the jaw
  opening (distance between the inner finger faces) is q_left + q_right = 2 q; the right finger
  mimics the left. At opening q the inner faces are at x = -q and +q in the tcp frame; the box
  model at open_length o puts them at +-(o + open_check_margin) / 2.
-->
<robot name="parallel_jaw">
  <material name="pj_grey"><color rgba="0.55 0.55 0.6 1"/></material>
  <material name="pj_pad"><color rgba="0.2 0.2 0.25 1"/></material>

  <link name="palm">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.4"/>
      <!-- solid box 0.12 x 0.03 x 0.08 m -->
      <inertia ixx="2.433e-4" ixy="0" ixz="0" iyy="6.933e-4" iyz="0" izz="5.1e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><box size="0.12 0.03 0.08"/></geometry>
      <material name="pj_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><box size="0.12 0.03 0.08"/></geometry>
    </collision>
  </link>

  <link name="left_finger">
    <inertial>
      <origin xyz="-0.005 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <!-- solid box 0.01 x 0.03 x 0.08 m -->
      <inertia ixx="3.042e-5" ixy="0" ixz="0" iyy="2.708e-5" iyz="0" izz="4.167e-6"/>
    </inertial>
    <visual>
      <origin xyz="-0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.08"/></geometry>
      <material name="pj_pad"/>
    </visual>
    <collision>
      <origin xyz="-0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.08"/></geometry>
    </collision>
  </link>

  <link name="right_finger">
    <inertial>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="3.042e-5" ixy="0" ixz="0" iyy="2.708e-5" iyz="0" izz="4.167e-6"/>
    </inertial>
    <visual>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.08"/></geometry>
      <material name="pj_pad"/>
    </visual>
    <collision>
      <origin xyz="0.005 0 0" rpy="0 0 0"/>
      <geometry><box size="0.01 0.03 0.08"/></geometry>
    </collision>
  </link>

  <!-- The grasp frame: midway between the finger pads, at the middle of their length. -->
  <link name="tcp"/>

  <joint name="left_finger_joint" type="prismatic">
    <parent link="palm"/><child link="left_finger"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.0" upper="0.05" effort="60" velocity="0.1"/>
  </joint>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="palm"/><child link="right_finger"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0" upper="0.05" effort="60" velocity="0.1"/>
    <mimic joint="left_finger_joint" multiplier="1.0" offset="0.0"/>
  </joint>
  <joint name="tcp_joint" type="fixed">
    <parent link="palm"/><child link="tcp"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>
</robot>
