# The spanner moved: demonstrated 6.4 cm away from the default pose and turned by 25 deg,
# then applied at three poses across the workspace (5-12 cm and 5-35 deg from the
# demonstration). Layered over models/scenarios/spanner_task.yaml:
#   kiel-drake run spanner --scenario examples/spanner_moved.yaml
# Poses: screw axis x, y on the table (m), handle direction angle_deg before the turn. The
# calibration volume follows (the box around all four quarter circles plus the margin).
demonstration:
  pose: {x: 0.50, y: 0.04, angle_deg: -20.0}
application:
  poses:
  - {x: 0.60, y: -0.02, angle_deg: -55.0}
  - {x: 0.46, y: 0.00, angle_deg: -40.0}
  - {x: 0.55, y: 0.05, angle_deg: -15.0}
