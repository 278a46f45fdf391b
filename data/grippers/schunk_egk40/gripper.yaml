# Written by `graspkit gripper init`; check it with `graspkit gripper check`.
# URDF pkg://airo_models/grippers/schunk_egk40_magneto/schunk_egk40_magneto.urdf, hand subtree under 'base_link' (8 links)
# measured: pads 'left_magneto_finger' and 'right_magneto_finger'; drive ['right_finger_mount_joint', 'left_finger_mount_joint']; closing right_finger_mount_joint +0 -> -0.05, left_finger_mount_joint -0 -> +0.05
# measured: opening 74.0 mm (open) .. -26.0 mm (closed) over 21 rows; pad middle moves 0.0 mm along the approach
# measured: the pads overlap by 26.0 mm when closed; the range starts at 0
# measured: TCP at the pad middle when open, [0.0, 0.0, 0.118] m in 'base_link'; approach [0.0, 0.0002, 1.0], closing [1.0, 0.0, 0.0]
# measured: box model covering the hand over the table: {'max_open_length': 0.073955, 'finger_length': 0.055006, 'y_thickness': 0.028198, 'x_thickness': 0.02504, 'root_z_width': 0.09111, 'point_sample_dense': 0.01, 'max_decomposition_hulls': 16, 'open_check_margin': 0.01, 'root_x_width': 0.159955, 'root_y_thickness': 0.068023, 'finger_extension': 0.006895}
# from the URDF: 10 N per driven joint (<limit effort>) = 10 N at the jaws; URDF efforts are often not the rated grip force: edit drive.force if the datasheet says otherwise
# from the URDF: 0.1 m/s per driven joint (<limit velocity>) = 100 mm/s per pad
# guessed: the 2 driven joints move together (one motor, as in most parallel grippers; the simulator couples them); set drive.coupled: false for independently driven jaws
# measured: the box model covers 100.0 % of the collision hulls (points 4 mm apart) over the 21 table rows (worst: 'right_magneto_finger', 0.0 mm outside)
version: 2
name: schunk_egk40
urdf: pkg://airo_models/grippers/schunk_egk40_magneto/schunk_egk40_magneto.urdf
root_link: base_link
axes:
  approach: [0.0, 0.000229367, 0.999999974]
  closing: [1.0, 0.0, 0.0]
drive:
  joints: [right_finger_mount_joint, left_finger_mount_joint]
  mimics: []
  force: 10.0
  speed: 0.1
  units: N
  jaw_force: 10.0
  jaw_speed: 0.1
  coupled: true
pads: [left_magneto_finger, right_magneto_finger]
kinematics:
  q:
  - [0.0, 0.0]
  - [-0.0025, 0.0025]
  - [-0.005, 0.005]
  - [-0.0075, 0.0075]
  - [-0.01, 0.01]
  - [-0.0125, 0.0125]
  - [-0.015, 0.015]
  - [-0.0175, 0.0175]
  - [-0.02, 0.02]
  - [-0.0225, 0.0225]
  - [-0.025, 0.025]
  - [-0.0275, 0.0275]
  - [-0.03, 0.03]
  - [-0.0325, 0.0325]
  - [-0.035, 0.035]
  - [-0.0375, 0.0375]
  - [-0.04, 0.04]
  - [-0.0425, 0.0425]
  - [-0.045, 0.045]
  - [-0.0475, 0.0475]
  - [-0.05, 0.05]
  opening: [0.0739554, 0.0689554, 0.0639554, 0.0589554, 0.0539554, 0.0489554, 0.0439554, 0.0389554, 0.0339554, 0.0289554,
    0.0239554, 0.0189554, 0.0139554, 0.0089554, 0.0039554, -0.0010446, -0.0060446, -0.0110446, -0.0160446, -0.0210446, -0.0260446]
  tcp:
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
  - [2.23e-05, 1.71e-05, 0.118]
opening_range: [0.0, 0.073955]
tcp:
  xyz: [2.23e-05, 1.71e-05, 0.118]
  rpy: [-0.000229367, 0.0, 0.0]
box_model: {max_open_length: 0.073955, finger_length: 0.055006, y_thickness: 0.028198, x_thickness: 0.02504, root_z_width: 0.09111,
  point_sample_dense: 0.01, max_decomposition_hulls: 16, open_check_margin: 0.01, root_x_width: 0.159955, root_y_thickness: 0.068023,
  finger_extension: 0.006895}
