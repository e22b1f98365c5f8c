# A layout with an obstacle on the way in (issue #14): the hand starts at the right, the
# goal stands left of the middle, and a bottle stands 10 cm ahead of the start, 1 cm beside
# the straight line from the start to the goal, where the camera (70 mm above the tool)
# sees it only with the low look. Feasible on the true geometry (OMPL RRT-Connect). The
# earlier version of this file put the bottle where the hand at the pre-goal touched it.
# Layered over models/scenarios/fridge.yaml:
#   kiel-drake run fridge --scenario examples/fridge_blocked_far.yaml
goal: {kind: goal_can, position: [0.87, 0.05], hint: [0.85, 0.05]}
obstacles:
- {kind: can, position: [0.82, 0.22]}
- {kind: bottle, position: [0.66, -0.06]}
start: [0.56, -0.10, 0.375]
