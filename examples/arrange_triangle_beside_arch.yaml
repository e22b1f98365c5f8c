# Another relation between other objects: the triangle put above the arch's flat side,
# turned by -60 degrees, 11 mm from it (the report's relation is the triangle beside the
# half circle). (A first try, 5 mm from the arch inside its notch, was seen as one blob
# with the arch after placing: the look afterwards could not confirm it.) Run it with
#   kiel-drake run arrange --scenario examples/arrange_triangle_beside_arch.yaml
#   kiel-drake evaluate arrange --scenario examples/arrange_triangle_beside_arch.yaml --trials 20
# Fields: kiel_drake/behaviors/arrange/scene.py. Lists replace the defaults whole.
relations:
- name: triangle_beside_arch
  grasped: triangle_block
  target: arch
  # the triangle's frame 97.5 mm above the arch's centre, turned by -60 degrees
  relative: [0.0, 0.0975, -1.0471975511965976]
  placement: beside
  demonstration: {target: [0.64, 0.0, 0.3], grasped_start: [0.5, -0.13, -0.8]}

# Two or three of the distractors (the mirrored triangle among them when drawn), anywhere
# in a slightly smaller area.
random:
  distractors: [mirrored_triangle, l_bracket, disc_distractor]
  count: [2, 3]
  x: [0.42, 0.78]
  y: [-0.19, 0.19]
