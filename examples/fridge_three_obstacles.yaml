# A refrigerator with three obstacles (issue #13): a can on the left, the bottle on the
# right and a milk carton behind the goal on the left; the goal can stands off-centre and the
# hand starts off-centre too. Layered over models/scenarios/fridge.yaml:
#   kiel-drake run fridge --scenario examples/fridge_three_obstacles.yaml
# Lengths in m, angles in rad.
goal: {kind: goal_can, position: [0.87, 0.03], hint: [0.85, 0.05]}
obstacles:
- {kind: can, position: [0.78, 0.20]}
- {kind: bottle, position: [0.80, -0.13]}
- {kind: carton, position: [0.98, 0.15], yaw: 0.5}
start: [0.56, -0.05, 0.38]
