"""Editing a station :class:`~kiel_drake.robot.station.Scenario` on its typed directives.

Behaviours start from a shipped scenario (``models/scenarios/*.yaml``) and change what
their scene needs: move or remove a model, add one welded to the world or free, replace
the flat objects on the table, shrink the cameras for a fast test. Every function here
returns a new :class:`Scenario` (the argument is left untouched) and works on Drake's
typed ``ModelDirective`` / ``CameraConfig`` objects — no editing of YAML text.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
from pydrake.common.schema import Transform
from pydrake.multibody.parsing import AddModel, AddWeld, ModelDirective
from pydrake.systems.sensors import CameraConfig

from kiel_drake.robot.station import Scenario, SceneObject

__all__ = [
    "scaled_cameras",
    "with_objects",
    "model_names",
    "without_model",
    "with_model",
    "with_weld_pose",
    "with_free_body_pose",
]


def _transform(translation: Sequence[float], rpy_deg: Sequence[float] | None,
               base_frame: str | None = None) -> Transform:
    t = np.asarray(translation, dtype=float).reshape(-1)
    if t.shape != (3,) or not np.all(np.isfinite(t)):
        raise ValueError(f"translation must be a finite 3-vector, got {translation!r}")
    X = Transform()
    X.translation = t.tolist()
    if rpy_deg is not None:
        r = np.asarray(rpy_deg, dtype=float).reshape(-1)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise ValueError(f"rpy_deg must be a finite 3-vector, got {rpy_deg!r}")
        X.set_rotation_rpy_deg(r.tolist())
    if base_frame is not None:
        X.base_frame = base_frame
    return X


def _scaled_camera(camera: CameraConfig, size: int) -> CameraConfig:
    camera = copy.deepcopy(camera)
    scale = size / camera.width
    camera.width = camera.height = int(size)
    focal = camera.focal
    if isinstance(focal, CameraConfig.FocalLength):
        focal.x = None if focal.x is None else focal.x * scale
        focal.y = None if focal.y is None else focal.y * scale
    # A FovDegrees focal keeps its field of view at any size.
    return camera


def scaled_cameras(scenario: Scenario, size: int | None,
                   names: Sequence[str] | None = None) -> Scenario:
    """The scenario with its cameras (all, or those ``names``) resized to ``size`` × ``size``
    pixels, the focal length scaled with the image so that each sees the same view.

    ``size=None`` returns an unchanged copy. Cameras must be square.
    """
    scenario = copy.deepcopy(scenario)
    if size is None:
        return scenario
    if int(size) < 1:
        raise ValueError(f"camera size must be a positive number of pixels, got {size!r}")
    known = [c.name for c in scenario.cameras]
    for name in names or ():
        if name not in known:
            raise ValueError(f"no camera '{name}' in the scenario (cameras: {known})")
    cameras = []
    for camera in scenario.cameras:
        if names is None or camera.name in names:
            if camera.width != camera.height:
                raise ValueError(f"camera '{camera.name}' is not square "
                                 f"({camera.width}x{camera.height})")
            camera = _scaled_camera(camera, int(size))
        cameras.append(camera)
    scenario.cameras = cameras
    return scenario


def with_objects(scenario: Scenario, objects: Sequence[SceneObject]) -> Scenario:
    """The scenario with its flat table objects replaced by ``objects``."""
    scenario = copy.deepcopy(scenario)
    scenario.objects = [copy.deepcopy(o) for o in objects]
    return scenario


def model_names(scenario: Scenario) -> list[str]:
    """Names of the models the scenario's ``add_model`` directives add, in order."""
    return [d.add_model.name for d in scenario.directives if d.add_model is not None]


def _check_model(scenario: Scenario, name: str) -> None:
    if name not in model_names(scenario):
        raise ValueError(f"no model '{name}' in the scenario (models: "
                         f"{', '.join(model_names(scenario))})")


def without_model(scenario: Scenario, name: str) -> Scenario:
    """The scenario without model ``name`` and without the welds of its frames."""
    _check_model(scenario, name)
    scenario = copy.deepcopy(scenario)
    prefix = f"{name}::"
    scenario.directives = [
        d for d in scenario.directives
        if not (d.add_model is not None and d.add_model.name == name)
        and not (d.add_weld is not None and (d.add_weld.child.startswith(prefix)
                                             or d.add_weld.parent.startswith(prefix)))
    ]
    return scenario


def with_model(scenario: Scenario, name: str, file: str, *, weld_frame: str | None = None,
               translation: Sequence[float] = (0.0, 0.0, 0.0),
               rpy_deg: Sequence[float] | None = None, free_body: str | None = None,
               parent: str = "world") -> Scenario:
    """The scenario with model ``name`` added from ``file`` (a ``package://`` URL).

    ``weld_frame`` (a frame of the model, e.g. ``"box"``) welds it to ``parent`` at
    (``translation``, ``rpy_deg``); otherwise ``free_body`` names the body whose default
    free-body pose that is. An existing model of that name is replaced.
    """
    if (weld_frame is None) == (free_body is None):
        raise ValueError("give exactly one of weld_frame (welded) or free_body (free)")
    if name in model_names(scenario):
        scenario = without_model(scenario, name)
    else:
        scenario = copy.deepcopy(scenario)
    model = AddModel()
    model.name, model.file = name, file
    X = _transform(translation, rpy_deg)
    if free_body is not None:
        X.base_frame = parent
        model.default_free_body_pose = {free_body: X}
    scenario.directives.append(ModelDirective(add_model=model))
    if weld_frame is not None:
        weld = AddWeld()
        weld.parent, weld.child, weld.X_PC = parent, f"{name}::{weld_frame}", X
        scenario.directives.append(ModelDirective(add_weld=weld))
    return scenario


def with_weld_pose(scenario: Scenario, child: str, translation: Sequence[float],
                   rpy_deg: Sequence[float] | None = None) -> Scenario:
    """The scenario with the weld of frame ``child`` (e.g. ``"can_left::body"``) moved."""
    scenario = copy.deepcopy(scenario)
    for d in scenario.directives:
        if d.add_weld is not None and d.add_weld.child == child:
            d.add_weld.X_PC = _transform(translation, rpy_deg)
            return scenario
    welds = [d.add_weld.child for d in scenario.directives if d.add_weld is not None]
    raise ValueError(f"no weld of '{child}' in the scenario (welded: {', '.join(welds)})")


def with_free_body_pose(scenario: Scenario, model: str, body: str,
                        translation: Sequence[float],
                        rpy_deg: Sequence[float] | None = None) -> Scenario:
    """The scenario with the default pose of free body ``body`` of ``model`` set."""
    _check_model(scenario, model)
    scenario = copy.deepcopy(scenario)
    for d in scenario.directives:
        if d.add_model is not None and d.add_model.name == model:
            poses = dict(d.add_model.default_free_body_pose)
            base = poses[body].base_frame if body in poses else "world"
            poses[body] = _transform(translation, rpy_deg, base)
            d.add_model.default_free_body_pose = poses
    return scenario
