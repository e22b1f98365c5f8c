# Pick and place at given poses (the first closed loop, report §1.3): the behaviour's part
# of the scenario. The station (robot, table, overhead camera) comes from table.yaml; a
# file of your own may override any field here and under `station:`.
block:
  outline: [[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]]
  height: 0.02
  color: [0.95, 0.93, 0.88, 1.0]
# Random pick and place poses (x, y on the table in m, yaw in rad) for seeds.
poses:
  x: [0.45, 0.75]
  y: [-0.2, 0.2]
  yaw: [-3.141592653589793, 3.141592653589793]
  min_distance: 0.12
