"""The objects on the shelf as Drake models: labelled cylinders and boxes, a pool per kind.

:func:`object_sdf` writes the SDFormat text of an :class:`~.scene.ObjectKind`: a cylinder
(optionally with a neck, e.g. a bottle) or a box, its collision geometry compliant
hydroelastic, with a printed label — a checker band of thin dark and bright patches (visual
only) whose grey-level corners the SUSAN detector finds (§4.2, Fig. 25). The text is written
once into a cache folder named by its content hash (Drake's model directives take a file
URL) and referenced as ``file://``.

:func:`station_scenario` adds :func:`pool_models` — ``kind.pool`` free bodies per kind,
named ``<kind>_<k>`` — to the station, each parked at :func:`parking_position`; the loop puts
the ones a trial needs on the shelf (see :mod:`.episode`).
"""

from __future__ import annotations

import hashlib
import tempfile
from pathlib import Path

import numpy as np

from kiel_drake.behaviors.fridge.calibration import RENDER_SIZE
from kiel_drake.behaviors.fridge.scene import Arrangement, Placement
from kiel_drake.behaviors.fridge.schema import FridgeScenario, ObjectKind
from kiel_drake.io import write_text
from kiel_drake.robot.scenario_edit import scaled_cameras, with_model
from kiel_drake.robot.station import Scenario

__all__ = ["object_sdf", "label_corner_radius", "LABEL_AROUND", "LABEL_THICKNESS",
           "model_url", "pool_models", "parking_position", "assign_pool", "placed_pose",
           "station_scenario", "BODY"]

#: Name of the one body (link) of every object model.
BODY = "body"

_HYDRO = """<drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:mesh_resolution_hint>{resolution}</drake:mesh_resolution_hint>
          <drake:hydroelastic_modulus>1.0e7</drake:hydroelastic_modulus>
          <drake:mu_dynamic>0.8</drake:mu_dynamic>
          <drake:mu_static>0.8</drake:mu_static>
          <drake:hunt_crossley_dissipation>3.0</drake:hunt_crossley_dissipation>
        </drake:proximity_properties>"""


def _rgba(values) -> str:
    return " ".join(f"{float(v):.4g}" for v in values)


def _visual(name: str, pose: str, geometry: str, rgba) -> str:
    return (f'      <visual name="{name}"><pose>{pose}</pose><geometry>{geometry}</geometry>'
            f'<material><diffuse>{_rgba(rgba)}</diffuse></material></visual>\n')


def _collision(name: str, pose: str, geometry: str, resolution: float) -> str:
    hydro = _HYDRO.format(resolution=f"{float(resolution):.4g}")
    return (f'      <collision name="{name}"><pose>{pose}</pose><geometry>{geometry}'
            f'</geometry>\n        {hydro}\n      </collision>\n')


#: Checker patches around a cylinder's label band, and their thickness (m).
LABEL_AROUND, LABEL_THICKNESS = 12, 0.002


def label_corner_radius(kind: ObjectKind) -> float:
    """Distance of a cylinder's label corners from its axis (m): the patches are flat,
    tangent to the cylinder, so their corners (SUSAN's) stand out beyond the radius."""
    w = 2.0 * np.pi * kind.radius / LABEL_AROUND
    return float(np.hypot(kind.radius + LABEL_THICKNESS, 0.49 * w))


#: One label patch: centre (x, y, z) and yaw in the body frame, size (thickness, width,
#: height) and colour.
_Patch = tuple[tuple[float, float, float], float, tuple[float, float, float], tuple]


def _cylinder_labels(kind: ObjectKind) -> list[_Patch]:
    """Checker patches around the cylinder: 12 around, 3 rows over the label band."""
    out, n_around, n_rows = [], LABEL_AROUND, 3
    z0, z1 = kind.label
    h = (z1 - z0) / n_rows
    w = 2.0 * np.pi * kind.radius / n_around
    for r in range(n_rows):
        for k in range(n_around):
            a = 2.0 * np.pi * (k + 0.5) / n_around
            rgba = kind.label_dark if (r + k) % 2 == 0 else kind.label_bright
            c = kind.radius + 0.5 * LABEL_THICKNESS
            out.append(((c * np.cos(a), c * np.sin(a), z0 + (r + 0.5) * h), a,
                        (LABEL_THICKNESS, 0.98 * w, 0.98 * h), tuple(rgba)))
    return out


def _box_labels(kind: ObjectKind) -> list[_Patch]:
    """Checker patches on the four side faces, about 16 mm wide, 3 rows over the band."""
    out, n_rows = [], 3
    sx, sy = kind.size
    z0, z1 = kind.label
    h = (z1 - z0) / n_rows
    faces = ((0.5 * sx + 0.001, 0.0, 0.0, sy), (-0.5 * sx - 0.001, 0.0, np.pi, sy),
             (0.0, 0.5 * sy + 0.001, 0.5 * np.pi, sx), (0.0, -0.5 * sy - 0.001, -0.5 * np.pi, sx))
    for f, (cx, cy, yaw, width) in enumerate(faces):
        n = max(2, int(round(width / 0.016)))
        w = width / n
        tangent = np.array([-np.sin(yaw), np.cos(yaw)])
        for r in range(n_rows):
            for k in range(n):
                rgba = kind.label_dark if (r + k + f) % 2 == 0 else kind.label_bright
                x, y = np.array([cx, cy]) + (k + 0.5 - 0.5 * n) * w * tangent
                out.append(((float(x), float(y), z0 + (r + 0.5) * h), yaw,
                            (0.002, 0.98 * w, 0.98 * h), tuple(rgba)))
    return out


#: The six faces of a unit box: outward normal and four corners (counter-clockwise seen
#: from outside), in units of the half sizes.
_BOX_FACES = (
    ((1, 0, 0), ((1, -1, -1), (1, 1, -1), (1, 1, 1), (1, -1, 1))),
    ((-1, 0, 0), ((-1, 1, -1), (-1, -1, -1), (-1, -1, 1), (-1, 1, 1))),
    ((0, 1, 0), ((1, 1, -1), (-1, 1, -1), (-1, 1, 1), (1, 1, 1))),
    ((0, -1, 0), ((-1, -1, -1), (1, -1, -1), (1, -1, 1), (-1, -1, 1))),
    ((0, 0, 1), ((-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1))),
    ((0, 0, -1), ((-1, 1, -1), (1, 1, -1), (1, -1, -1), (-1, -1, -1))),
)


def patches_obj(patches: list[_Patch]) -> str:
    """Wavefront OBJ text of ``patches`` as boxes (flat faces, one normal per face).

    One mesh per colour instead of one box per patch: every visual geometry is a render
    actor whose pose Drake updates at every physics step, and 36-48 patches per object made
    the pose updates cost more than the contact (1.3 of 2.4 ms per step, measured).
    """
    lines, n_v, n_n = [], 0, 0
    for (cx, cy, cz), yaw, size, _ in patches:
        c, s_ = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]])
        half = 0.5 * np.asarray(size, dtype=float)
        for normal, corners in _BOX_FACES:
            nx, ny, nz = R @ np.asarray(normal, dtype=float)
            lines.append(f"vn {nx:.6f} {ny:.6f} {nz:.6f}")
            n_n += 1
            for corner in corners:
                x, y, z = R @ (half * np.asarray(corner, dtype=float)) + (cx, cy, cz)
                lines.append(f"v {x:.6f} {y:.6f} {z:.6f}")
            lines.append("f " + " ".join(f"{n_v + i}//{n_n}" for i in range(1, 5)))
            n_v += 4
    return "\n".join(lines) + "\n"


def _label_visuals(kind: ObjectKind, patches: list[_Patch]) -> list[str]:
    """The label as one mesh visual per colour (files cached by content hash)."""
    out = []
    colours = sorted({p[3] for p in patches})
    for k, rgba in enumerate(colours):
        text = patches_obj([p for p in patches if p[3] == rgba])
        uri = _cached(f"{kind.name}_label{k}", ".obj", text)
        out.append(_visual(f"label_{k}", "0 0 0 0 0 0", f"<mesh><uri>{uri}</uri></mesh>",
                           rgba))
    return out


def _cached(stem: str, suffix: str, text: str) -> str:
    """A ``file://`` URL of ``text`` written once into the cache folder (named by hash)."""
    digest = hashlib.sha1(text.encode("utf-8")).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / "kiel_drake_models" / f"{stem}_{digest}{suffix}"
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        write_text(path, text)
    return path.resolve().as_uri()


def object_sdf(kind: ObjectKind) -> str:
    """SDFormat text of a model of ``kind``: one body :data:`BODY`, frame at the bottom
    centre, its mass ``kind.mass`` (a solid of uniform density)."""
    m, height = float(kind.mass), float(kind.height)
    if kind.shape == "cylinder":
        r = float(kind.radius)
        ixx, izz = m * (3 * r * r + height * height) / 12.0, 0.5 * m * r * r
        iyy = ixx
        body = f"<cylinder><radius>{r}</radius><length>{height}</length></cylinder>"
        labels = _label_visuals(kind, _cylinder_labels(kind))
    else:
        sx, sy = (float(v) for v in kind.size)
        ixx = m * (sy * sy + height * height) / 12.0
        iyy = m * (sx * sx + height * height) / 12.0
        izz = m * (sx * sx + sy * sy) / 12.0
        body = f"<box><size>{sx} {sy} {height}</size></box>"
        labels = _label_visuals(kind, _box_labels(kind))
    pose = f"0 0 {height / 2} 0 0 0"
    parts = [f'<?xml version="1.0"?>\n<!-- {kind.name}: {kind.shape}, generated by '
             'kiel_drake.behaviors.fridge.objects (label patches are visual meshes only). -->\n'
             f'<sdf version="1.9">\n  <model name="{kind.name}" '
             f'xmlns:drake="http://drake.mit.edu">\n    <link name="{BODY}">\n'
             f'      <inertial><pose>{pose}</pose><mass>{m}</mass><inertia><ixx>{ixx:.6g}</ixx>'
             f'<iyy>{iyy:.6g}</iyy><izz>{izz:.6g}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>'
             '</inertia></inertial>\n',
             _visual("body", pose, body, kind.colour), *labels,
             _collision("body", pose, body, kind.contact_resolution)]
    if kind.shape == "cylinder" and kind.neck:
        neck_r, neck_h = (float(v) for v in kind.neck)
        neck = f"<cylinder><radius>{neck_r}</radius><length>{neck_h}</length></cylinder>"
        neck_pose = f"0 0 {height + neck_h / 2} 0 0 0"
        parts += [_visual("neck", neck_pose, neck, kind.colour),
                  _collision("neck", neck_pose, neck, kind.contact_resolution)]
    parts.append("    </link>\n  </model>\n</sdf>\n")
    return "".join(parts)


def model_url(kind: ObjectKind) -> str:
    """A ``file://`` URL of the kind's SDF, written once into a cache folder (by hash)."""
    return _cached(kind.name, ".sdf", object_sdf(kind))


def pool_models(scenario: FridgeScenario) -> list[tuple[str, str]]:
    """(kind name, model name) of every pool body, kind by kind: ``can_0``, ``can_1``, ..."""
    return [(kind.name, f"{kind.name}_{k}") for kind in scenario.kinds
            for k in range(int(kind.pool))]


def parking_position(scenario: FridgeScenario, index: int) -> np.ndarray:
    """Where pool body ``index`` waits when a trial does not use it (behind the robot)."""
    return np.asarray(scenario.parking, dtype=float) - [0.0, 0.25 * int(index), 0.0]


def assign_pool(scenario: FridgeScenario, arrangement: Arrangement
                ) -> dict[str, tuple[str, Placement] | None]:
    """Which pool body stands where: model name → (role, placement), or ``None`` (parked).

    The goal takes the first free body of its kind, the obstacles the next ones in order;
    ``role`` is ``"goal"`` or ``"obstacles[i]"``. Raises ``ValueError`` when a kind's pool is
    too small.
    """
    free: dict[str, list[str]] = {}
    for kind, model in pool_models(scenario):
        free.setdefault(kind, []).append(model)
    out: dict[str, tuple[str, Placement] | None] = {m: None for _, m in pool_models(scenario)}
    wanted = [("goal", arrangement.goal)] + [(f"obstacles[{i}]", o)
                                             for i, o in enumerate(arrangement.obstacles)]
    for role, placement in wanted:
        models = free.get(placement.kind, [])
        if not models:
            raise ValueError(f"{role}: no free '{placement.kind}' body left in the pool (pools: "
                             + ", ".join(f"{k.name} {k.pool}" for k in scenario.kinds) + ")")
        out[models.pop(0)] = (role, placement)
    return out


def placed_pose(scenario: FridgeScenario, placement: Placement) -> tuple[np.ndarray, float]:
    """(translation, yaw) of a body standing at ``placement``: 0.5 mm above the shelf (it
    settles onto it)."""
    return np.array([placement.x, placement.y, scenario.shelf.top + 0.0005]), placement.yaw


def station_scenario(scenario: FridgeScenario, arrangement: Arrangement | None = None
                     ) -> Scenario:
    """The station with every pool body added as a free body: at its place in
    ``arrangement`` when given (e.g. to render or check a scene without the loop), parked
    otherwise; the hand camera sized for ``camera_supersample``."""
    station = scaled_cameras(scenario.station, RENDER_SIZE * int(scenario.camera_supersample),
                             names=["hand"])
    kinds = {k.name: k for k in scenario.kinds}
    where = assign_pool(scenario, arrangement) if arrangement is not None else {}
    for index, (kind, model) in enumerate(pool_models(scenario)):
        placed = where.get(model)
        if placed is None:
            translation, rpy = parking_position(scenario, index), None
        else:
            translation, yaw = placed_pose(scenario, placed[1])
            rpy = [0.0, 0.0, float(np.degrees(yaw))]
        station = with_model(station, model, model_url(kinds[kind]), free_body=BODY,
                             translation=translation, rpy_deg=rpy)
    return station
