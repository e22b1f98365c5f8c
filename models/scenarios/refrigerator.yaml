# Chapter 4 station (report Fig. 25): the RX90 in front of an open refrigerator cabinet.
# The objects on its shelf (goal and obstacles) are not here: the behaviour's scenario
# (fridge.yaml) says which stand where, and adds them as free bodies.
# The eye-in-hand camera "hand" is fastened to the gripper 70 mm off the tool axis (above it
# when the hand points into the refrigerator), looking along the tool axis: a wide-angle lens
# (75 deg field of view on its 320x320 output, focal 208.51 px; the renderer draws 832x832 at
# twice that focal length: GreyCamera averages it down 2x (anti-aliasing) to 416x416 and
# cuts the distorted 320x320 image from it, filled to the corners; barrel distortion
# k1 = -0.3, k2 = 0.1). The shelf top is at z = 0.30 m, the cabinet's open front at x = 0.62 m.
directives:
- add_directives:
    file: package://kiel_drake/scenes/rx90_with_gripper.dmd.yaml
- add_model:
    name: fridge
    file: package://kiel_drake/scenes/fridge.sdf
- add_weld:
    parent: world
    child: fridge::cabinet
    X_PC:
      translation: [0.62, 0.0, 0.30]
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
# 4 ms: half the cost of 2 ms (as on main since the speed merge, which measured at 4 vs
# 2 ms: goal error 0.52 vs 0.48 mm, clearance 23.2 vs 24.2 mm, the can lifted 29.7 mm).
time_step: 0.004
table_height: 0.0
q0: [0.0, 0.2, 1.9, 0.0, -0.5, 0.0]
gripper_opening0: 0.08
objects: []
