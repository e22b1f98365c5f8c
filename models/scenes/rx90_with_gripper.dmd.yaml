# The RX90 with its base frame at the world origin and the parallel-jaw gripper on the flange.
directives:
- add_model:
    name: rx90
    file: package://kiel_drake/rx90/rx90.urdf
- add_weld:
    parent: world
    child: rx90::base_link
- add_model:
    name: gripper
    file: package://kiel_drake/rx90/gripper.urdf
- add_weld:
    parent: rx90::link6
    child: gripper::gripper_body
