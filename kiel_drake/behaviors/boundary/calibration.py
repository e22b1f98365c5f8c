"""Plane calibration for the boundary behaviour (report §1.2 item 2, used by §2.5).

The calibration block is put at known poses on the table (``calibration.positions`` of the
scenario); for each, the overhead camera's image is taken with the arm at home, the block
is extracted (:func:`kiel_drake.vision.contours.extract_objects`) and its centre of area in
the image paired with the known position; the image → table homography of the block's top
plane is fitted (:func:`kiel_drake.vision.plane.fit_plane_calibration`). The block is a
free body moved in one Context: the diagram is built once.

(The robot placing the block, as chapter 1 does, gives the same pairs; seeing it put there
by hand is enough for this behaviour and takes no simulated motion.)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.framework import DiagramBuilder

from kiel_drake.behaviors.boundary.scenario import BoundaryScenario
from kiel_drake.robot.scenario_edit import with_objects
from kiel_drake.robot.station import SceneObject, build_station, station_plant
from kiel_drake.systems.camera import GreyCamera
from kiel_drake.vision.contours import extract_objects
from kiel_drake.vision.plane import PlaneCalibration, fit_plane_calibration

__all__ = ["BLOCK_NAME", "calibrate_plane", "calibration_rows"]

BLOCK_NAME = "calibration_block"


class CalibrationError(RuntimeError):
    """The calibration block was not seen once where it was put."""


def calibrate_plane(scenario: BoundaryScenario, *, log: Callable[[str], None] = print
                    ) -> tuple[PlaneCalibration, list[dict]]:
    """The plane calibration of ``scenario`` and one row per position (image point, known
    table point, residual of the fit)."""
    c = scenario.calibration
    block = SceneObject(name=BLOCK_NAME, outline=[list(map(float, v)) for v in c.outline],
                        pose=[float(v) for v in c.positions[0]], height=c.height)
    station_scenario = with_objects(scenario.station, [block])
    camera = station_scenario.cameras[0].name
    builder = DiagramBuilder()
    station = builder.AddNamedSystem("station", build_station(station_scenario))
    grey = builder.AddNamedSystem("grey", GreyCamera())
    builder.Connect(station.GetOutputPort(f"{camera}.rgba"), grey.get_input_port())
    builder.ExportInput(station.GetInputPort("rx90.position"), "rx90.position")
    builder.ExportInput(station.GetInputPort("gripper.position"), "gripper.position")
    diagram = builder.Build()
    plant = station_plant(station)
    body = plant.GetBodyByName(BLOCK_NAME)
    context = diagram.CreateDefaultContext()
    image_points = []
    for pose in c.positions:
        diagram.SetDefaultContext(context)
        diagram.GetInputPort("rx90.position").FixValue(context, station_scenario.q0)
        diagram.GetInputPort("gripper.position").FixValue(
            context, [station_scenario.gripper_opening0])
        x, y, yaw = (float(v) for v in pose)
        plant.SetFreeBodyPose(plant.GetMyMutableContextFromRoot(context), body,
                              RigidTransform(RollPitchYaw(0.0, 0.0, yaw),
                                             [x, y, station_scenario.table_height]))
        image = grey.get_output_port().Eval(grey.GetMyContextFromRoot(context))
        found = [o for o in extract_objects(image) if o.whole]
        if len(found) != 1:
            raise CalibrationError(f"calibration: the block was not seen once at ({x:.3f}, "
                                   f"{y:.3f}) m (seen {len(found)} objects)")
        image_points.append(np.asarray(found[0].centroid, float))
    table_points = np.array([p[:2] for p in c.positions], dtype=float)
    calibration = fit_plane_calibration(np.array(image_points), table_points)
    log(f"plane calibration (block at {len(table_points)} known positions): rms "
        f"{calibration.rms_error_m * 1e3:.2f} mm, max {calibration.max_error_m * 1e3:.2f} mm")
    return calibration, calibration_rows(calibration, np.array(image_points), table_points)


def calibration_rows(calibration: PlaneCalibration, image_points: np.ndarray,
                     table_points: np.ndarray) -> list[dict]:
    """One row per calibration pair: image point, known table point, fit residual."""
    fitted = calibration.image_to_table(image_points)
    residual = np.linalg.norm(fitted - table_points, axis=1) * 1000
    return [{"u_px": float(u), "v_px": float(v), "x_m": float(x), "y_m": float(y),
             "residual_mm": float(e)}
            for (u, v), (x, y), e in zip(image_points, table_points, residual, strict=True)]
