"""The RX90 station (report §1.3, Fig. 1): plant, scene graph, renderer, cameras, controllers.

A scenario file (YAML, read with ``pydrake.common.yaml.yaml_load_typed`` into
:class:`Scenario`) names the model directives, the cameras (Drake ``CameraConfig``), the time
step and the flat scene objects. :func:`build_station` turns it into one Diagram::

                       ┌──────────────────────────┐
    rx90.position ────→│                          │──→ rx90.state
    gripper.position ─→│         station          │──→ gripper.state
                       │ (MultibodyPlant +        │──→ <camera>.rgba   (one per camera)
                       │  SceneGraph + VTK +      │──→ body_poses      (for measuring only)
                       │  cameras + controllers)  │──→ contact_results
                       └──────────────────────────┘

Joint-level control: the plant is discrete (SAP), and every arm and finger actuator carries
PD gains (``PdControllerGains``), so the plant integrates the PD law implicitly. That stays
stable with stiff gains at 2 ms (the table scenario) and 4 ms (spanner, refrigerator), which
an explicit InverseDynamicsController would not without a smaller step and a slower
simulation. A block carried in the fingers creeps in the grasp by about twice as much at 4 ms
(0.15 against 0.07 mm over a pick and place), which the table's calibration by robot
placements feels; the spanner and refrigerator figures at 4 ms are within a few hundredths
of a millimetre of those at 2 ms (the scenario files list them).
A gravity-compensation feed-forward (Drake's ``InverseDynamics`` in ``kGravityCompensation``
mode on the station's plant, in C++: the free scene objects do not load the arm's joints) is
added to the actuation, so position errors under the arm's own 110 kg stay sub-millimetre.
The desired velocities come from a ``StateInterpolatorWithDiscreteDerivative``.

``rx90.position`` (6): desired joint angles. ``gripper.position`` (1): desired opening (m,
0–0.08). ``rx90.state`` (12): measured q, v. ``gripper.state`` (2): measured opening and its
rate. ``body_poses`` is for measuring results only and is never wired into a control loop.

Cameras: one ``RgbdSensor`` (colour only) per ``CameraConfig``, built as ``ApplyCameraConfig``
builds it but without its LCM image publisher, which rendered every camera at its ``fps``
whether any system looked or not. ``<camera>.rgba`` is rendered when it is evaluated: the
vision systems evaluate it at their own period (0.1 s, the scenarios' 10 Hz ``fps``).
"""


import copy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.geometry import (
    AddCompliantHydroelasticProperties,
    AddContactMaterial,
    AddRigidHydroelasticProperties,
    CollisionFilterDeclaration,
    GeometrySet,
    MakeRenderEngineVtk,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    ProximityProperties,
    RenderEngineVtkParams,
    Role,
    RoleAssign,
    Sphere,
)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import (
    GetScopedFrameByName,
    ModelDirective,
    ModelDirectives,
    Parser,
    ProcessModelDirectives,
)
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import BodyIndex, PdControllerGains
from pydrake.systems.controllers import InverseDynamics
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import (
    Demultiplexer,
    MatrixGain,
    StateInterpolatorWithDiscreteDerivative,
)
from pydrake.systems.sensors import CameraConfig, RgbdSensor

from kiel_drake.robot.objects import FlatObjectSpec
from kiel_drake.robot.package import add_package, models_dir
from kiel_drake.robot.scenario_checks import ScenarioError

__all__ = [
    "ScenarioError",
    "SceneObject",
    "Scenario",
    "load_scenario",
    "build_station",
    "Renderers",
    "default_scenario_path",
    "ARM_GAINS",
    "FINGER_GAINS",
    "GRIPPER_MAX_OPENING",
]

#: (kp, kd) per arm joint: stiff enough for sub-millimetre tracking, critically damped-ish.
ARM_GAINS = ((1.5e5, 3.0e3), (1.5e5, 3.0e3), (8.0e4, 1.5e3), (8.0e3, 80.0), (8.0e3, 80.0),
             (3.0e3, 20.0))
#: (kp, kd) of the finger drive (the right finger mimics the left): commanded shut, 600 N/m
#: squeezes a 40 mm block with about 12 N per finger, enough to hold 0.2 kg by friction.
FINGER_GAINS = (600.0, 10.0)
GRIPPER_MAX_OPENING = 0.08


@dataclass
class SceneObject:
    """A flat object lying on the table.

    ``shape`` names an outline in :data:`kiel_drake.vision.shapes.SHAPES`; alternatively
    ``outline`` gives one explicitly (m, counter-clockwise). ``pose`` is (x, y, yaw) on the
    table top in world coordinates (m, m, rad); ``scale`` scales the outline.
    """

    name: str = ""
    shape: str = ""
    outline: list[list[float]] = field(default_factory=list)
    pose: list[float] = field(default_factory=lambda: [0.6, 0.0, 0.0])
    scale: float = 1.0
    height: float = 0.02
    color: list[float] = field(default_factory=lambda: [0.92, 0.9, 0.85, 1.0])
    z: float = 0.0

    def spec(self) -> FlatObjectSpec:
        if self.outline:
            outline = np.asarray(self.outline, dtype=float)
        elif self.shape:
            from kiel_drake.vision.shapes import SHAPES

            if self.shape not in SHAPES:
                raise ScenarioError(
                    f"object '{self.name}': unknown shape '{self.shape}' "
                    f"(known: {', '.join(sorted(SHAPES))})"
                )
            outline = np.asarray(SHAPES[self.shape], dtype=float)
        else:
            raise ScenarioError(f"object '{self.name}' needs a shape or an outline")
        return FlatObjectSpec(self.name, outline * self.scale, self.height)


@dataclass
class Scenario:
    """Everything the station is built from (see ``models/scenarios/table.yaml``)."""

    directives: list[ModelDirective] = field(default_factory=list)
    cameras: list[CameraConfig] = field(default_factory=list)
    time_step: float = 0.002
    #: SAP's near-rigid threshold β (Drake's ``MultibodyPlantConfig``; Drake's default 1):
    #: contacts stiffer than the step resolves are regularised by β²; the table scenes use
    #: 0.5 (``table.yaml``: the objects' feet then sink 0.01 mm, not 0.1 mm).
    sap_near_rigid_threshold: float = 1.0
    table_height: float = 0.0
    q0: list[float] = field(default_factory=lambda: [0.0] * 6)
    gripper_opening0: float = 0.06
    objects: list[SceneObject] = field(default_factory=list)
    #: The finger plates' hydroelastic contact: "compliant" (as ``gripper.urdf`` declares
    #: them) or "rigid" (metal plates; every object they grasp is compliant, so a grasp
    #: still has contact patches). See :func:`_set_finger_contact`.
    finger_contact: str = "compliant"

    def validate(self, where: str, prefix: str = "") -> None:
        """Refuse values the station cannot be built from (:class:`ScenarioError` naming
        the field), before anything is simulated. ``prefix`` is this scenario's own field
        path inside a behaviour's scenario (e.g. ``"station."``)."""
        from kiel_drake.robot.kinematics import Q_LOWER, Q_UPPER
        from kiel_drake.robot.scenario_checks import (
            check_camera,
            check_number,
            check_vector,
            fail,
        )

        if not self.directives:
            fail(where, f"{prefix}directives", "no model directives")
        check_number(self.time_step, where, f"{prefix}time_step", low=0.0, high=0.01,
                     low_open=True)
        check_number(self.sap_near_rigid_threshold, where,
                     f"{prefix}sap_near_rigid_threshold", low=0.0, high=1.0, low_open=True)
        check_number(self.table_height, where, f"{prefix}table_height", low=-1.0, high=1.0)
        q0 = check_vector(self.q0, where, f"{prefix}q0", 6)
        outside = [k for k in range(6) if not Q_LOWER[k] <= q0[k] <= Q_UPPER[k]]
        if outside:
            fail(where, f"{prefix}q0", f"joint {outside[0] + 1} at {q0[outside[0]]:.3f} rad is "
                 "outside the RX90's joint limits")
        check_number(self.gripper_opening0, where, f"{prefix}gripper_opening0", low=0.0,
                     high=GRIPPER_MAX_OPENING)
        if self.finger_contact not in FINGER_CONTACTS:
            fail(where, f"{prefix}finger_contact",
                 f"one of {', '.join(FINGER_CONTACTS)}, got {self.finger_contact!r}")
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            fail(where, f"{prefix}cameras", f"camera names must be unique, got {names}")
        for k, camera in enumerate(self.cameras):
            check_camera(camera, where, f"{prefix}cameras[{k}]")
        seen = set()
        for k, obj in enumerate(self.objects):
            field_name = f"{prefix}objects[{k}]"
            if not obj.name or obj.name in seen:
                fail(where, f"{field_name}.name", f"every object needs a unique name, got "
                     f"'{obj.name}'")
            seen.add(obj.name)
            check_vector(obj.pose, where, f"{field_name}.pose", 3)
            check_number(obj.height, where, f"{field_name}.height", low=0.001, high=0.5)
            check_number(obj.scale, where, f"{field_name}.scale", low=0.0, low_open=True,
                         high=10.0)
            check_number(obj.z, where, f"{field_name}.z", low=-1.0, high=1.0)
            colour = check_vector(obj.color, where, f"{field_name}.color", 4)
            if np.any((colour < 0) | (colour > 1)):
                fail(where, f"{field_name}.color", "RGBA values must lie in [0, 1]")


def default_scenario_path(name: str = "table") -> Path:
    """Path of a scenario shipped in ``models/scenarios``."""
    return models_dir() / "scenarios" / f"{name}.yaml"


def load_scenario(path: str | Path | None = None, *, text: str | None = None) -> Scenario:
    """Read a scenario from a YAML file (or ``text``); raises :class:`ScenarioError` if bad."""
    if text is None:
        path = Path(path) if path is not None else default_scenario_path()
        if path.is_dir():
            raise ScenarioError(f"scenario file {path} is a directory, not a file")
        if not path.is_file():
            raise ScenarioError(f"scenario file not found: {path}")
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise ScenarioError(f"cannot read scenario file {path}: {err}") from None
    where = str(path) if path is not None else "scenario text"
    if not text.strip():
        raise ScenarioError(f"{where}: the scenario is empty")
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text)
    except Exception as err:  # yaml_load_typed raises RuntimeError with a long message
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ScenarioError(f"{where}: malformed scenario: {first}") from None
    _validate(scenario, where)
    return scenario


def _validate(scenario: Scenario, where: str) -> None:
    scenario.validate(where)


def _contact_properties(friction: float = 1.0) -> ProximityProperties:
    """Compliant-hydroelastic contact: a patch, not one point, so blocks lie flat and grasps
    hold."""
    props = ProximityProperties()
    AddCompliantHydroelasticProperties(resolution_hint=0.01, hydroelastic_modulus=1e7,
                                       properties=props)
    AddContactMaterial(
        dissipation=3.0,
        friction=CoulombFriction(friction, friction),
        properties=props,
    )
    return props


# Flat objects stand on small spheres under the corners of their convex hull (point contact)
# where they lie on what is fixed in the world (the table), and touch the fingers and each
# other (a part put on another, a block on a riser) through compliant-hydroelastic prisms;
# collision filters keep the feet off everything that moves and the prisms off everything
# fixed (:func:`_filter_feet_and_prisms`). With each prism's bottom on the table as a
# hydroelastic patch, the arrangement's five-object table cost 1.5 ms of every 2 ms step at
# rest (about 180 contact polygons for SAP; 0.18 ms without objects); on feet it is 0.35 ms.
# SAP treats the feet as near rigid (any stiffness above ~13 N/m is, for parts of 20-40 g at
# 2 ms), so their sink is set by the regularisation: 0.1 mm with Drake's defaults, 0.012 mm
# and level to 0.01° without relaxation time and with ``sap_near_rigid_threshold: 0.5``
# (table.yaml), about where the hydroelastic patches held them (0.01-0.04 mm).
FOOT_RADIUS = 0.0005
FOOT_STIFFNESS = 1.0e6  # N/m per foot (point contact); SAP treats it as near rigid


def _foot_properties(friction: float = 1.0) -> ProximityProperties:
    """Point contact (no hydroelastic representation) for an object's feet; no relaxation
    time (SAP's near-rigid regime damps them), which halves their sink."""
    props = ProximityProperties()
    AddContactMaterial(dissipation=3.0, point_stiffness=FOOT_STIFFNESS,
                       friction=CoulombFriction(friction, friction), properties=props)
    props.AddProperty("material", "relaxation_time", 0.0)
    return props


def add_flat_object(plant: MultibodyPlant, obj: SceneObject, table_height: float
                    ) -> tuple[list, list]:
    """Add ``obj`` to ``plant`` as a free body with its default pose on the table: its
    convex prisms (hydroelastic) and its feet (point contact). Returns the geometry ids
    (prisms, feet) for :func:`_filter_feet_and_prisms`."""
    spec = obj.spec()
    instance = plant.AddModelInstance(obj.name)
    body = plant.AddRigidBody(obj.name, instance, spec.spatial_inertia())
    plant.RegisterVisualGeometry(
        body, RigidTransform(), spec.visual_mesh(), f"{obj.name}_visual", np.asarray(obj.color)
    )
    prisms = [plant.RegisterCollisionGeometry(body, RigidTransform(), piece,
                                              f"{obj.name}_collision{k}", _contact_properties())
              for k, piece in enumerate(spec.collision_pieces())]
    feet = [plant.RegisterCollisionGeometry(body, RigidTransform(centre), Sphere(FOOT_RADIUS),
                                            f"{obj.name}_foot{k}", _foot_properties())
            for k, centre in enumerate(spec.contact_feet(FOOT_RADIUS))]
    x, y, yaw = obj.pose
    plant.SetDefaultFloatingBaseBodyPose(
        body, RigidTransform(RollPitchYaw(0, 0, yaw), [x, y, table_height + obj.z])
    )
    return prisms, feet


def _filter_feet_and_prisms(plant: MultibodyPlant, scene_graph, prisms: list, feet: list
                            ) -> None:
    """Feet touch only geometry fixed in the world; prisms touch only what moves."""
    if not feet:
        return
    fixed, moving = [], []
    for index in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(index))
        (fixed if plant.IsAnchored(body) else moving).extend(
            plant.GetCollisionGeometriesForBody(body))
    filters = scene_graph.collision_filter_manager()
    filters.Apply(CollisionFilterDeclaration()
                  .ExcludeBetween(GeometrySet(feet), GeometrySet(moving))
                  .ExcludeBetween(GeometrySet(prisms), GeometrySet(fixed)))


#: The finger plates' contact models (:attr:`Scenario.finger_contact`).
FINGER_CONTACTS = ("compliant", "rigid")


def _set_finger_contact(plant: MultibodyPlant, scene_graph, gripper, kind: str) -> None:
    """Make the finger plates rigid hydroelastic (``kind == "rigid"``; friction and
    dissipation kept), or leave them as ``gripper.urdf`` declares them.

    Measured in the pick-and-place loop: with compliant plates the held phase cost five
    times as much per simulated second as free motion (two compliant-compliant contact
    surfaces of about 22 faces each, 0.9-1.4 ms a 2 ms step), with rigid ones 2.4 times;
    ``evaluate arrange --trials 20`` gave the same figures with either (20/20, 0.63 mm).
    The spanner's handle, turned through contact, slipped in rigid plates (2 of 6 trials
    off the path), so its scenario keeps them compliant."""
    if kind == "compliant":
        return
    inspector = scene_graph.model_inspector()
    for name in ("left_finger", "right_finger"):
        for gid in plant.GetCollisionGeometriesForBody(plant.GetBodyByName(name, gripper)):
            old = inspector.GetProximityProperties(gid)
            props = ProximityProperties()
            for group in old.GetGroupNames():
                if group == "hydroelastic":
                    continue
                for key in old.GetPropertiesInGroup(group):
                    props.AddProperty(group, key, old.GetProperty(group, key))
            AddRigidHydroelasticProperties(properties=props)
            scene_graph.AssignRole(plant.get_source_id(), gid, props, RoleAssign.kReplace)


def _apply_gains(plant: MultibodyPlant, instance, gains) -> None:
    actuators = [
        plant.get_joint_actuator(index)
        for index in plant.GetJointActuatorIndices()
        if plant.get_joint_actuator(index).model_instance() == instance
    ]
    for actuator, (kp, kd) in zip(actuators, gains, strict=True):
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))


def _gravity_selection(plant: MultibodyPlant, rx90, gripper) -> np.ndarray:
    """(7, nv) matrix taking the plant's generalized forces to the arm's six actuators and
    the finger drive; one drive moves both fingers (mimic joint), so it carries both."""
    rows = np.zeros((7, plant.num_velocities()))
    arm = [plant.get_joint(j) for j in plant.GetJointIndices(rx90)
           if plant.get_joint(j).num_velocities() == 1]
    fingers = [plant.get_joint(j) for j in plant.GetJointIndices(gripper)
               if plant.get_joint(j).num_velocities() == 1]
    if len(arm) != 6 or len(fingers) != 2:
        raise ScenarioError(f"expected 6 arm and 2 finger joints, got {len(arm)} and "
                            f"{len(fingers)}")
    for k, joint in enumerate(arm):
        rows[k, joint.velocity_start()] = 1.0
    for joint in fingers:
        rows[6, joint.velocity_start()] = 1.0
    return rows


def _add_camera(builder: DiagramBuilder, plant: MultibodyPlant, scene_graph,
                config: CameraConfig) -> RgbdSensor:
    """An RgbdSensor (colour only) as ``ApplyCameraConfig`` builds it, without its LCM
    image publisher.

    ``ApplyCameraConfig`` always adds a publisher that renders and sends every image at the
    camera's ``fps``, whether anything reads it or not; that cost more wall time than the
    physics in the camera scenes. Here the image is rendered when a system evaluates the
    ``<camera>.rgba`` port: the vision systems do so at their own period (10 Hz, the
    camera's ``fps``), so every rendered image is one a vision system looks at.
    """
    config = copy.deepcopy(config)
    config.depth = False
    config.label = False
    _validate_camera(config)
    if not scene_graph.HasRenderer(config.renderer_name):
        scene_graph.AddRenderer(config.renderer_name,
                                MakeRenderEngineVtk(_renderer_params(config)))
    color, depth = config.MakeCameras()
    base = (GetScopedFrameByName(plant, config.X_PB.base_frame) if config.X_PB.base_frame
            else plant.world_frame())
    X_BS = base.GetFixedPoseInBodyFrame() @ config.X_PB.GetDeterministicValue()
    parent = plant.GetBodyFrameIdOrThrow(base.body().index())
    sensor = builder.AddNamedSystem(f"rgbd_sensor_{config.name}",
                                    RgbdSensor(parent, X_BS, color, depth))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor


def _renderer_params(config: CameraConfig) -> RenderEngineVtkParams:
    """The VTK engine's parameters for ``config``: its own, cleared to its background."""
    renderer = config.renderer_class
    params = renderer if isinstance(renderer, RenderEngineVtkParams) else \
        RenderEngineVtkParams()
    params = copy.deepcopy(params)
    params.default_clear_color = np.asarray(config.background.rgba)[:3]
    return params


class Renderers:
    """The station's render engines taken out of a Context while no camera looks, and put
    back before one does.

    SceneGraph moves every perception geometry of every render engine on every pose update,
    that is on every physics step (Drake's ``GeometryState::FinalizePoseUpdate``), whether
    anything renders or not. In the pick-place station (17 perception geometries) that was
    0.1-0.18 ms of a 0.15-0.34 ms step while the arm moved alone, a quarter of the loop's
    wall time for the one image it renders. A loop that renders seldom calls :meth:`off`
    after resetting its Context and :meth:`on` before it evaluates a ``<camera>.rgba``:
    each engine is removed from the Context's copy of the model
    (``SceneGraph.RemoveRenderer(context, name)``) and later added anew with the parameters
    it was built with (about 10 ms, and the first image after it about 15 ms more). The
    physics never reads a render engine, so the trial is the same either way.
    """

    def __init__(self, station: Diagram, cameras: list[CameraConfig]) -> None:
        self._station = station
        self._scene_graph = station.GetSubsystemByName("scene_graph")
        self._params: dict[str, RenderEngineVtkParams] = {}
        for config in cameras:
            self._params.setdefault(config.renderer_name, _renderer_params(config))

    def _context(self, root_context):
        return self._scene_graph.GetMyMutableContextFromRoot(root_context)

    def are_on(self, root_context) -> bool:
        """Whether every engine is in the Context (cameras can render)."""
        context = self._context(root_context)
        return all(self._scene_graph.HasRenderer(context, name) for name in self._params)

    def off(self, root_context) -> None:
        """Remove the engines from the Context (no camera of the station can render)."""
        context = self._context(root_context)
        for name in self._params:
            if self._scene_graph.HasRenderer(context, name):
                self._scene_graph.RemoveRenderer(context, name)

    def on(self, root_context) -> None:
        """Put the engines back, each built as the station built it."""
        context = self._context(root_context)
        added = False
        for name, params in self._params.items():
            if not self._scene_graph.HasRenderer(context, name):
                self._scene_graph.AddRenderer(context, name, MakeRenderEngineVtk(params))
                added = True
        if added:
            # A new engine holds the geometry where it was registered until the next pose
            # update, which the cache skips while the plant's positions stay the same:
            # writing them back (unchanged) makes it run.
            plant = self._station.GetSubsystemByName("plant")
            plant_context = plant.GetMyMutableContextFromRoot(root_context)
            plant.SetPositions(plant_context, plant.GetPositions(plant_context))


def _validate_camera(config: CameraConfig) -> None:
    renderer = config.renderer_class
    if not (isinstance(renderer, RenderEngineVtkParams) or renderer in ("", "RenderEngineVtk")):
        raise ScenarioError(f"only the VTK renderer is supported, got {renderer!r}")
    if config.width <= 0 or config.height <= 0:
        raise ScenarioError(f"image size must be positive, got {config.width}x{config.height}")
    if not config.fps > 0:
        raise ScenarioError(f"fps must be positive, got {config.fps}")
    if not 0 < config.clipping_near < config.clipping_far:
        raise ScenarioError("clipping planes must satisfy 0 < near < far")


def build_station(
    scenario: Scenario, *, meshcat=None, name: str = "station"
) -> Diagram:
    """Build the station Diagram described by ``scenario`` (ports: see the module docstring)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=scenario.time_step, discrete_contact_approximation="sap",
                             sap_near_rigid_threshold=scenario.sap_near_rigid_threshold,
                             use_sampled_output_ports=False),
        builder,
    )
    plant.set_name("plant")
    parser = Parser(plant)
    add_package(parser)
    try:
        ProcessModelDirectives(ModelDirectives(directives=scenario.directives), plant, parser)
    except Exception as err:
        raise ScenarioError(f"model directives failed: {str(err).splitlines()[0]}") from None
    prisms, feet = [], []
    for obj in scenario.objects:
        pieces, legs = add_flat_object(plant, obj, scenario.table_height)
        prisms += pieces
        feet += legs
    rx90 = plant.GetModelInstanceByName("rx90")
    gripper = plant.GetModelInstanceByName("gripper")
    _apply_gains(plant, rx90, ARM_GAINS)
    _apply_gains(plant, gripper, (FINGER_GAINS,))
    plant.Finalize()
    _filter_feet_and_prisms(plant, scene_graph, prisms, feet)
    _set_finger_contact(plant, scene_graph, gripper, scenario.finger_contact)

    q0 = np.asarray(scenario.q0, dtype=float)
    plant.SetDefaultPositions(rx90, q0)
    half = 0.5 * float(np.clip(scenario.gripper_opening0, 0.0, GRIPPER_MAX_OPENING))
    plant.SetDefaultPositions(gripper, [half, half])

    # Desired states from desired positions.
    arm_interp = builder.AddNamedSystem(
        "rx90.interpolator",
        StateInterpolatorWithDiscreteDerivative(
            6, scenario.time_step, suppress_initial_transient=True
        ),
    )
    builder.Connect(arm_interp.get_output_port(), plant.get_desired_state_input_port(rx90))
    builder.ExportInput(arm_interp.get_input_port(), "rx90.position")

    opening_to_fingers = builder.AddNamedSystem("gripper.split", MatrixGain(np.array([[0.5]])))
    finger_interp = builder.AddNamedSystem(
        "gripper.interpolator",
        StateInterpolatorWithDiscreteDerivative(
            1, scenario.time_step, suppress_initial_transient=True
        ),
    )
    builder.Connect(opening_to_fingers.get_output_port(), finger_interp.get_input_port())
    builder.Connect(finger_interp.get_output_port(), plant.get_desired_state_input_port(gripper))
    builder.ExportInput(opening_to_fingers.get_input_port(), "gripper.position")

    # Gravity-compensation feed-forward: Drake's InverseDynamics on the station's own plant
    # (the free scene objects do not load the arm's joints), selected for the actuators.
    gravity = builder.AddNamedSystem(
        "gravity_compensation",
        InverseDynamics(plant, InverseDynamics.InverseDynamicsMode.kGravityCompensation))
    builder.Connect(plant.get_state_output_port(), gravity.get_input_port_estimated_state())
    to_actuators = builder.AddNamedSystem(
        "gravity_to_actuators", MatrixGain(_gravity_selection(plant, rx90, gripper)))
    builder.Connect(gravity.get_output_port_generalized_force(), to_actuators.get_input_port())
    split = builder.AddNamedSystem("gravity_split", Demultiplexer([6, 1]))
    builder.Connect(to_actuators.get_output_port(), split.get_input_port())
    builder.Connect(split.get_output_port(0), plant.get_actuation_input_port(rx90))
    builder.Connect(split.get_output_port(1), plant.get_actuation_input_port(gripper))

    # Measured state.
    builder.ExportOutput(plant.get_state_output_port(rx90), "rx90.state")
    finger_state = builder.AddNamedSystem(
        "gripper.state_to_opening", MatrixGain(np.array([[1.0, 1.0, 0, 0], [0, 0, 1.0, 1.0]]))
    )
    builder.Connect(plant.get_state_output_port(gripper), finger_state.get_input_port())
    builder.ExportOutput(finger_state.get_output_port(), "gripper.state")
    builder.ExportOutput(plant.get_body_poses_output_port(), "body_poses")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")

    # Cameras: an RgbdSensor each, rendering when a vision system evaluates its image.
    for config in scenario.cameras:
        try:
            sensor = _add_camera(builder, plant, scene_graph, config)
        except Exception as err:
            raise ScenarioError(f"camera '{config.name}': {str(err).splitlines()[0]}") from None
        builder.ExportOutput(sensor.color_image_output_port(), f"{config.name}.rgba")

    if meshcat is not None:
        # 20 Hz is plenty to watch, and keeps a recorded episode's page small.
        MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat,
            MeshcatVisualizerParams(role=Role.kIllustration, publish_period=0.05),
        )
    diagram = builder.Build()
    diagram.set_name(name)
    return diagram


def project_to_overhead_image(scenario: Scenario, xy: np.ndarray, z: float,
                              camera: int = 0) -> np.ndarray:
    """Image points (u, v) of table points (x, y) at height z, through a downward camera.

    For measuring only (ground truth in the image), never for the loop. Uses the
    intrinsics Drake reports; Drake puts the centre of pixel i at i + 0.5 (OpenCV at i), so
    half a pixel is subtracted. Valid for the scenarios' cameras looking straight down with
    image u along world x and v along world −y (``rotation: !Rpy {deg: [180, 0, 0]}``).
    """
    config = scenario.cameras[camera]
    intrinsics = config.MakeCameras()[0].core().intrinsics()
    c = config.X_PB.translation
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    depth = c[2] - z
    u = intrinsics.center_x() - 0.5 + intrinsics.focal_x() * (xy[:, 0] - c[0]) / depth
    v = intrinsics.center_y() - 0.5 - intrinsics.focal_y() * (xy[:, 1] - c[1]) / depth
    return np.c_[u, v]


def station_plant(station: Diagram) -> MultibodyPlant:
    """The MultibodyPlant inside a station (for setting poses and measuring results)."""
    return station.GetSubsystemByName("plant")
