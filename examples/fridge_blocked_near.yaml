# A layout with an obstacle on the way in (kept for the navigation issue #14): the bottle
# stands 13 cm from the start and 1.5 cm beside the straight line from the start to the
# pre-goal. Before the package (commit 15fd488, `BLOCKED_LAYOUTS["near"]`, the bottle then
# at x = 0.65, 3 mm over the shelf's front edge, which this scenario refuses) the report's
# field collided here (clearance -24 mm). Layered over models/scenarios/fridge.yaml:
#   kiel-drake run fridge --scenario examples/fridge_blocked_near.yaml
goal: {kind: goal_can, position: [0.86, -0.03], hint: [0.85, 0.0]}
obstacles:
- {kind: can, position: [0.80, 0.21]}
- {kind: bottle, position: [0.655, 0.09]}
start: [0.56, 0.18, 0.375]
