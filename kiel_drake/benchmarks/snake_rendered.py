"""The chapter-2 snake benchmark on images rendered by Drake's overhead camera (§2.3–2.4).

The scenes of the boundary behaviour's default scenario (the arch of Fig. 9/10 with the
combined rules, the three-object assembly with the length rule; clean and with 1 % salt
and pepper) are rendered in its closed loop (:class:`kiel_drake.behaviors.boundary.
BoundaryLoop`, the snake only, no following); the snake is measured on the frame the
loop's Snake system worked on, from the same initial points (the user's selection mapped
through the plane calibration), against the true boundary projected into the image, and
scikit-image's Kass snake is run from the same points. Then come the synthetic rows of
:mod:`kiel_drake.benchmarks.snake`.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np

from kiel_drake.behaviors.boundary import calibrate_plane, load_boundary_scenario, run_scenes
from kiel_drake.benchmarks import snake as core

__all__ = ["run"]


def run(seed: int = 0, log: Callable[[str], None] = print) -> list[dict]:
    """Rows: per rendered scene the report's rule and the Kass snake, then the synthetic
    rows (``seed``: their noise; the rendered scenes use the scenario's camera noise)."""
    scenario = load_boundary_scenario()
    calibration, _ = calibrate_plane(scenario, log=log)
    rows = []
    for salt_pepper in (0.0, 0.01):
        noisy = copy.deepcopy(scenario)
        noisy.camera.salt_pepper = salt_pepper
        for result in run_scenes(noisy, calibration, follow=False, log=lambda _: None):
            label = f"rendered {result.scene}" + (" s&p1%" if salt_pepper else "")
            target = "mean<=1 H<=3" if result.rule == "combined" else "mean<=1.5 (hull)"
            start = result.initial_points
            gap = float(np.min(np.linalg.norm(start[:, None] - result.truth_px[None], axis=2)))
            rows.append({**core.run_on_image(result.image, result.truth_px, start, result.rule,
                                             label, target, threshold=scenario.snake.threshold,
                                             max_hits=scenario.snake.max_hits),
                         "start_gap_px": round(gap, 1)})
            rows.append(core.run_on_image(result.image, result.truth_px, start, "kass", label))
    return rows + [{**r, "scene": f"synthetic {r['scene']}"} for r in core.run(seed=seed)]
