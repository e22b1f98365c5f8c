# Chapter 1/2 scene: the RX90, a table in reach and a fixed overhead camera.
# The overhead camera: 512x512, optical axis perpendicular to the table, 1.1 m above it;
# focal length 940 px sees about 0.6 m x 0.6 m of the table (the report's 12 mm lens on a
# 2/3-inch sensor). Image u runs along world +x, v along world -y.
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
- name: overhead
  width: 512
  height: 512
  focal: !FocalLength {x: 940.0, y: 940.0}
  clipping_near: 0.1
  clipping_far: 3.0
  z_near: 0.2
  z_far: 2.5
  fps: 10.0
  renderer_name: vtk
  renderer_class: !RenderEngineVtkParams {}
  background: {rgba: [0.1, 0.1, 0.1, 1.0]}
  X_PB:
    translation: [0.6, 0.0, 1.1]
    rotation: !Rpy {deg: [180.0, 0.0, 0.0]}
# 2 ms: at 4 ms a block creeps twice as far in the grasp (0.15 vs 0.07 mm per pick and
# place), which the calibration by robot placements and the relation errors feel.
time_step: 0.002
# The flat objects stand on point-contact feet (kiel_drake/robot/station.py), which SAP
# regularises as near rigid; at 0.5 they sink 0.012 mm (0.1 mm at Drake's default 1.0).
sap_near_rigid_threshold: 0.5
# Rigid hydroelastic finger plates (kiel_drake/robot/station.py, _set_finger_contact): a
# held part costs 2.4 times a free-motion step instead of 5 times, the same figures.
finger_contact: rigid
table_height: 0.0
q0: [0.0, -0.3, 2.1, 0.0, 1.3, 0.0]
objects: []
