# A layout with an obstacle near the way in (kept for the navigation issue #14): the bottle
# stands 14 cm from the start and 3.4 cm beside the straight line from the start to the
# pre-goal. Before the package (commit 15fd488, `BLOCKED_LAYOUTS["far"]`) the report's field
# kept 19.5 mm clearance here but was caught in a local minimum (9 virtual repellers, path
# 2.3x the straight line, goal not reached in 30 s). Layered over models/scenarios/fridge.yaml:
#   kiel-drake run fridge --scenario examples/fridge_blocked_far.yaml
goal: {kind: goal_can, position: [0.87, 0.10], hint: [0.85, 0.10]}
obstacles:
- {kind: can, position: [0.80, -0.20]}
- {kind: bottle, position: [0.71, 0.04]}
start: [0.56, 0.0, 0.375]
