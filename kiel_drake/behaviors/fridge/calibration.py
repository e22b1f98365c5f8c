"""Learning to reconstruct from optical flow on rendered images (report §4.3 items 1–3).

1. The eye-in-hand camera (``models/scenarios/dot_sheet.yaml``: wide angle, 75° field of
   view, barrel distortion k1 = −0.3, k2 = 0.1 applied by
   :class:`~kiel_drake.systems.camera.GreyCamera`) points straight down at a sheet of dots on
   the floor and backs off it in 12 steps of 50 mm (camera 0.12 … 0.72 m above the sheet:
   from 0.12 m, so that obstacles as near as the front of the shelf seen from the start
   are in the trained range; issue #14 — from 0.2 m, points at 0.14–0.19 m came back
   17 mm off in the median, now 3.4 mm; the marker dot seen from 0.12 m covers up to 8 %
   of the image).
   At each step the arm is placed at the joint angles of the analytic IK (kinematically:
   nothing touches, so the settled state of a simulated move is exactly that), the image is
   rendered by Drake's VTK renderer and the dots are extracted
   (:mod:`kiel_drake.vision.calibration_dots`).
2./3. The dots' 3D positions relative to each camera come from the robot's forward
   kinematics of the joint angles plus the known sheet (dot pitch, marker at its origin);
   for each pair of successive steps the dots seen in both images give a
   :class:`~kiel_drake.learning.hme.FlowSample`; the HME is trained on them and saved with
   :mod:`kiel_drake.store`.

The benchmark renders a held-out sequence (camera shifted by half a dot pitch sideways,
depths half-way between the training depths) and compares the HME with one global RBF
network and pinhole triangulation that ignores the distortion.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from kiel_drake.learning.hme import (
    FlowSample,
    GlobalRBFReconstructor,
    HMEReconstructor,
    pinhole_reconstruct,
)
from kiel_drake.robot.kinematics import forward_kinematics, inverse_kinematics
from kiel_drake.robot.station import build_station, default_scenario_path, load_scenario
from kiel_drake.robot.station import station_plant as _station_plant
from kiel_drake.systems.camera import GreyCamera
from kiel_drake.vision.calibration_dots import detect_dots, find_marker, grid_indices

__all__ = [
    "IMAGE_SIZE",
    "RENDER_SIZE",
    "FOCAL",
    "K1",
    "K2",
    "X_FC",
    "K_NOMINAL",
    "make_grey_camera",
    "camera_pose",
    "q_for_camera_down",
    "SHEET_ORIGIN",
    "SHEET_PITCH",
    "KinematicRenderer",
    "CalibrationSequence",
    "record_calibration",
    "train_reconstructor",
    "reconstruction_rows",
]

#: Output image of the eye-in-hand camera (pixels), rendered size and focal length (px).
IMAGE_SIZE = 320
RENDER_SIZE = 416
FOCAL = 0.5 * IMAGE_SIZE / np.tan(np.radians(37.5))  # 75° field of view: 208.5 px
K1, K2 = -0.3, 0.1
#: Pose of the camera in the flange frame F (scenario X_PB): 70 mm off the tool axis.
X_FC = RigidTransform(RotationMatrix.MakeZRotation(-np.pi / 2.0), [-0.07, 0.0, 0.105])
#: Pinhole camera matrix of the output image (distortion ignored).
K_NOMINAL = np.array(
    [[FOCAL, 0.0, (IMAGE_SIZE - 1) / 2.0], [0.0, FOCAL, (IMAGE_SIZE - 1) / 2.0], [0, 0, 1.0]]
)
#: The dot sheet (models/scenes/dot_sheet.sdf): origin in the world, pitch, dot top height.
SHEET_ORIGIN = np.array([0.60, 0.0, 0.001])
SHEET_PITCH = 0.04
_Q_DOWN = np.array([0.0, 0.3, 1.5, 0.0, 1.3, 0.0])


def make_grey_camera(seed: int = 0, noise_std: float = 1.0, supersample: int = 2
                     ) -> GreyCamera:
    """The wide-angle eye-in-hand camera model (§4.3: 4.2 mm lens, barrel distortion).

    The renderer draws ``supersample`` × :data:`RENDER_SIZE` pixels (the station's camera
    must be that size, ``refrigerator.yaml``: 832 for 2). (The closed loop uses
    ``noise_std=0`` here and adds the noise with
    :class:`~kiel_drake.systems.navigation.SeededImageNoise`, whose noise is a function of
    the Context: GreyCamera's generator lives in the system object.)
    """
    return GreyCamera(
        width=IMAGE_SIZE, height=IMAGE_SIZE, focal=FOCAL, k1=K1, k2=K2, noise_std=noise_std,
        seed=seed, source_size=(RENDER_SIZE, RENDER_SIZE), supersample=supersample,
    )


class KinematicRenderer:
    """Renders the hand camera with the arm placed at given joint angles (no dynamics)."""

    def __init__(self, scenario_name: str = "dot_sheet", *, scenario=None, seed: int = 0,
                 noise_std: float = 1.0) -> None:
        sc = scenario if scenario is not None else load_scenario(
            default_scenario_path(scenario_name))
        self.station = build_station(sc)
        self.context = self.station.CreateDefaultContext()
        self.plant = _station_plant(self.station)
        self.rx90 = self.plant.GetModelInstanceByName("rx90")
        self.grey = make_grey_camera(seed, noise_std)
        self.station.GetInputPort("gripper.position").FixValue(self.context, [0.08])

    def image(self, q: np.ndarray) -> np.ndarray:
        """Grey, distorted hand-camera image with the arm at ``q``."""
        pc = self.plant.GetMyMutableContextFromRoot(self.context)
        self.plant.SetPositions(pc, self.rx90, np.asarray(q, dtype=float))
        self.station.GetInputPort("rx90.position").FixValue(self.context, q)
        rgba = self.station.GetOutputPort("hand.rgba").Eval(self.context)
        return self.grey.convert(np.asarray(rgba.data))


def camera_pose(q: np.ndarray) -> RigidTransform:
    """X_WC of the eye-in-hand camera from the forward kinematics of ``q``."""
    return forward_kinematics(q) @ X_FC


def q_for_camera_down(p_camera: np.ndarray) -> np.ndarray:
    """Joint angles putting the camera at ``p_camera``, looking straight down."""
    R_WF = RotationMatrix.MakeXRotation(np.pi)
    p_flange = np.asarray(p_camera) - R_WF.matrix() @ X_FC.translation()
    return inverse_kinematics(RigidTransform(R_WF, p_flange), _Q_DOWN)[0]


@dataclass
class CalibrationSequence:
    """Images, dots and training pairs of one calibration run (§4.3 items 1–2)."""

    heights: np.ndarray
    images: list[np.ndarray] = field(default_factory=list)
    dots: list[np.ndarray] = field(default_factory=list)
    ids: list[np.ndarray] = field(default_factory=list)
    poses: list[RigidTransform] = field(default_factory=list)
    pairs: list[FlowSample] = field(default_factory=list)
    seconds: float = 0.0


def _associate(image: np.ndarray, X_WC: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    # Dots up to 8 % of the image: the marker dot seen from 0.12 m (near obstacles).
    centres, areas = detect_dots(image, max_area=int(0.08 * image.shape[0] * image.shape[1]))
    marker = find_marker(centres, areas)
    if marker is None:
        raise RuntimeError("calibration: the marker dot is not in view")
    R_CW = X_WC.rotation().inverse().matrix()
    ai = (R_CW @ [1.0, 0.0, 0.0])[:2]
    aj = (R_CW @ [0.0, 1.0, 0.0])[:2]
    g = grid_indices(centres, marker, ai, aj)
    ok = g[:, 0] > -10**6
    return centres[ok], g[ok]


def record_calibration(
    *,
    n_steps: int = 12,
    step: float = 0.05,
    start: float = 0.12,
    offset: tuple[float, float] = (0.007, -0.004),
    renderer: KinematicRenderer | None = None,
    seed: int = 0,
) -> CalibrationSequence:
    """Take the images of the camera backing off the dot sheet and build the pairs (§4.3)."""
    if n_steps < 1 or step <= 0 or start <= 0.05:
        raise ValueError("need n_steps >= 1, step > 0 and start > 0.05 m")
    t0 = time.perf_counter()
    r = renderer or KinematicRenderer("dot_sheet", seed=seed)
    heights = start + step * np.arange(n_steps + 1)
    seq = CalibrationSequence(heights=heights)
    for h in heights:
        q = q_for_camera_down([SHEET_ORIGIN[0] + offset[0], SHEET_ORIGIN[1] + offset[1],
                                SHEET_ORIGIN[2] + h])
        img = r.image(q)
        X_WC = camera_pose(q)  # from the joint angles (forward kinematics), not the renderer
        uv, ids = _associate(img, X_WC)
        seq.images.append(img)
        seq.dots.append(uv)
        seq.ids.append(ids)
        seq.poses.append(X_WC)
    for s in range(n_steps):
        a = {tuple(k): n for n, k in enumerate(seq.ids[s])}
        both = [(a[tuple(k)], n) for n, k in enumerate(seq.ids[s + 1]) if tuple(k) in a]
        if not both:
            continue
        i1, i2 = (np.array(v) for v in zip(*both, strict=True))
        ij = seq.ids[s + 1][i2].astype(float)
        p_W = SHEET_ORIGIN + np.column_stack([ij * SHEET_PITCH, np.zeros(len(ij))])
        p_C = (seq.poses[s + 1].inverse().multiply(p_W.T)).T
        seq.pairs.append(FlowSample(seq.dots[s][i1], seq.dots[s + 1][i2], p_C))
    seq.seconds = time.perf_counter() - t0
    return seq


def train_reconstructor(seq: CalibrationSequence, seed: int = 0, n_jobs: int = 1,
                        map_fn=None) -> HMEReconstructor:
    """Train the two-layer HME (§4.3 items 2–3) on the pairs of a calibration run
    (``map_fn``: fit its networks in parallel, :mod:`kiel_drake.learning.parallel`)."""
    return HMEReconstructor(
        image_size=(IMAGE_SIZE, IMAGE_SIZE), grid=(6, 6), n_jobs=n_jobs, seed=seed,
        min_knot_samples=30,
    ).fit(seq.pairs, map_fn=map_fn)


def _stats(method: str, pred: np.ndarray, xyz: np.ndarray, **extra) -> dict:
    err = 100.0 * np.linalg.norm(pred - xyz, axis=1) / xyz[:, 2]
    fin = np.isfinite(err)
    e = err[fin]
    row = {
        "task": "reconstruction_rendered",
        "method": method,
        "mean_err_pct_depth": float(e.mean()) if e.size else float("nan"),
        "median_err_pct_depth": float(np.median(e)) if e.size else float("nan"),
        "p95_err_pct_depth": float(np.percentile(e, 95)) if e.size else float("nan"),
        "n_points": int(err.size),
        "n_undefined": int((~fin).sum()),
    }
    row.update(extra)
    return row


def reconstruction_rows(seed: int = 0, n_jobs: int = 1) -> tuple[list[dict], dict]:
    """Train on a rendered calibration run and test on a rendered held-out run (§4.3)."""
    renderer = KinematicRenderer("dot_sheet", seed=seed)
    train = record_calibration(renderer=renderer, seed=seed)
    test = record_calibration(renderer=renderer, start=0.225, n_steps=9,
                              offset=(0.007 + 0.02, -0.004 + 0.02), seed=seed + 1)
    P1 = np.vstack([p.p1 for p in test.pairs])
    P2 = np.vstack([p.p2 for p in test.pairs])
    XYZ = np.vstack([p.xyz for p in test.pairs])
    n_train = int(sum(len(p.p1) for p in train.pairs))
    t0 = time.perf_counter()
    hme = train_reconstructor(train, seed, n_jobs)
    fit_s = time.perf_counter() - t0
    rows = [_stats("hme", hme.reconstruct(P1, P2), XYZ, fit_s=fit_s, n_train=n_train,
                   render_s=train.seconds + test.seconds)]
    glob = GlobalRBFReconstructor(seed=seed).fit(train.pairs)
    rows.append(_stats("global_rbf", glob.reconstruct(P1, P2), XYZ, n_train=n_train))
    rows.append(_stats("pinhole_ignoring_distortion",
                       pinhole_reconstruct(P1, P2, K_NOMINAL, 0.05), XYZ))
    return rows, {"hme": hme, "train": train, "test": test}
