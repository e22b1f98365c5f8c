# A scenario of your own for `kiel-drake run boundary --scenario examples/boundary_bracket.yaml`:
# scenes the defaults do not have. Everything not given here comes from
# models/scenarios/boundary.yaml and table.yaml (the `scenes` list is replaced whole).
scenes:
# An L bracket (not convex: the combined rules mould its inner corner), turned by 60 degrees,
# in the view's upper left quarter, away from the camera's nadir.
- name: bracket
  rule: combined
  selection: {x: [0.41, 0.57], y: [0.03, 0.19]}
  objects:
  - {name: l_bracket, shape: l_bracket, pose: [0.49, 0.11, 1.05]}
# A disc and a bar with a 15 mm gap: the length rule bridges it (their convex hull). The bar
# is given by its vertices, not by a library shape.
- name: disc_and_bar
  rule: length
  selection: {x: [0.59, 0.76], y: [-0.16, -0.02]}
  objects:
  - {name: disc, shape: disc_distractor, pose: [0.65, -0.09, 0.0],
     color: [0.62, 0.6, 0.56, 1.0]}
  - name: bar
    outline: [[-0.015, -0.04], [0.015, -0.04], [0.015, 0.04], [-0.015, 0.04]]
    pose: [0.71, -0.09, 0.0]
