# Arranging flat objects by demonstration (report chapter 1): the behaviour's part of the
# scenario. The station (robot, table, overhead camera) comes from table.yaml; a file of your
# own may override any field here and under `station:` (lists are replaced whole). Every
# field is documented in kiel_drake/behaviors/arrange/scene.py. Lengths in m, angles in rad.

# Every object that may lie on the table. Models are modelled from an image of each lying
# alone at `modelling_spot` (§1.4.3); distractors are never modelled and never picked.
# Grey levels: the light wood of most objects, the darker half circle (the nut put on it is
# seen inside it, §1.6 z offset).
objects:
- {name: triangle_block, shape: triangle_block, grey: 0.9003, role: model}
- {name: half_circle_block, shape: half_circle_block, grey: 0.6014, role: model}
- {name: arch, shape: arch, grey: 0.9003, role: model}
- {name: screw_nut, shape: screw_nut, grey: 0.9003, role: model}
- {name: mirrored_triangle, shape: mirrored_triangle, grey: 0.9003, role: distractor}
- {name: l_bracket, shape: l_bracket, grey: 0.9003, role: distractor}
- {name: disc_distractor, shape: disc_distractor, grey: 0.9003, role: distractor}
modelling_spot: [0.6, 0.0, 0.0]

# The relations the scripted operator demonstrates (standing in for the control panel).
relations:
# The report's Fig. 4: the triangle beside the half circle, two corners meeting: its 37°
# corner 4 mm from the right end of the half circle's flat edge, its long leg continuing
# that edge (turned by pi).
- name: beside
  grasped: triangle_block
  target: half_circle_block
  relative: [0.10233333333333333, -0.03908647129035934, 3.141592653589793]
  placement: beside
  demonstration: {target: [0.62, 0.08, 0.35], grasped_start: [0.5, -0.14, 1.9]}
# The screw nut put on the half circle (the z offset of §1.6), in the middle of its largest
# inscribed circle (22.5 mm above the flat edge), turned by 0.4 rad.
- name: on_top
  grasped: screw_nut
  target: half_circle_block
  relative: [0.0, 0.00340140682897256, 0.4]
  placement: on_top
  demonstration: {target: [0.66, 0.05, -0.6], grasped_start: [0.5, -0.12, 0.3]}

# Fixed scenes for `run` (empty: each relation on the random scene of --seed).
scenes: []

# The random scenes: the relation's two objects and all three distractors, anywhere in view.
random:
  distractors: [mirrored_triangle, l_bracket, disc_distractor]
  count: [3, 3]
  x: [0.40, 0.80]
  y: [-0.20, 0.20]
  yaw: [-3.141592653589793, 3.141592653589793]
  clearance: 0.045
  margin: 0.03

# The robot places the block at nine known poses, then stacks it on four risers.
calibration:
  outline: [[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]]
  height: 0.015
  grey: 0.9003
  positions:
  - [0.46, -0.16, -1.4]
  - [0.60, -0.16, -1.05]
  - [0.74, -0.16, -0.7]
  - [0.46, 0.0, -0.35]
  - [0.60, 0.0, 0.0]
  - [0.74, 0.0, 0.35]
  - [0.46, 0.16, 0.7]
  - [0.60, 0.16, 1.05]
  - [0.74, 0.16, 1.4]
  risers: [[0.46, -0.19], [0.75, -0.19], [0.75, 0.19], [0.46, 0.19]]
  riser_radius: 0.045
  riser_grey: 0.6
  start: [0.6, 0.0, 0.0]
  by_robot: true

gripper:
  grasp_height: 0.013
  opening: 0.075
  max_width: 0.07
  clearance: 0.003
  # The arm's moves at twice the base durations (kiel_drake/robot/motion.py), the operator's
  # demonstration too: a pick and place takes 8.9 s instead of 14.7 s, and
  # `evaluate arrange --trials 20` restored as accurately (see the README).
  speed: 2.0

# Perfect camera (try --faults drop=0.05,saltpepper=0.03 ...).
camera_faults: {}
