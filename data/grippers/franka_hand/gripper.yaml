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
# y_grasp = z x x = -x_hand: a yaw of +90 deg. Its origin is the middle of the fingers' inner
# faces as they stick out of the palm: z = (0.066 + 0.1122) / 2 = 0.0891.
#
# Box model: finger boxes = the fingers beyond the palm face (finger_length 0.0462: z 0.066 ..
# 0.1122; x_thickness 0.02, y_thickness 0.02); palm box = the hand body (root_z_width 0.0919:
# z -0.0259 .. 0.066) with the real palm footprint (root_x_width 0.204 along the closing axis,
# root_y_thickness 0.063 across it), which docs/design.md's palm (max_open_length + 2 x_thickness by
# y_thickness) would under-cover.  Measured with bench_sim.py against the earlier pad-only
# model (fingers 0.018 long at TCP z 0.1034, narrow palm): top-1 success 0.88 -> 1.0 and top-10
# precision 0.93 -> 0.99 over the 29 benchmark objects, with no collision_at_start left.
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
  xyz: [0.0, 0.0, 0.0891]
  rpy: [0.0, 0.0, 1.5707963267948966]
# Grasp files (dataset h5/JSON `transforms`, exports, `graspkit label`) store the hand base the way
# ACRONYM, GraspGen and Contact-GraspNet store a Franka grasp: z = approach, x = closing axis
# (fingertips at x = +-0.04 at the full opening), origin at the flange, so their files and ours
# mean the same pose. That is panda_hand turned +90 deg about z (the TCP's turn), at its origin.
file_frame:
  convention: acronym
  xyz: [0.0, 0.0, 0.0]
  rpy: [0.0, 0.0, 1.5707963267948966]
  gripper_type: panda          # ACRONYM's gripper/type for this hand
  configuration: [0.04]        # ACRONYM's gripper/configuration: the finger joint at the full opening
box_model:
  max_open_length: 0.08
  finger_length: 0.0462
  y_thickness: 0.02
  x_thickness: 0.02
  root_z_width: 0.0919
  point_sample_dense: 0.01
  max_decomposition_hulls: 16
  open_check_margin: 0.01
  root_x_width: 0.204
  root_y_thickness: 0.063
actuation:
  max_finger_force: 70.0   # N per finger: the Franka Hand's rated continuous grasping force
  speed: 0.05              # m/s per finger: the Franka Hand's rated finger speed
