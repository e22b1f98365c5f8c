"""The refrigerator scenario's schema (report §4.3, Fig. 25): shelf, object kinds, goal,
obstacles, start, navigation parameters, layout distribution — every field documented.

(No ``from __future__ import annotations`` here: Drake's ``yaml_load_typed`` needs the
dataclass field types as real types, not strings.)

Read with :func:`~kiel_drake.behaviors.fridge.scene.load_fridge_scenario`.
:meth:`FridgeScenario.validate` refuses a bad field in one line naming it and the reason: a
non-finite number, an unknown kind or shape, a size, mass or colour out of range, a pool too
small for the scene; the geometry of the scene (overlaps, walls, shelf, IK workspace) and of
the layout distribution is checked next by :mod:`.scene`, before anything is built.

Objects stand on the shelf as free bodies. Each kind (cylinder or box, size, mass, colours
of its printed label) has a fixed *pool* of bodies in the built loop: a trial puts as many of
them on the shelf as its layout needs and parks the others out of the way, so an evaluation
over random layouts never rebuilds the diagram (:mod:`.objects`, :mod:`.episode`).
"""

import math
from dataclasses import dataclass, field, fields, is_dataclass

from kiel_drake.robot.faults_config import CameraFaultsConfig
from kiel_drake.robot.station import Scenario, ScenarioError

__all__ = [
    "ObjectKind",
    "PlacedObject",
    "Goal",
    "Shelf",
    "Navigation",
    "Layouts",
    "FridgeScenario",
]


@dataclass
class ObjectKind:
    """A kind of object that can stand on the shelf (can, bottle, box, ...)."""

    #: Name the goal and the obstacles refer to.
    name: str = "can"
    #: ``cylinder`` (axis vertical) or ``box``.
    shape: str = "cylinder"
    #: Cylinder radius (m).
    radius: float = 0.03
    #: Box footprint: size along the box's x and y axes (m), before its yaw.
    size: list[float] = field(default_factory=lambda: [0.06, 0.06])
    #: Height (m), standing on the shelf.
    height: float = 0.12
    #: Optional neck on top of a cylinder, [radius, height] (m), e.g. a bottle's; [] none.
    neck: list[float] = field(default_factory=list)
    #: Mass (kg) of an obstacle of this kind: heavy, so that a brush of the hand does not
    #: push it away (the goal's mass is set by :attr:`Goal.mass`).
    mass: float = 2.0
    #: RGBA (0..1) of the body.
    colour: list[float] = field(default_factory=lambda: [0.92, 0.78, 0.2, 1.0])
    #: RGBA of the dark and the bright patches of the printed label: a checker band whose
    #: grey-level corners the SUSAN detector finds (§4.2).
    label_dark: list[float] = field(default_factory=lambda: [0.05, 0.05, 0.05, 1.0])
    label_bright: list[float] = field(default_factory=lambda: [0.97, 0.97, 0.95, 1.0])
    #: Bottom and top of the label band above the object's bottom (m).
    label: list[float] = field(default_factory=lambda: [0.025, 0.095])
    #: Resolution hint (m) of the compliant-hydroelastic mesh of its collision geometry: a
    #: goal needs a fine one for the fingers' grasp (0.02); an obstacle that only stands on
    #: the shelf costs much less per simulation step with a coarse one (0.04).
    contact_resolution: float = 0.02
    #: How many bodies of this kind the built loop holds (unused ones are parked).
    pool: int = 2


@dataclass
class PlacedObject:
    """An object of a kind standing on the shelf."""

    #: Name of its :class:`ObjectKind`.
    kind: str = "can"
    #: Position (x, y) of its axis on the shelf, world frame (m).
    position: list[float] = field(default_factory=lambda: [0.80, 0.15])
    #: Rotation about the vertical (rad; matters for boxes).
    yaw: float = 0.0


@dataclass
class Goal:
    """The object to fetch: which kind, where, and how it is grasped."""

    #: Name of its :class:`ObjectKind`.
    kind: str = "goal_can"
    #: Position (x, y) of its axis on the shelf (m). The task input of the loop: the hand is
    #: told where the goal stands (the report assumes the goal is known).
    position: list[float] = field(default_factory=lambda: [0.86, 0.0])
    #: Rotation about the vertical (rad).
    yaw: float = 0.0
    #: Mass (kg), set on its body in the Context (light enough for the grip to lift).
    mass: float = 0.15
    #: Height of the tool centre point above the shelf at the grasp (m): the finger plates
    #: reach 50 mm below it, so 0.075 leaves their bottoms 25 mm above the shelf.
    grasp_height: float = 0.075
    #: Where the loop's goal comes from: ``camera`` — the task names the object (the one of
    #: kind ``kind`` standing nearest ``hint``) and its position comes from the reconstructed
    #: points (Fig. 26), refined with every sensing pair; ``given`` — ``position`` itself
    #: (the report's assumption of a known goal).
    source: str = "camera"
    #: The rough place (x, y) on the shelf the task names ("the can in the middle, about
    #: 86 cm in"), m; not the goal's position.
    hint: list[float] = field(default_factory=lambda: [0.86, 0.0])


@dataclass
class Shelf:
    """The cabinet's lower shelf, as modelled in ``models/scenes/fridge.sdf`` (welded with its
    open front at ``front`` on the world x axis and its shelf top at ``top``)."""

    #: x of the open front (m).
    front: float = 0.62
    #: Inner depth (m): the back wall's inner face is at ``front + depth``.
    depth: float = 0.44
    #: Inner width (m), centred on y = 0: side walls' inner faces at ±width/2.
    width: float = 0.70
    #: z of the shelf top (m).
    top: float = 0.30
    #: Inner height (m) from the shelf top to the ceiling.
    height: float = 0.42


@dataclass
class Navigation:
    """Parameters of the force-field navigation and the grasp (§4.5 and its additions)."""

    #: Point clearance of the tool centre point (m): the hand's half-width (gripper bar
    #: 110 mm, finger plates ±50 mm about the tool axis) plus 15 mm margin.
    clearance: float = 0.07
    #: Reconstruction inaccuracy (m) taken into σ (eq. 15–16).
    inaccuracy: float = 0.01
    #: Pre-goal distance in front of the goal along −x (the tool axis), m.
    approach: float = 0.12
    #: Field step per 0.1 s period (m).
    step_length: float = 0.01
    #: Distance at which the pre-goal counts as reached (m).
    goal_tolerance: float = 0.008
    #: Step of the straight approach per period (m).
    approach_step: float = 0.004
    #: Commanded grip opening (m): 20 mm below the can's diameter (600 N/m finger drive:
    #: the plates stop at 57 mm, about 2.5 N normal force on each plate).
    grip_opening: float = 0.04
    #: Lift height (m) and lift step per period (m): 5 mm/s (faster lifts let the can slip).
    lift: float = 0.03
    lift_step: float = 0.0005
    #: Obstacle points within this horizontal distance of the goal are the goal's own (m).
    goal_radius: float = 0.10
    #: Simulated time limit of an episode (s).
    max_time: float = 30.0
    #: Wall-clock limit of an episode (s); 0: none (a trial stays a function of its seed).
    max_wall: float = 0.0
    #: Grey-level noise of the eye-in-hand camera (standard deviation).
    noise_std: float = 1.0
    #: Where the arm's hand is "reached": goal error at the grasp within this (m).
    reach_tolerance: float = 0.01
    #: The additions to §4.5 of issue #14 (documented in :mod:`kiel_drake.behaviors.fridge`):
    #: false runs the report's field as printed (attractor, repellers at the points, virtual
    #: repellers at null vectors) with none of the following.
    repairs: bool = True
    #: Circulation gain τ about each repeller (its push turned 90° about the vertical, the
    #: sense of the side with the free space seen).
    circulation: float = 1.5
    #: Length (m) of the hand behind the tool centre point on which the repellers act (tool
    #: 90 mm, flange and wrist): the hand is a segment, not a point (§4.4's occupied space).
    hand_length: float = 0.20
    #: Clearance (m) the hand's segment behind the tool centre keeps from seen points (its
    #: half-width 55 mm; the tool centre itself keeps ``clearance``).
    hand_clearance: float = 0.055
    #: Obstacle points closer than this to an existing repeller add none (m): the same point
    #: of the obstacle within the reconstruction's inaccuracy (the sum of many repellers on
    #: one object would otherwise push far beyond the clearance).
    merge_distance: float = 0.02
    #: No field step brings the hand nearer than this to a seen obstacle point (m); after
    #: ``max_holds`` refused steps in a row the hand stops with a message.
    guard_distance: float = 0.06
    max_holds: int = 40
    #: Field path (m) after which the hand stops with a message (no way found).
    max_path: float = 1.2
    #: The grasp phase begins only with the measured hand this near the pre-goal (m).
    arrive_tolerance: float = 0.012
    #: Within this distance of the pre-goal (m) no virtual repellers are placed, and the hand
    #: goes straight to it when that keeps ``guard_distance`` from the points seen.
    final_zone: float = 0.04
    #: A seen point becomes a repeller only with at least ``min_support`` other points within
    #: ``support_radius`` (m): lone points are reconstruction outliers (0: every point).
    min_support: int = 2
    support_radius: float = 0.03
    #: Sensing moves: before the first step and after every ``sense_every`` m of path, at most
    #: ``max_sensing`` in all (while the goal is further than 0.16 m).
    sense_every: float = 0.08
    max_sensing: int = 3
    #: One more sensing move when the hand first comes within this distance of the goal (m;
    #: 0: none): the goal is refined from near (the far frame of that pair then sees the
    #: goal's front at about 0.19 m, inside the trained 0.17–0.72 m), before the approach.
    sense_near: float = 0.19
    #: The low look before the first one: the tool centre goes ``low_retreat`` back and
    #: ``low_look`` down (m, inside the trained workspace) and backs off only ``near_step``
    #: (m), so that obstacles just ahead of the start are seen (0: no low look).
    low_look: float = 0.06
    low_retreat: float = 0.05
    near_step: float = 0.025


@dataclass
class Layouts:
    """Random layouts for ``evaluate``: which generator and its ranges ([low, high]).

    ``flanking``: the goal in the middle, one obstacle on each side
    in front of it, ``front`` m nearer than the goal and ``side`` m beside it (axis to axis,
    each side drawn independently) — they flank the hand's way in and leave a gap of at least
    2 × side − 2 × radius for the 110 mm hand. The start of the hand: x = ``start_x``, y in
    ``start_y``, ``start_dz`` above the grasp height.
    """

    #: Name of the layout generator (:data:`~.scene.LAYOUT_GENERATORS`).
    generator: str = "flanking"
    goal_x: list[float] = field(default_factory=lambda: [0.84, 0.88])
    goal_y: list[float] = field(default_factory=lambda: [-0.04, 0.04])
    #: Kinds of the obstacle on the left (+y) and on the right (−y).
    left_kind: str = "can"
    right_kind: str = "bottle"
    front: list[float] = field(default_factory=lambda: [0.02, 0.08])
    side: list[float] = field(default_factory=lambda: [0.155, 0.21])
    start_x: float = 0.56
    start_y: list[float] = field(default_factory=lambda: [-0.10, 0.10])
    start_dz: list[float] = field(default_factory=lambda: [0.0, 0.03])
    #: ``blocked``: the hand starts ``blocked_start_y`` (|y|, side drawn) off the middle, an
    #: obstacle of one of ``blocked_kinds`` stands at x in ``blocked_x`` at most
    #: ``blocked_offset`` m (axis) beside the straight line from the start to the goal, and
    #: one obstacle flanks the goal on the other side (``front``, ``side``).
    blocked_start_y: list[float] = field(default_factory=lambda: [0.14, 0.20])
    blocked_x: list[float] = field(default_factory=lambda: [0.66, 0.72])
    blocked_offset: float = 0.03
    blocked_kinds: list[str] = field(default_factory=lambda: ["bottle", "can", "carton"])
    #: ``cluttered``: the two flanking obstacles and ``extra`` [low, high] more of
    #: ``extra_kinds`` anywhere on the shelf (three or more obstacles).
    extra: list[int] = field(default_factory=lambda: [1, 2])
    extra_kinds: list[str] = field(default_factory=lambda: ["can", "carton"])
    #: Draws per seed until a scene passes the geometric checks and, before it is run, the
    #: feasibility check on the true geometry (:mod:`.feasibility`).
    max_draws: int = 40


@dataclass
class FridgeScenario:
    """Everything a refrigerator run is built from."""

    #: The station: robot, cabinet, eye-in-hand camera (defaults: ``refrigerator.yaml``).
    station: Scenario = field(default_factory=Scenario)
    #: The shelf the objects stand on.
    shelf: Shelf = field(default_factory=Shelf)
    #: The kinds of objects and their pools.
    kinds: list[ObjectKind] = field(default_factory=list)
    #: The object to fetch.
    goal: Goal = field(default_factory=Goal)
    #: Any number of obstacles on the shelf.
    obstacles: list[PlacedObject] = field(default_factory=list)
    #: Start of the tool centre point (m), the hand pointing into the refrigerator.
    start: list[float] = field(default_factory=lambda: [0.56, 0.0, 0.375])
    #: Navigation and grasp parameters.
    navigation: Navigation = field(default_factory=Navigation)
    #: The random layouts of ``evaluate``.
    layouts: Layouts = field(default_factory=Layouts)
    #: The eye-in-hand camera renders this many times the 416 px source size and averages it
    #: down (anti-aliasing, sub-pixel corners; the station's camera is scaled to match):
    #: 2 as calibrated, 1 renders 4x fewer pixels (fast tests).
    camera_supersample: int = 2
    #: Faults of the eye-in-hand camera (issue 18; all zero: a perfect camera). With any
    #: fault the obstacle detector uses a frame only when the next one, at the same rest
    #: pose, agrees with it (:class:`~kiel_drake.systems.navigation.ObstacleDetector`).
    camera_faults: CameraFaultsConfig = field(default_factory=CameraFaultsConfig)
    #: Where unused pool bodies wait (m): the first at this point, the next ones 0.25 m
    #: apart along −y, held still (joint locked) behind the robot, out of the camera's view.
    parking: list[float] = field(default_factory=lambda: [-0.9, 0.6, 0.0])

    def kind(self, name: str) -> ObjectKind:
        """The kind called ``name``; :class:`ScenarioError` listing the known ones."""
        for kind in self.kinds:
            if kind.name == name:
                return kind
        raise ScenarioError(f"unknown object kind '{name}' (kinds: "
                            f"{', '.join(k.name for k in self.kinds)})")

    def validate(self, where: str) -> None:
        """Raise :class:`ScenarioError` naming the field if a value is bad (module docstring;
        the scene's geometry is checked by :func:`~.scene.check_scenario`)."""
        _check_finite(self, where, "")
        _check_kinds(self, where)
        n = self.navigation
        for name in ("clearance", "approach", "step_length", "goal_tolerance", "approach_step",
                     "grip_opening", "lift", "lift_step", "max_time", "reach_tolerance"):
            if not getattr(n, name) > 0:
                raise ScenarioError(f"{where}: field 'navigation.{name}': must be positive, got "
                                    f"{getattr(n, name)}")
        for name in ("inaccuracy", "goal_radius", "max_wall", "noise_std", "circulation",
                     "hand_length", "hand_clearance", "merge_distance", "guard_distance",
                     "max_holds", "max_path", "final_zone", "min_support",
                     "support_radius",
                     "arrive_tolerance", "sense_every", "max_sensing", "sense_near",
                     "low_look", "low_retreat", "near_step"):
            if getattr(n, name) < 0:
                raise ScenarioError(f"{where}: field 'navigation.{name}': must be >= 0, got "
                                    f"{getattr(n, name)}")
        if not n.grip_opening < 0.08:
            raise ScenarioError(f"{where}: field 'navigation.grip_opening': the gripper opens "
                                f"at most 0.08 m, got {n.grip_opening}")
        s = self.shelf
        if not (s.depth > 0 and s.width > 0 and s.height > 0):
            raise ScenarioError(f"{where}: field 'shelf': depth, width and height must be "
                                "positive")
        if len(self.start) != 3:
            raise ScenarioError(f"{where}: field 'start': expected [x, y, z], got {self.start}")
        if self.camera_supersample not in (1, 2, 3, 4):
            raise ScenarioError(f"{where}: field 'camera_supersample': 1, 2, 3 or 4, got "
                                f"{self.camera_supersample}")
        self.camera_faults.validate(where, "camera_faults.")
        if len(self.parking) != 3:
            raise ScenarioError(f"{where}: field 'parking': expected [x, y, z], got "
                                f"{self.parking}")
        g = self.goal
        if g.source not in ("camera", "given"):
            raise ScenarioError(f"{where}: field 'goal.source': 'camera' or 'given', got "
                                f"'{g.source}'")
        if len(g.hint) != 2:
            raise ScenarioError(f"{where}: field 'goal.hint': expected [x, y], got {g.hint}")
        if not 0.01 <= g.mass <= 1.0:
            raise ScenarioError(f"{where}: field 'goal.mass': must lie in [0.01, 1] kg (the "
                                f"grip holds by friction), got {g.mass}")
        kind = self.kind(g.kind) if g.kind in [k.name for k in self.kinds] else None
        if kind is None:
            raise ScenarioError(f"{where}: field 'goal.kind': unknown kind '{g.kind}' (kinds: "
                                f"{', '.join(k.name for k in self.kinds)})")
        if not 0.05 <= g.grasp_height <= kind.height - 0.005:
            raise ScenarioError(f"{where}: field 'goal.grasp_height': must lie in [0.05, "
                                f"{kind.height - 0.005:.3f}] m (finger bottoms above the shelf,"
                                f" tool centre on the object), got {g.grasp_height}")
        _check_pools(self, where)


def _check_finite(node, where: str, path: str) -> None:
    """Every number of the behaviour's own fields finite (the station checks its own)."""
    if isinstance(node, Scenario):
        return
    if is_dataclass(node):
        for f in fields(node):
            _check_finite(getattr(node, f.name), where, f"{path}.{f.name}" if path else f.name)
    elif isinstance(node, list):
        for k, item in enumerate(node):
            _check_finite(item, where, f"{path}[{k}]")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ScenarioError(f"{where}: field '{path}': not a finite number ({node})")


def _check_kinds(scenario: FridgeScenario, where: str) -> None:
    names = [k.name for k in scenario.kinds]
    if not names:
        raise ScenarioError(f"{where}: field 'kinds': at least one object kind is needed")
    for i, k in enumerate(scenario.kinds):
        at = f"kinds[{i}]"
        if not k.name or names.count(k.name) > 1:
            raise ScenarioError(f"{where}: field '{at}.name': every kind needs a unique name, "
                                f"got '{k.name}'")
        if k.shape not in ("cylinder", "box"):
            raise ScenarioError(f"{where}: field '{at}.shape': 'cylinder' or 'box', got "
                                f"'{k.shape}'")
        if k.shape == "cylinder" and not 0.005 <= k.radius <= 0.15:
            raise ScenarioError(f"{where}: field '{at}.radius': must lie in [0.005, 0.15] m, "
                                f"got {k.radius}")
        if k.shape == "box" and (len(k.size) != 2 or not all(0.01 <= v <= 0.3 for v in k.size)):
            raise ScenarioError(f"{where}: field '{at}.size': two sizes in [0.01, 0.3] m, got "
                                f"{k.size}")
        if not 0.02 <= k.height <= scenario.shelf.height - 0.01:
            raise ScenarioError(f"{where}: field '{at}.height': must lie in [0.02, "
                                f"{scenario.shelf.height - 0.01:.2f}] m (under the cabinet's "
                                f"ceiling), got {k.height}")
        if k.neck and (k.shape != "cylinder" or len(k.neck) != 2 or not (
                0.002 <= k.neck[0] <= k.radius and 0.005 <= k.neck[1])
                or k.height + k.neck[1] > scenario.shelf.height - 0.01):
            raise ScenarioError(f"{where}: field '{at}.neck': [radius, height] of a cylinder's "
                                f"neck (radius up to the body's, under the ceiling), got "
                                f"{k.neck}")
        if not 0.01 <= k.mass <= 50.0:
            raise ScenarioError(f"{where}: field '{at}.mass': must lie in [0.01, 50] kg, got "
                                f"{k.mass}")
        for name in ("colour", "label_dark", "label_bright"):
            rgba = getattr(k, name)
            if len(rgba) != 4 or not all(0.0 <= v <= 1.0 for v in rgba):
                raise ScenarioError(f"{where}: field '{at}.{name}': RGBA, four values in [0, 1],"
                                    f" got {rgba}")
        if len(k.label) != 2 or not 0.0 <= k.label[0] < k.label[1] <= k.height:
            raise ScenarioError(f"{where}: field '{at}.label': [bottom, top] with 0 <= bottom "
                                f"< top <= height, got {k.label}")
        if not 0.005 <= k.contact_resolution <= 0.1:
            raise ScenarioError(f"{where}: field '{at}.contact_resolution': must lie in "
                                f"[0.005, 0.1] m, got {k.contact_resolution}")
        if not 0 <= k.pool <= 12:
            raise ScenarioError(f"{where}: field '{at}.pool': must lie in [0, 12], got {k.pool}")


def _check_pools(scenario: FridgeScenario, where: str) -> None:
    names = [k.name for k in scenario.kinds]
    for i, o in enumerate(scenario.obstacles):
        if o.kind not in names:
            raise ScenarioError(f"{where}: field 'obstacles[{i}].kind': unknown kind "
                                f"'{o.kind}' (kinds: {', '.join(names)})")
    wanted = [scenario.goal.kind] + [o.kind for o in scenario.obstacles]
    for k in scenario.kinds:
        if wanted.count(k.name) > k.pool:
            raise ScenarioError(f"{where}: field 'kinds[{names.index(k.name)}].pool': the scene "
                                f"needs {wanted.count(k.name)} '{k.name}' objects, the pool "
                                f"holds {k.pool}")
