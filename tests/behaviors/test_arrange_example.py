"""The example scenario (the triangle below the arch: another relation between other objects)
runs closed loop: demonstrated, learned from images and restored on a random scene."""

from pathlib import Path

from kiel_drake.behaviors import arrange

EXAMPLE = Path(__file__).parents[2] / "examples" / "arrange_triangle_beside_arch.yaml"


def test_the_example_relation_is_learned_and_restored(arrange_knowledge_dir):
    scenario = arrange.load_arrange_scenario(EXAMPLE, ["calibration.by_robot=false"])
    # the same objects and station as the default scene: its models and calibration
    # (tests/conftest.py) are loaded; the relation is demonstrated and learned here
    said = []
    prepared = arrange.prepare(scenario, arrange_knowledge_dir, log=said.append)
    assert said[0].startswith("models and calibration loaded from")
    demo = prepared.demonstrations["triangle_beside_arch"]
    assert (demo.relation.grasped, demo.relation.target) == ("triangle_block", "arch")
    rel = scenario.relation("triangle_beside_arch")
    loop = arrange.ArrangeLoop(scenario, prepared.knowledge)
    placed = arrange.random_scene(scenario, rel, 1)
    result = loop.run(placed, rel, seed=1)
    assert "restoring (triangle_block, R, arch)" in result.message
    assert result.picked == "triangle_block" and not result.distractor_picked
    assert result.ok, result.reason
    assert result.declared_success  # the camera saw the relation restored
    assert result.position_error_mm < 4.0 and result.rotation_error_deg < 2.0
