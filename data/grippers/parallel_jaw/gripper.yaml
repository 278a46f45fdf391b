# Project-made parallel-jaw gripper: primitive boxes that are exactly the box model below
# (see parallel_jaw.urdf). The box values are the GripperCollisionCfg defaults.
name: parallel_jaw
urdf: parallel_jaw.urdf
root_link: palm
fingers:
  # Each joint moves one finger outward from the centre; the right one mimics the left.
  # opening = opening_offset + sum(gain * q) = q_left + q_right.
  joints:
    - {name: left_finger_joint, gain: 1.0}
    - {name: right_finger_joint, gain: 1.0}
  opening_offset: 0.0
  opening_range: [0.0, 0.1]
# Root link (palm, origin on its back face) -> grasp frame: x = closing axis, z = approach,
# origin midway between the pads at the middle of their length (root_z_width + finger_length/2).
tcp:
  xyz: [0.0, 0.0, 0.12]
  rpy: [0.0, 0.0, 0.0]
box_model:
  max_open_length: 0.1
  finger_length: 0.08
  y_thickness: 0.03
  x_thickness: 0.01
  root_z_width: 0.08
  point_sample_dense: 0.01
  max_decomposition_hulls: 16
  open_check_margin: 0.01
actuation:
  max_finger_force: 60.0   # N per finger (URDF joint effort)
  speed: 0.1               # m/s per finger (URDF joint velocity)
