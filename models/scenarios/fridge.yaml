# Navigation into a refrigerator (report chapter 4, Fig. 25): the behaviour's part of the
# scenario. The station (RX90, open cabinet, eye-in-hand camera) comes from
# refrigerator.yaml; a file of your own may override any field here and under `station:`
# (kiel-drake run fridge --scenario mine.yaml --set goal.position=[0.85,0.02]).
# Lengths in m, angles in rad, masses in kg, colours RGBA in 0..1.

# The lower shelf of the cabinet (models/scenes/fridge.sdf welded at x = 0.62, z = 0.30).
shelf: {front: 0.62, depth: 0.44, width: 0.70, top: 0.30, height: 0.42}

# Kinds of objects: a cylinder or a box, with a printed checker label (grey-level corners
# for SUSAN). `pool` bodies of each kind are built into the loop; a scene uses as many as it
# needs, the others are parked behind the robot. `mass` is an obstacle's (heavy: it stands
# firm when brushed); the goal's mass is goal.mass. `contact_resolution`: the hydroelastic
# mesh of the collision geometry, fine for the goal (the fingers grasp it), coarse for the
# obstacles (they only stand on the shelf: 18 % less CPU per episode, measured).
kinds:
- name: goal_can
  shape: cylinder
  radius: 0.03
  height: 0.12
  mass: 2.0
  colour: [0.35, 0.55, 0.90, 1.0]
  label_dark: [0.05, 0.05, 0.05, 1.0]
  label_bright: [0.97, 0.97, 0.95, 1.0]
  label: [0.025, 0.095]
  contact_resolution: 0.02
  pool: 1
- name: can
  shape: cylinder
  radius: 0.03
  height: 0.12
  mass: 2.0
  colour: [0.92, 0.78, 0.20, 1.0]
  label_dark: [0.05, 0.05, 0.05, 1.0]
  label_bright: [0.97, 0.97, 0.95, 1.0]
  label: [0.025, 0.095]
  contact_resolution: 0.04
  pool: 2
- name: bottle
  shape: cylinder
  radius: 0.033
  height: 0.17
  neck: [0.013, 0.08]
  mass: 2.0
  colour: [0.30, 0.62, 0.30, 1.0]
  label_dark: [0.05, 0.05, 0.05, 1.0]
  label_bright: [0.95, 0.92, 0.75, 1.0]
  label: [0.04, 0.13]
  contact_resolution: 0.04
  pool: 1
- name: carton
  shape: box
  size: [0.07, 0.05]
  height: 0.15
  mass: 2.0
  colour: [0.85, 0.35, 0.30, 1.0]
  label_dark: [0.05, 0.05, 0.05, 1.0]
  label_bright: [0.97, 0.97, 0.95, 1.0]
  label: [0.03, 0.12]
  contact_resolution: 0.04
  pool: 1

# The object to fetch (the middle can of Fig. 25) and where it stands (ground truth: where
# the scene puts it). The task names it — the goal_can standing nearest `hint`, about 86 cm
# in, in the middle — and with `source: camera` the loop finds its position in the
# reconstructed points (Fig. 26); `source: given` hands the loop `position` (the report's
# known goal). The tool centre point grasps it 75 mm above the shelf.
goal: {kind: goal_can, position: [0.86, 0.0], yaw: 0.0, mass: 0.15, grasp_height: 0.075,
       source: camera, hint: [0.86, 0.0]}

# The obstacles of Fig. 25: a can on the left and a bottle on the right.
obstacles:
- {kind: can, position: [0.80, 0.15], yaw: 0.0}
- {kind: bottle, position: [0.79, -0.15], yaw: 0.0}

# Start of the tool centre point, the hand pointing into the refrigerator (+x).
start: [0.56, 0.0, 0.375]

navigation:
  clearance: 0.07
  inaccuracy: 0.01
  approach: 0.12
  step_length: 0.01
  goal_tolerance: 0.008
  approach_step: 0.004
  grip_opening: 0.04
  lift: 0.03
  lift_step: 0.0005
  goal_radius: 0.10
  max_time: 30.0
  max_wall: 0.0
  noise_std: 1.0
  reach_tolerance: 0.01
  # The repairs of issue #14 (false: the report's field as printed); see the schema.
  repairs: true
  circulation: 1.5
  hand_length: 0.20
  hand_clearance: 0.055
  merge_distance: 0.02
  guard_distance: 0.06
  max_holds: 40
  max_path: 1.2
  arrive_tolerance: 0.012
  final_zone: 0.04
  min_support: 2
  support_radius: 0.03
  sense_every: 0.08
  max_sensing: 3
  sense_near: 0.19
  low_look: 0.06
  low_retreat: 0.05
  near_step: 0.025

# Random layouts of `kiel-drake evaluate fridge` (generator `flanking`: an obstacle on each
# side in front of the goal, flanking the way in; `blocked`: one within 3 cm of the line from
# the start to the goal; `cluttered`: three or more; `--layouts NAME` chooses one).
layouts:
  generator: flanking
  goal_x: [0.84, 0.88]
  goal_y: [-0.04, 0.04]
  left_kind: can
  right_kind: bottle
  front: [0.02, 0.08]
  side: [0.155, 0.21]
  start_x: 0.56
  start_y: [-0.10, 0.10]
  start_dz: [0.0, 0.03]
  blocked_start_y: [0.14, 0.20]
  blocked_x: [0.66, 0.72]
  blocked_offset: 0.03
  blocked_kinds: [bottle, can, carton]
  extra: [1, 2]
  extra_kinds: [can, carton]
  max_draws: 40

# Where unused pool bodies wait, held still, behind the robot (the next 0.25 m along -y).
parking: [-0.9, 0.6, 0.0]
