# Calibration for reconstruction (report 4.3 item 1): a sheet with a regular dot pattern on
# the floor plane (z = 0), the hand pointing straight down above it; the same eye-in-hand
# camera as in fridge.yaml (rendered 832x832, reduced 2x and distorted by GreyCamera).
# The camera backs off the sheet in 10 steps of 50 mm.
directives:
- add_directives:
    file: package://kiel_drake/scenes/rx90_with_gripper.dmd.yaml
- add_model:
    name: dot_sheet
    file: package://kiel_drake/scenes/dot_sheet.sdf
- add_weld:
    parent: world
    child: dot_sheet::sheet
    X_PC:
      translation: [0.60, 0.0, 0.0]
cameras:
- name: hand
  width: 832
  height: 832
  focal: !FocalLength {x: 417.02, y: 417.02}
  clipping_near: 0.01
  clipping_far: 3.0
  z_near: 0.02
  z_far: 2.5
  fps: 10.0
  renderer_name: vtk
  renderer_class: !RenderEngineVtkParams {}
  background: {rgba: [0.25, 0.25, 0.27, 1.0]}
  X_PB:
    base_frame: gripper::gripper_body
    translation: [-0.07, 0.0, 0.105]
    rotation: !Rpy {deg: [0.0, 0.0, -90.0]}
time_step: 0.002
table_height: 0.0
q0: [0.0, 0.2, 1.9, 0.0, -0.5, 0.0]
gripper_opening0: 0.08
objects: []
