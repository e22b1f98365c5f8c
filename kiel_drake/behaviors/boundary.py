"""Behaviour 2: object boundary extraction by a snake, and moving along it (report chapter 2).

One closed-loop Diagram: overhead camera → GreyCamera (small grey-level fluctuations, or
salt-and-pepper noise) → Snake (§2.3–2.4, started on a rectangle the user selects on the
table, as the report's mouse clicks) → BoundaryFollower (§2.5) → station. Scenes: the arch
of Fig. 9/10 (not convex; the combined rules) and an assembly of three objects with gaps
(the length rule bridges them and gives the outer contour).

Ground truth (the objects' true outlines, the arm's true tool-tip path) is used only to
measure: the snake against the true boundary projected into the image, the tool path
against the true boundary raised by the set height.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import VectorLogSink

from kiel_drake.behaviors.arrange import (
    OBJECT_HEIGHT,
    _outline,
    _rotate,
    _scenario,
    _scene_object,
    build_models,
    calibrate_from_snapshots,
)
from kiel_drake.robot.kinematics import forward_kinematics
from kiel_drake.robot.station import build_station, project_to_overhead_image
from kiel_drake.systems.boundary import TIP_BELOW_TCP, BoundaryFollower
from kiel_drake.systems.camera import GreyCamera, ImageRecorder
from kiel_drake.systems.snake import Snake
from kiel_drake.vision.metrics import convex_hull_polygon, hausdorff, mean_distance
from kiel_drake.vision.plane import PlaneCalibration
from kiel_drake.vision.snake import combined_snake, snake

__all__ = ["BoundaryScene", "BoundaryResult", "scene", "run_episode", "cli_run", "SCENES"]

HEIGHT_ABOVE = 0.010


@dataclass
class BoundaryScene:
    """Objects on the table, the user's selection rectangle and the snake rule to use."""

    name: str
    objects: list  # SceneObject
    region: tuple[float, float, float, float]  # x0, x1, y0, y1 on the table (m)
    rule: str
    truth: np.ndarray  # the boundary to find, (N, 2) table m, for measuring only


def _placed(shape: str, pose) -> np.ndarray:
    return (_rotate(pose[2], _outline(shape).T)).T + np.asarray(pose[:2])


def scene(name: str) -> BoundaryScene:
    """``arch`` (Fig. 9/10) or ``assembly`` (three objects with about 20 mm gaps)."""
    if name == "arch":
        pose = (0.60, 0.0, 0.25)
        objects = [_scene_object("arch", "arch", pose)]
        return BoundaryScene(name, objects, (0.48, 0.72, -0.12, 0.12), "combined",
                             _placed("arch", pose))
    if name == "assembly":
        # gaps: half circle - nut 18 mm, half circle - triangle 22 mm
        placed = [("half_circle_block", (0.56, 0.05, 0.0)), ("screw_nut", (0.640, 0.05, 0.3)),
                  ("triangle_block", (0.60, -0.025, 0.2))]
        objects = [_scene_object(s, s, p) for s, p in placed]
        truth = convex_hull_polygon([_placed(s, p) for s, p in placed])
        return BoundaryScene(name, objects, (0.46, 0.76, -0.15, 0.16), "length", truth)
    raise ValueError(f"unknown boundary scene '{name}' (known: arch, assembly)")


SCENES = ("arch", "assembly")


def initial_points(region, calibration: PlaneCalibration, spacing_px: float = 5.0
                   ) -> np.ndarray:
    """Snake start: the user's table rectangle mapped into the image, a point every 5 px."""
    x0, x1, y0, y1 = region
    corners = calibration.table_to_image(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
    ring = np.vstack([corners, corners[:1]])
    points = []
    for a, b in zip(ring[:-1], ring[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing_px)))
        points += [a + (b - a) * k / n for k in range(n)]
    return np.array(points)


def _distance_to_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    a = polygon
    b = np.roll(polygon, -1, axis=0)
    ab = b - a
    t = np.clip(((points[:, None, :] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    closest = a + t[..., None] * ab
    return np.linalg.norm(points[:, None, :] - closest, axis=2).min(axis=1)


@dataclass
class BoundaryResult:
    scene: str
    rule: str
    found: bool
    message: str
    snake_mean_px: float
    snake_hausdorff_px: float
    path_rms_mm: float = float("nan")
    path_max_mm: float = float("nan")
    coverage_mm: float = float("nan")  # largest gap between the true boundary and the path
    image: np.ndarray | None = None
    contour: np.ndarray | None = None
    truth_px: np.ndarray | None = None
    tip_path: np.ndarray | None = None
    snapshots: list = field(default_factory=list)
    sim_time: float = 0.0
    wall_time: float = 0.0

    @property
    def ok(self) -> bool:
        mean_bound = 1.0 if self.rule == "combined" else 1.5
        snake_ok = self.found and self.snake_mean_px <= mean_bound and (
            self.rule != "combined" or self.snake_hausdorff_px <= 3.0)
        # The bounds; coverage_mm (the widest corner the path cuts) is reported too.
        path_ok = np.isnan(self.path_rms_mm) or (self.path_rms_mm <= 2.0
                                                 and self.path_max_mm <= 5.0)
        return bool(snake_ok and path_ok)


def run_episode(spec: BoundaryScene, calibration: PlaneCalibration, *, follow: bool = True,
                noise_std: float = 2.0, salt_pepper: float = 0.0, seed: int = 0,
                camera_size: int | None = None, meshcat=None) -> BoundaryResult:
    """Snake on the overhead image, then (``follow``) the arm runs round the boundary."""
    scenario = _scenario(camera_size, spec.objects)
    q0 = np.asarray(scenario.q0)
    start = initial_points(spec.region, calibration)
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(scenario, meshcat=meshcat))
    grey = builder.AddNamedSystem("grey", GreyCamera(noise_std=noise_std,
                                                     salt_pepper=salt_pepper, seed=seed))
    recorder = builder.AddNamedSystem("first_image", ImageRecorder([0.15]))
    snake_system = builder.AddNamedSystem("snake", Snake(
        start, rule=spec.rule, iterations_per_update=40, period=0.1))
    follower = builder.AddNamedSystem("boundary_follower", BoundaryFollower(
        calibration, q0, plane_z=scenario.table_height + OBJECT_HEIGHT, height=HEIGHT_ABOVE))
    logger = builder.AddNamedSystem("joint_log", VectorLogSink(12, 0.02))
    builder.Connect(station.GetOutputPort("overhead.rgba"), grey.get_input_port())
    builder.Connect(grey.get_output_port(), recorder.get_input_port())
    builder.Connect(grey.get_output_port(), snake_system.GetInputPort("grey_image"))
    builder.Connect(snake_system.GetOutputPort("contour"), follower.GetInputPort("contour"))
    builder.Connect(snake_system.GetOutputPort("converged"), follower.GetInputPort("converged"))
    builder.Connect(follower.GetOutputPort("rx90.position"), station.GetInputPort("rx90.position"))
    builder.Connect(follower.GetOutputPort("gripper.position"),
                    station.GetInputPort("gripper.position"))
    builder.Connect(station.GetOutputPort("rx90.state"), logger.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    f_context = follower.GetMyContextFromRoot(context)
    wall = time.perf_counter()
    status = follower.GetOutputPort("status").Eval(f_context)
    while status.phase == "wait" and context.get_time() < 30.0:
        simulator.AdvanceTo(context.get_time() + 0.5)
        status = follower.GetOutputPort("status").Eval(f_context)
        if not follow and status.phase != "wait":
            break
    snake_out = snake_system.GetOutputPort("contour").Eval(
        snake_system.GetMyContextFromRoot(context)).copy()
    image = recorder.get_output_port().Eval(recorder.GetMyContextFromRoot(context))[0][1]
    truth_px = project_to_overhead_image(scenario, spec.truth,
                                         scenario.table_height + OBJECT_HEIGHT)
    found = len(snake_out) >= 3
    result = BoundaryResult(
        spec.name, spec.rule, found, status.message or "no boundary found",
        mean_distance(snake_out, truth_px) if found else float("inf"),
        hausdorff(snake_out, truth_px) if found else float("inf"),
        image=image, contour=snake_out, truth_px=truth_px)
    if follow and status.phase == "follow":
        simulator.AdvanceTo(status.t0 + status.duration + 0.1)
        log = logger.FindLog(context)
        times, states = log.sample_times(), log.data().T
        during = (times >= status.start_follow) & (times <= status.end_follow)
        tips = np.array([(forward_kinematics(q[:6]).multiply(
            [0.0, 0.0, 0.09 + TIP_BELOW_TCP])) for q in states[during]])
        plane = scenario.table_height + OBJECT_HEIGHT + HEIGHT_ABOVE
        horizontal = _distance_to_polygon(tips[:, :2], spec.truth)
        error = np.hypot(horizontal, tips[:, 2] - plane) * 1000
        dense = _resample(spec.truth, 0.002)
        gaps = np.linalg.norm(dense[:, None, :] - tips[None, :, :2], axis=2).min(axis=1)
        result.path_rms_mm = float(np.sqrt(np.mean(error**2)))
        result.path_max_mm = float(error.max())
        result.coverage_mm = float(gaps.max() * 1000)
        result.tip_path = tips
    result.sim_time = context.get_time()
    result.wall_time = time.perf_counter() - wall
    return result


def _resample(polygon: np.ndarray, step: float) -> np.ndarray:
    ring = np.vstack([polygon, polygon[:1]])
    out = []
    for a, b in zip(ring[:-1], ring[1:], strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out += [a + (b - a) * k / n for k in range(n)]
    return np.array(out)


def snake_snapshots(image: np.ndarray, start: np.ndarray, rule: str, every: int = 10
                    ) -> list[tuple[int, np.ndarray]]:
    """The snake every ``every`` iterations on ``image`` (Fig. 9 and 10)."""
    frames: list[tuple[int, np.ndarray]] = []

    def keep(iteration: int, points: np.ndarray) -> None:
        if iteration % every == 0:
            frames.append((iteration, np.array(points, dtype=float)))

    if rule == "combined":
        result = combined_snake(image, start, callback=keep)
    else:
        result = snake(image, start, rule=rule, callback=keep)
    frames.append((result.iterations, result.points))
    return frames


def draw_contours(image: np.ndarray, contours: list[np.ndarray], truth: np.ndarray | None = None
                  ) -> np.ndarray:
    canvas = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    if truth is not None:
        cv2.polylines(canvas, [np.round(truth).astype(np.int32)], True, (0, 180, 0), 1)
    for k, c in enumerate(contours):
        colour = (0, 80 + int(175 * (k + 1) / len(contours)), 255)
        cv2.polylines(canvas, [np.round(c).astype(np.int32)], True, colour, 1)
        for u, v in np.round(c).astype(int):
            cv2.circle(canvas, (int(u), int(v)), 1, colour, -1)
    return canvas


def cli_run(out: Path, seed: int = 0, log=print, meshcat=None,
            salt_pepper: float = 0.0) -> tuple[list[dict], bool]:
    """Both scenes: snake images every 10 iterations, the arm round the boundary, errors."""
    from kiel_drake.cli import write_png

    out = Path(out)
    library, _ = build_models(names=["calibration_block"])
    calibration = calibrate_from_snapshots(library, height_model=False)
    log(f"plane calibration (block at 9 known positions): rms {calibration.rms_error_m*1e3:.2f}"
        " mm")
    rows = []
    ok = True
    for name in SCENES:
        spec = scene(name)
        result = run_episode(spec, calibration, seed=seed, salt_pepper=salt_pepper,
                             meshcat=meshcat)
        ok &= result.ok
        log(f"{name}: {result.message}")
        frames = snake_snapshots(result.image, initial_points(spec.region, calibration),
                                 spec.rule)
        for k, (iteration, points) in enumerate(frames):
            write_png(out / f"{name}_snake_{k:02d}_it{iteration}.png",
                      draw_contours(result.image, [points]))
        write_png(out / f"{name}_snake_final.png",
                  draw_contours(result.image, [result.contour], result.truth_px))
        rows.append({
            "scene": name, "rule": spec.rule, "found": result.found,
            "snake_mean_px": result.snake_mean_px, "snake_hausdorff_px": result.snake_hausdorff_px,
            "path_rms_mm": result.path_rms_mm, "path_max_mm": result.path_max_mm,
            "largest_gap_mm": result.coverage_mm, "wall_s": result.wall_time,
            "target": ("mean<=1 px, H<=3 px; " if spec.rule == "combined" else "mean<=1.5 px; ")
            + "path rms<=2, max<=5 mm",
        })
    return rows, ok


def cli_bench(seed: int = 0) -> list[dict]:
    """``kiel-drake bench snake``: the snake on Drake-rendered scenes (clean and 1 % salt and
    pepper) against the true boundary projected into the image, scikit-image's Kass snake
    from the same points, then the synthetic scenes and the speed row of
    :mod:`kiel_drake.benchmarks.snake`."""
    from kiel_drake.benchmarks import snake as core

    library, _ = build_models(names=["calibration_block"])
    calibration = calibrate_from_snapshots(library, height_model=False)
    rows = []
    for name in SCENES:
        spec = scene(name)
        start = initial_points(spec.region, calibration)
        for salt_pepper in (0.0, 0.01):
            episode = run_episode(spec, calibration, follow=False, seed=seed,
                                  salt_pepper=salt_pepper)
            label = f"rendered {name}" + (" s&p1%" if salt_pepper else "")
            target = "mean<=1 H<=3" if spec.rule == "combined" else "mean<=1.5 (hull)"
            gap = float(np.min(np.linalg.norm(start[:, None] - episode.truth_px[None], axis=2)))
            rows.append({**core.run_on_image(episode.image, episode.truth_px, start, spec.rule,
                                             label, target), "start_gap_px": round(gap, 1)})
            rows.append(core.run_on_image(episode.image, episode.truth_px, start, "kass", label))
    return rows + [{**r, "scene": f"synthetic {r['scene']}"} for r in core.run(seed=seed)]
