# Chapter 3 station (report §3.6): the RX90, the table and a fixed stereo pair looking down
# on the spanner's workspace. The spanner (models/scenes/spanner.sdf) is not part of the
# station: the behaviour puts it where its scenario says (models/scenarios/spanner_task.yaml).
# Stereo cameras: 512x512, focal 1150 px, 1.1 m above the table at x = 0.95 m, y = -0.18 m
# and y = +0.22 m (baseline 0.40 m along world y), each looking at (0.60, 0.02, 0.10); image
# u runs along world +x. They see the top faces of the finger plates (gripper pointing
# down) over about x in [0.40, 0.80] m, y in [-0.18, 0.22] m.
directives:
- add_directives:
    file: package://kiel_drake/scenes/rx90_with_gripper.dmd.yaml
- add_model:
    name: table
    file: package://kiel_drake/scenes/table.sdf
- add_weld:
    parent: world
    child: table::table_top
    X_PC:
      translation: [0.62, 0.0, 0.0]
cameras:
- name: left
  width: 512
  height: 512
  focal: !FocalLength {x: 1150.0, y: 1150.0}
  clipping_near: 0.1
  clipping_far: 3.0
  z_near: 0.2
  z_far: 2.5
  fps: 10.0
  renderer_name: vtk
  renderer_class: !RenderEngineVtkParams {}
  background: {rgba: [0.1, 0.1, 0.1, 1.0]}
  X_PB:
    translation: [0.95, -0.18, 1.1]
    rotation: !Rpy {deg: [-160.3950419, -10.08340284, 86.43161013]}
- name: right
  width: 512
  height: 512
  focal: !FocalLength {x: 1150.0, y: 1150.0}
  clipping_near: 0.1
  clipping_far: 3.0
  z_near: 0.2
  z_far: 2.5
  fps: 10.0
  renderer_name: vtk
  renderer_class: !RenderEngineVtkParams {}
  background: {rgba: [0.1, 0.1, 0.1, 1.0]}
  X_PB:
    translation: [0.95, 0.22, 1.1]
    rotation: !Rpy {deg: [-160.3950419, 10.08340284, 93.56838987]}
# 4 ms: half the cost of 2 ms; measured at 4 vs 2 ms: path deviation 1.811 vs 1.798 mm, screw
# turned 91.46 vs 91.45 deg; obstacle run: closest approach 6.96 vs 7.63 mm.
time_step: 0.004
table_height: 0.0
q0: [0.0, -0.3, 2.1, 0.0, 1.3, 0.0]
gripper_opening0: 0.06
objects: []
