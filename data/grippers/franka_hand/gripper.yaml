# Franka Emika hand, taken as the subtree under `panda_hand` of the installed pybullet package's
# franka_panda/panda.urdf (resolved at run time, never copied into this repository).
#
# Geometry measured from the package's meshes with trimesh (panda_hand frame, metres):
#   - finger joints at z = 0.0584; finger mesh (collision/finger.obj) spans z 0 .. 0.0538 above
#     its joint, so the fingertip is at z = 0.1122;
#   - the contact pad (inner face, y ~ 0 in the finger frame) spans finger z 0.0362 .. 0.0537,
#     i.e. hand z 0.0946 .. 0.1121, 0.0176 long and 0.0176 wide (finger width 0.0195); the
#     finger is 0.0143 .. 0.0202 thick along the closing axis over the pad;
#   - the palm (collision/hand.obj) spans z -0.0259 .. 0.066, 0.204 along the closing axis (y)
#     and 0.063 across it (x).
# Grasp frame: the fingers close along the hand's y axis, so x_grasp = y_hand, z_grasp = z_hand,
# y_grasp = z x x = -x_hand: a yaw of +90 deg. Its origin is the pad middle, z = 0.1034.
#
# Box model: finger boxes = the pads (finger_length 0.018, x_thickness 0.02, y_thickness 0.02);
# everything behind the pads is treated as palm: the palm box reaches from the back of the pads
# (z 0.0944) down to the back of the hand (root_z_width 0.121). This is conservative between the
# fingers (the real palm face is at z 0.066); it is NOT conservative beside the jaws: the real
# palm is 0.204 wide along the closing axis and 0.063 across, the box model's palm
# max_open_length + 2 x_thickness = 0.12 and y_thickness = 0.02. Objects reaching more than
# 3.7 cm behind the TCP beside the jaws are not seen by the box model; the simulator catches them.
name: franka_hand
urdf: pybullet_data://franka_panda/panda.urdf
root_link: panda_hand
fingers:
  # Each finger joint q (0 .. 0.04) moves one pad q away from the centre: opening = q1 + q2.
  # panda_finger_joint2 mimics panda_finger_joint1 in the URDF.
  joints:
    - {name: panda_finger_joint1, gain: 1.0}
    - {name: panda_finger_joint2, gain: 1.0}
  opening_offset: 0.0
  opening_range: [0.0, 0.08]
tcp:
  xyz: [0.0, 0.0, 0.1034]
  rpy: [0.0, 0.0, 1.5707963267948966]
box_model:
  max_open_length: 0.08
  finger_length: 0.018
  y_thickness: 0.02
  x_thickness: 0.02
  root_z_width: 0.121
  point_sample_dense: 0.01
  max_decomposition_hulls: 16
  open_check_margin: 0.01
actuation:
  max_finger_force: 70.0   # N per finger: the Franka Hand's rated continuous grasping force
  speed: 0.05              # m/s per finger: the Franka Hand's rated finger speed
