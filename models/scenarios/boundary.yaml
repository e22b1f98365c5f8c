# Moving along object boundaries found by a snake (report chapter 2): the behaviour's part of
# the scenario. The station (robot, table, overhead camera) comes from table.yaml; a file of
# your own may override any field here and under `station:` (lists are replaced whole).
# Lengths in m, angles in rad.

# The scenes `kiel-drake run boundary` goes through, in order.
scenes:
# The arch of Fig. 9/10: not convex; the combined rules (§2.4) mould its notch.
- name: arch
  rule: combined
  selection: {x: [0.48, 0.72], y: [-0.12, 0.12]}
  objects:
  - {name: arch, shape: arch, pose: [0.60, 0.0, 0.25]}
# Three objects with gaps (half circle - nut and half circle - triangle 22 mm): the
# length rule (§2.3.1) bridges them and gives the outer contour (their convex hull).
- name: assembly
  rule: length
  selection: {x: [0.46, 0.76], y: [-0.15, 0.16]}
  objects:
  - {name: half_circle_block, shape: half_circle_block, pose: [0.56, 0.05, 0.0],
     color: [0.62, 0.6, 0.56, 1.0]}
  - {name: screw_nut, shape: screw_nut, pose: [0.640, 0.05, 0.3]}
  - {name: triangle_block, shape: triangle_block, pose: [0.60, -0.025, 0.2]}

# The grey camera: small grey-level fluctuations (§2.3), no impulse noise.
camera:
  noise_std: 2.0
  salt_pepper: 0.0

snake:
  iterations_per_update: 40
  period: 0.1
  start_spacing: 5.0
  threshold: 20.0
  max_hits: 25

# The tool (the closed finger tips) 10 mm above the boundary, 40 mm/s.
follower:
  height: 0.010
  speed: 0.04
  spacing: 0.004

# The plane calibration: the block put at nine known poses; the homography of its top face.
calibration:
  outline: [[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]]
  height: 0.015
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

# Random scenes for `kiel-drake evaluate boundary`: 1-3 library objects, the first one's
# centre in x, y; each further one 10-25 mm from its nearest neighbour; the selection
# rectangle 30 mm round them. One object: the combined rule; several: the length rule.
random:
  shapes: [arch, triangle_block, half_circle_block, screw_nut, l_bracket]
  count: [1, 3]
  rule: combined
  x: [0.50, 0.70]
  y: [-0.12, 0.12]
  yaw: [-3.141592653589793, 3.141592653589793]
  gap: [0.010, 0.025]
  margin: 0.03
  color: [0.92, 0.9, 0.85, 1.0]

# The table station at a 4 ms step instead of table.yaml's 2 ms: nothing is grasped here
# (2 ms keeps a block from creeping in the gripper in chapter 1), and the arm's gains are
# stable at 4 ms. Measured on `evaluate boundary --trials 10`: every seed's tool path rms
# and max within 0.05 mm of the 2 ms run, 77 s against 128 s.
station:
  time_step: 0.004
