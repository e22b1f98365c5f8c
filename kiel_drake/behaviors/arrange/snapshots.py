"""Overhead images of still scenes, the arm at home out of view (report §1.3: one fixed
grey-level camera above the table).

:class:`Snapshotter` builds the station once with a pool of flat objects as free bodies
(parked 5 m below the table, out of view, when not in a picture) and takes one picture per
call from a reset Context: the objects put where asked, 0.15 s of settling, the grey image.
Modelling (§1.4.3) and the calibration from images put by hand use it; so does the
rendered recognition benchmark (:func:`overhead_snapshot`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from kiel_drake.robot.scenario_edit import scaled_cameras, with_objects
from kiel_drake.robot.station import (
    Scenario,
    SceneObject,
    build_station,
    load_scenario,
    station_plant,
)
from kiel_drake.systems.camera import GreyCamera

__all__ = ["PARK_DEPTH", "SETTLE", "Snapshotter", "parked", "overhead_scenario",
           "overhead_snapshot", "supersampled_overhead"]

#: Parked pool objects lie this far (m) below the table.
PARK_DEPTH = 5.0
#: Simulated seconds the objects settle before a picture.
SETTLE = 0.15

Pose2 = Sequence[float]


def parked(obj: SceneObject, k: int) -> SceneObject:
    """``obj`` as a pool body whose default pose is parked out of view (the ``k``-th)."""
    return SceneObject(name=obj.name, outline=[list(map(float, v)) for v in obj.spec().outline],
                       height=obj.height, color=list(obj.color),
                       pose=[-2.0 - 0.5 * k, 0.0, 0.0], z=-PARK_DEPTH)


def supersampled_overhead(station: Scenario, supersample: int = 1
                          ) -> tuple[Scenario, GreyCamera]:
    """The station scenario to build, its overhead camera (the first) rendered
    ``supersample`` times larger with its focal length, and the :class:`GreyCamera` that
    averages the rendering down to the camera's own size (anti-aliasing: Drake's VTK
    renderer samples each pixel once)."""
    camera = station.cameras[0]
    if supersample == 1:
        return station, GreyCamera()
    return (scaled_cameras(station, camera.width * int(supersample), [camera.name]),
            GreyCamera(supersample=int(supersample)))


class Snapshotter:
    """The station with ``pool`` as parked free bodies and the overhead grey camera
    (rendered ``supersample`` times larger and averaged down, see
    :func:`supersampled_overhead`)."""

    def __init__(self, station: Scenario, pool: Sequence[SceneObject], *,
                 opening: float, supersample: int = 1) -> None:
        names = [o.name for o in pool]
        if len(set(names)) != len(names):
            raise ValueError(f"pool object names must be unique, got {names}")
        self.scenario = with_objects(station, [parked(o, k) for k, o in enumerate(pool)])
        rendered, grey = supersampled_overhead(self.scenario, supersample)
        builder = DiagramBuilder()
        self._station = builder.AddNamedSystem("station", build_station(rendered))
        self._grey = builder.AddNamedSystem("grey", grey)
        camera = self.scenario.cameras[0].name
        builder.Connect(self._station.GetOutputPort(f"{camera}.rgba"), self._grey.get_input_port())
        builder.ExportInput(self._station.GetInputPort("rx90.position"), "q")
        builder.ExportInput(self._station.GetInputPort("gripper.position"), "g")
        self._diagram = builder.Build()
        self._simulator = Simulator(self._diagram)
        self._plant = station_plant(self._station)
        self._bodies = {n: self._plant.GetBodyByName(n) for n in names}
        self._opening = float(opening)

    def image(self, placements: Mapping[str, tuple[Pose2, float]]) -> np.ndarray:
        """The grey image with the pool objects ``placements`` (name → (pose, z above the
        table)) lying there and the others parked."""
        context = self._simulator.get_mutable_context()
        self._diagram.SetDefaultContext(context)
        context.SetTime(0.0)
        self._diagram.GetInputPort("q").FixValue(context, self.scenario.q0)
        self._diagram.GetInputPort("g").FixValue(context, [self._opening])
        plant_context = self._plant.GetMyMutableContextFromRoot(context)
        table = self.scenario.table_height
        for name, (pose, z) in placements.items():
            x, y, yaw = (float(v) for v in pose)
            self._plant.SetFreeBodyPose(plant_context, self._bodies[name], RigidTransform(
                RollPitchYaw(0.0, 0.0, yaw), [x, y, table + float(z)]))
        self._simulator.Initialize()
        self._simulator.AdvanceTo(SETTLE)
        return self._grey.get_output_port().Eval(self._grey.GetMyContextFromRoot(context)).copy()


def overhead_scenario(camera_size: int | None, objects: list[SceneObject]) -> Scenario:
    """The default station scenario holding ``objects``, its cameras ``camera_size`` px
    square (None: as shipped)."""
    return with_objects(scaled_cameras(load_scenario(), camera_size), objects)


def overhead_snapshot(scenario: Scenario, opening: float = 0.075, supersample: int = 1
                      ) -> np.ndarray:
    """Grey overhead image of a scenario's objects at rest, the arm at home (out of view),
    rendered ``supersample`` times larger and averaged down."""
    objects = list(scenario.objects)
    shooter = Snapshotter(with_objects(scenario, []), objects, opening=opening,
                          supersample=supersample)
    return shooter.image({o.name: (o.pose, o.z) for o in objects})
