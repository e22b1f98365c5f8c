# Learning a gripper trajectory from stereo images: the screw spanner (report chapter 3,
# §3.6). The behaviour's part of the scenario; the station (robot, table, stereo cameras)
# comes from spanner.yaml. A file of your own may override any field here and under
# `station:` (see examples/spanner_moved.yaml). Poses: screw axis x, y on the table (m) and
# the handle's direction angle_deg about the vertical before the turn (degrees).
demonstration:
  # The operator turns the handle in `steps` steps of `step_deg` (a quarter circle).
  pose: {x: 0.55, y: 0.0, angle_deg: -45.0}
  steps: 30
  step_deg: 3.0
  # Smoothing of the learned structure: spline (a smoothing spline per coordinate, also
  # smooths the end nodes), taubin (lambda|mu: keeps the circle's size) or report (§3.5.3,
  # eps1 = 0, eps2 = 0.5: shrinks the circle); the last two with smoothing_passes passes.
  smoothing: spline
  smoothing_passes: 5
application:
  # `kiel-drake run spanner` applies the learned trajectory at each of these poses.
  poses:
  - {x: 0.52, y: 0.05, angle_deg: -30.0}
  step: 0.006           # largest commanded step per attractor update (m)
  period: 0.1           # tracker and attractor period = the cameras' frame period (s)
  stall_updates: 15     # give a node up after this many updates without progress
  timeout: 20.0         # simulated seconds after the hand-over
  grasp_durations: [2.0, 1.0, 0.5, 0.3]  # to above the handle, down, close, settle (s)
  handover_time: 4.0    # the attractor takes over at this time (s)
  seed_jitter: 0.01     # run --seed N > 0: poses moved by up to this (m) ...
  seed_jitter_deg: 5.0  # ... and turned by up to this (degrees)
calibration:
  # Empty x, y, z: the box around the reference point's arcs at every pose above, plus the
  # margin; empty yaw_deg: the gripper's yaw range along the arcs plus yaw_margin_deg.
  x: []
  y: []
  z: []
  margin: 0.03
  yaw_deg: []
  yaw_margin_deg: 10.0
  grid: [5, 5, 3]
  opening: 0.03
  hold_out_every: 4
obstacle:
  # Fig. 22b: the free gripper executes the trajectory placed as at `pose` (null: the first
  # application pose; the spanner is not in that scene) past a box where the gripper body
  # would reach `overlap` (m) into it at node `blocked_node`.
  enabled: true
  pose: null
  blocked_node: 15
  overlap: 0.006
  opening: 0.03
evaluation:
  # `kiel-drake evaluate spanner`: uniform random spanner poses in these ranges.
  x: [0.45, 0.62]
  y: [-0.04, 0.06]
  angle_deg: [-60.0, -20.0]
