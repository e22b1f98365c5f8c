"""Figures of chapter 1: the demonstration (Fig. 3/4: objects, the gripper hull, the
difference image) and the application (Fig. 5: before and after), drawn with OpenCV on the
images the camera took in the episodes that ran, written atomically (:mod:`kiel_drake.io`).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from kiel_drake.behaviors.arrange.calibration import recognise_image, recognise_stacked_image
from kiel_drake.behaviors.arrange.demonstration import Demonstration
from kiel_drake.behaviors.arrange.episode import ArrangeResult
from kiel_drake.io import write_png
from kiel_drake.vision.recognition import ModelLibrary, Recognition

__all__ = ["draw_scene", "demonstration_figures", "result_figures"]


def draw_scene(image: np.ndarray, recognitions: list[Recognition],
               hull: np.ndarray | None = None) -> np.ndarray:
    """Overhead image with contours, recognised labels and the gripper hull drawn (BGR)."""
    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    labelled: list[np.ndarray] = []
    for r in recognitions:
        colour = (60, 200, 60) if r.accepted else (60, 60, 220)
        cv2.polylines(canvas, [np.round(r.object.polygon).astype(np.int32)], True, colour, 1)
        label = r.model if r.accepted else "?"
        u, v = (int(c) for c in r.centroid)
        if any(np.hypot(u - a, v - b) < 12 for a, b in labelled):  # one on top of another
            v = int(r.object.polygon[:, 1].max()) + 12
        labelled.append(np.array([u, v]))
        cv2.putText(canvas, label, (u - 30, v), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1)
    if hull is not None and len(hull) >= 3:
        cv2.polylines(canvas, [np.round(hull).astype(np.int32)], True, (0, 200, 255), 1)
    return canvas


def demonstration_figures(out: Path, demo: Demonstration, library: ModelLibrary) -> list[Path]:
    """Fig. 3/4 of a demonstration: before with the hull, the difference image, after."""
    out = Path(out)
    files = [write_png(out / f"demo_{demo.name}_before.png", draw_scene(
        demo.before, recognise_image(demo.before, library), demo.hull))]
    if len(demo.closing_images) >= 2:
        files.append(write_png(out / f"demo_{demo.name}_difference.png",
                               cv2.absdiff(demo.closing_images[0], demo.closing_images[1])))
    files.append(write_png(out / f"demo_{demo.name}_after.png",
                           draw_scene(demo.after, demo.recognitions_after)))
    return files


def result_figures(out: Path, result: ArrangeResult, library: ModelLibrary) -> list[Path]:
    """Fig. 5 of an application trial: before (the recognitions it acted on) and after."""
    out = Path(out)
    recognitions = result.arrangement.recognitions if result.arrangement else []
    record = result.grasp_record
    hull = record.hull.hull if record is not None and record.hull is not None else None
    stem = f"application_{result.relation}_{result.scene or f'seed{result.seed}'}"
    return [write_png(out / f"{stem}_before.png", draw_scene(result.before, recognitions)),
            write_png(out / f"{stem}_after.png", draw_scene(
                result.after, recognise_stacked_image(result.after, library), hull))]
