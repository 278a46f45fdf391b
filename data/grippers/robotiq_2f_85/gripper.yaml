# Written by `graspkit gripper init`; check it with `graspkit gripper check`.
# URDF pkg://airo_models/grippers/robotiq_2f_85/urdf/robotiq_2f_85.urdf, hand subtree under 'base_link' (12 links)
# measured: pads 'left_inner_finger_pad' and 'right_inner_finger_pad'; drive ['finger_joint'] with mimics ['left_inner_finger_joint', 'left_inner_knuckle_joint', 'right_inner_finger_joint', 'right_inner_knuckle_joint', 'right_outer_knuckle_joint']; closing finger_joint +0 -> +0.8
# measured: opening 86.0 mm (open) .. 1.5 mm (closed) over 21 rows; pad middle moves 14.1 mm along the approach
# measured: TCP at the pad middle when open, [0.0, 0.0, 0.1303] m in 'base_link'; approach [0.0, 0.0, 1.0], closing [1.0, 0.0008, 0.0]
# measured: box model covering the hand over the table: {'max_open_length': 0.086011, 'finger_length': 0.0375, 'y_thickness': 0.029585, 'x_thickness': 0.032964, 'root_z_width': 0.114314, 'point_sample_dense': 0.01, 'max_decomposition_hulls': 16, 'open_check_margin': 0.01, 'root_x_width': 0.14843, 'root_y_thickness': 0.075, 'finger_extension': 0.0}
# guessed: the URDF effort (1000 N m) gives 9.47e+03 N at the jaws, not a real limit; using 100 N (edit drive.force if the datasheet says otherwise)
# from the URDF: 2 rad/s per driven joint (<limit velocity>) = 211 mm/s per pad
# measured: the box model covers 100.0 % of the collision hulls (points 4 mm apart) over the 21 table rows (worst: 'right_inner_knuckle', 0.7 mm outside)
version: 2
name: robotiq_2f_85
urdf: pkg://airo_models/grippers/robotiq_2f_85/urdf/robotiq_2f_85.urdf
root_link: base_link
axes:
  approach: [0.0, 0.0, 1.0]
  closing: [0.999999683, 0.000796327, 0.0]
drive:
  joints: [finger_joint]
  mimics: [left_inner_finger_joint, left_inner_knuckle_joint, right_inner_finger_joint, right_inner_knuckle_joint, right_outer_knuckle_joint]
  force: 10.562535
  speed: 2.0
  units: N m
  jaw_force: 100.0
  jaw_speed: 0.211251
pads: [left_inner_finger_pad, right_inner_finger_pad]
kinematics:
  q:
  - [0.0]
  - [0.04]
  - [0.08]
  - [0.12]
  - [0.16]
  - [0.2]
  - [0.24]
  - [0.28]
  - [0.32]
  - [0.36]
  - [0.4]
  - [0.44]
  - [0.48]
  - [0.52]
  - [0.56]
  - [0.6]
  - [0.64]
  - [0.68]
  - [0.72]
  - [0.76]
  - [0.8]
  opening: [0.0860115, 0.0825123, 0.0788983, 0.0751755, 0.0713496, 0.067427, 0.0634137, 0.0593163, 0.0551413, 0.0508954, 0.0465853,
    0.042218, 0.0378005, 0.0333398, 0.0288431, 0.0243175, 0.0197703, 0.0152088, 0.0106402, 0.0060719, 0.0015112]
  tcp:
  - [0.0, 0.0, 0.130324]
  - [0.0, 0.0, 0.1317932]
  - [0.0, 0.0, 0.1331913]
  - [0.0, 0.0, 0.134516]
  - [0.0, 0.0, 0.1357651]
  - [0.0, 0.0, 0.1369368]
  - [0.0, 0.0, 0.1380292]
  - [0.0, 0.0, 0.1390404]
  - [0.0, 0.0, 0.1399688]
  - [0.0, 0.0, 0.1408131]
  - [0.0, 0.0, 0.1415718]
  - [0.0, 0.0, 0.1422436]
  - [0.0, 0.0, 0.1428277]
  - [0.0, 0.0, 0.1433229]
  - [0.0, 0.0, 0.1437286]
  - [0.0, 0.0, 0.144044]
  - [0.0, 0.0, 0.1442687]
  - [0.0, 0.0, 0.1444022]
  - [0.0, 0.0, 0.1444445]
  - [0.0, 0.0, 0.1443954]
  - [0.0, 0.0, 0.144255]
opening_range: [0.001512, 0.086011]
tcp:
  xyz: [0.0, 0.0, 0.130324]
  rpy: [0.0, 0.0, 0.000796327]
box_model: {max_open_length: 0.086011, finger_length: 0.0375, y_thickness: 0.029585, x_thickness: 0.032964, root_z_width: 0.114314,
  point_sample_dense: 0.01, max_decomposition_hulls: 16, open_check_margin: 0.01, root_x_width: 0.14843, root_y_thickness: 0.075,
  finger_extension: 0.0}
