"""The recognition benchmark (report §1.4) on images rendered by Drake's overhead camera.

Scenes of the report's objects (triangle block, half-circle block, arch, screw spanner,
screw nut) and four distractors (mirrored triangle, L bracket, disc, rectangle) at random
positions, rotations and scales (±15 %) are built as station scenarios and rendered by the
512×512 chapter-1 camera (VTK) as the arrangement renders it (``camera_supersample`` of the
arrange scenario: drawn 2× larger and averaged down); the model library comes from one
rendered image of each model lying alone. The measurement itself is
:func:`kiel_drake.benchmarks.recognition.run`; the synthetic chiral set
(:func:`kiel_drake.benchmarks.recognition.chiral_rows`) follows.

Ground truth (for measuring only) is the projection of each object's top-face centre of area
through the scenario's camera (:func:`kiel_drake.robot.station.project_to_overhead_image`).
The camera looks straight down, so the on-screen rotation of an object equals its yaw on the
table.
"""

from __future__ import annotations

import numpy as np
from tqdm import tqdm

from kiel_drake.benchmarks import recognition as core
from kiel_drake.benchmarks.recognition import GroundTruth

__all__ = ["render_benchmark", "run", "print_rows"]

MODELS = ["triangle_block", "half_circle_block", "arch", "screw_spanner", "screw_nut"]
DISTRACTORS = ["mirrored_triangle", "l_bracket", "disc_distractor", "rectangle_distractor"]
HEIGHT = 0.015


def _snapshot(objects, supersample: int):
    from kiel_drake.behaviors.arrange import overhead_scenario, overhead_snapshot

    scenario = overhead_scenario(None, objects)
    return overhead_snapshot(scenario, supersample=supersample), scenario


def render_benchmark(n_scenes: int = 40, seed: int = 0, supersample: int | None = None):
    """Rendered (image, truths) scenes and model images for :func:`core.run`; the camera
    rendered ``supersample`` times larger and averaged down (None: as the arrange
    scenario's default)."""
    if supersample is None:
        from kiel_drake.behaviors.arrange.scenario import ArrangeScenario

        supersample = ArrangeScenario.camera_supersample
    from kiel_drake.robot.station import SceneObject, project_to_overhead_image
    from kiel_drake.vision.shapes import SHAPES

    def obj(name, shape, pose, scale=1.0):
        return SceneObject(name=name, shape=shape, pose=list(pose), scale=scale, height=HEIGHT)

    model_images = {}
    for name in MODELS:
        image, _ = _snapshot([obj(name, name, (0.6, 0.0, 0.0))], supersample)
        model_images[name] = image
    rng = np.random.default_rng(seed)
    scenes = []
    for k in tqdm(range(n_scenes), desc="rendering scenes (Drake)", leave=False):
        placed: list[tuple[str, tuple[float, float, float], float]] = []
        for name in MODELS + DISTRACTORS:
            radius = float(np.linalg.norm(SHAPES[name], axis=1).max())
            for _ in range(500):
                scale = float(rng.uniform(0.85, 1.15))
                pose = (float(rng.uniform(0.36, 0.84)), float(rng.uniform(-0.24, 0.24)),
                        float(rng.uniform(-np.pi, np.pi)))
                r = radius * scale
                if abs(pose[0] - 0.6) > 0.29 - r or abs(pose[1]) > 0.29 - r:
                    continue
                if all(np.hypot(pose[0] - p[0], pose[1] - p[1]) > r + rr + 0.01
                       for _, p, rr in placed):
                    placed.append((name, pose, r))
                    break
        objects = [obj(f"{name}_{k}", name, pose,
                       scale=r / float(np.linalg.norm(SHAPES[name], axis=1).max()))
                   for name, pose, r in placed]
        image, scenario = _snapshot(objects, supersample)
        truths = [GroundTruth(o.shape, tuple(project_to_overhead_image(
                                  scenario, o.pose[:2], HEIGHT)[0]),
                              float(np.arctan2(np.sin(o.pose[2]), np.cos(o.pose[2]))), o.scale)
                  for o in objects]
        scenes.append((image, truths))
    return scenes, model_images


def run(seed: int = 0, n_scenes: int = 40, chiral: bool = True) -> list[dict]:
    """Render the scenes and measure (rows as :func:`core.run` returns them), then, with
    ``chiral``, the synthetic chiral set (:func:`core.chiral_rows`, no Drake)."""
    scenes, model_images = render_benchmark(n_scenes, seed)
    rows = core.run(images=scenes, model_images=model_images, chiral=False)
    rows = [{**r, "note": f"{r['note']} (Drake-rendered)" if r.get("note") else
             "Drake-rendered"} for r in rows]
    if chiral:
        rows += [{**r, "note": f"{r['note']} (synthetic)"} for r in core.chiral_rows(seed=seed)]
    return rows


def print_rows(rows: list[dict]) -> None:
    core.print_rows(rows)
