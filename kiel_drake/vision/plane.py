"""Image ↔ table-plane mapping (report §1.2 item 2 "Calibration", §2.5).

The report calibrates "by multiple positioning of an object in the scene" and relies on the
localisation procedure. Here the robot places a known object at known positions, the
recogniser finds its centre of area in the image, and a plane homography H (image → table,
``cv2.findHomography`` by least squares) is fitted to the pairs. The mapping holds for the
plane of the object's top face, which is the plane every flat object of the same height
shows to the overhead camera.

An object lying on top of another one (§1.6, the relation's z offset) shows its top face
``dz`` higher, and H maps it to the wrong place: along the viewing ray, displaced away from
the point below the camera by ``dz / (D − dz)`` of its distance from it (D: the camera's
height above the calibrated plane; 1.4 % for 15 mm at 1.085 m). The *height model* removes
that: with the camera centre C = (c_x, c_y) (in table coordinates) and D, the point seen
at image position u at height dz above the plane is at

    p = C + (1 − dz / D) (H(u) − C),

which with w = 1 / D and m = w C is linear in (w, m):  p − H(u) = dz (m − w H(u)).
:func:`fit_height_model` solves it by least squares from images of the block lying at
known positions on known risers (``dz`` > 0), so C and D come from images, not from the
scenario's camera pose.

Also: 2D rigid alignment of point sets (Kabsch/Umeyama by SVD, written out because it is
five lines of numpy) used to express recognised poses in table coordinates.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import cv2
import numpy as np

from kiel_drake import store

__all__ = [
    "PlaneCalibration",
    "fit_plane_calibration",
    "apply_homography",
    "rigid_transform_2d",
    "fit_height_model",
]

KIND = "plane_calibration"
VERSION = 2  # 2: optional height model (camera centre over the plane); 1 still loads


def _points(x: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(x, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name}: expected an (N, 2) array of points, got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: contains NaN or infinity")
    return p


def apply_homography(H: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map (N, 2) points through the 3×3 homography ``H``."""
    p = _points(points, "points")
    q = np.c_[p, np.ones(len(p))] @ np.asarray(H, dtype=float).T
    return q[:, :2] / q[:, 2:3]


def rigid_transform_2d(source: np.ndarray, target: np.ndarray) -> tuple[float, np.ndarray]:
    """Rotation angle θ and translation t minimising Σ‖R(θ) a_i + t − b_i‖² (proper, no mirror)."""
    a = _points(source, "source")
    b = _points(target, "target")
    if a.shape != b.shape or len(a) < 2:
        raise ValueError("source and target must be matching (N >= 2, 2) arrays")
    ca, cb = a.mean(axis=0), b.mean(axis=0)
    m = (b - cb).T @ (a - ca)
    theta = float(np.arctan2(m[1, 0] - m[0, 1], m[0, 0] + m[1, 1]))
    c, s = np.cos(theta), np.sin(theta)
    t = cb - np.array([[c, -s], [s, c]]) @ ca
    return theta, t


@dataclass
class PlaneCalibration:
    """Homography from image (u, v) px to table (x, y) m, with its fit residuals.

    ``camera`` (optional, the height model): the camera centre over the calibrated plane,
    (c_x, c_y, D) in m; ``height_rms_error_m`` its fit residual.
    """

    H: np.ndarray
    rms_error_m: float
    max_error_m: float
    n_points: int
    camera: np.ndarray | None = None
    height_rms_error_m: float = float("nan")
    height_n_points: int = 0

    def image_to_table(self, points: np.ndarray, height: float = 0.0) -> np.ndarray:
        """Table (x, y) of image points lying ``height`` m above the calibrated plane."""
        p = apply_homography(self.H, points)
        if height == 0.0:
            return p
        return self._lift(p, height)

    def table_to_image(self, points: np.ndarray, height: float = 0.0) -> np.ndarray:
        """Image (u, v) of table points lying ``height`` m above the calibrated plane."""
        p = _points(points, "points")
        if height != 0.0:
            c, k = self._centre_and_scale(height)
            p = c + (p - c) / k
        return apply_homography(np.linalg.inv(self.H), p)

    def _centre_and_scale(self, height: float) -> tuple[np.ndarray, float]:
        if self.camera is None:
            raise ValueError("this plane calibration has no height model: it maps only the "
                             "calibrated plane (calibrate with the stacked placements)")
        if not np.isfinite(height) or height >= 0.9 * self.camera[2]:
            raise ValueError(f"height {height!r} m is not below the camera "
                             f"({self.camera[2]:.3f} m above the plane)")
        return np.asarray(self.camera[:2]), 1.0 - height / float(self.camera[2])

    def _lift(self, p: np.ndarray, height: float) -> np.ndarray:
        c, k = self._centre_and_scale(height)
        return c + k * (p - c)

    @property
    def reprojection_error_px(self) -> float:
        """RMS fit residual expressed in image pixels (via the local scale of H)."""
        return self.rms_error_m / self.metres_per_pixel

    @property
    def metres_per_pixel(self) -> float:
        centre = self.table_to_image(np.zeros((1, 2)))
        ends = self.image_to_table(np.vstack([centre, centre + [[1.0, 0.0]]]))
        return float(np.linalg.norm(ends[1] - ends[0]))

    def save(self, path: str | os.PathLike) -> None:
        data = {"H": self.H, "rms_error_m": self.rms_error_m,
                "max_error_m": self.max_error_m, "n_points": self.n_points}
        if self.camera is not None:
            data.update(camera=np.asarray(self.camera, dtype=float),
                        height_rms_error_m=self.height_rms_error_m,
                        height_n_points=self.height_n_points)
        store.save(path, KIND, data, version=VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> PlaneCalibration:
        """Read a calibration written by :meth:`save` (versions 1 and 2).

        Every field is checked: ``H`` a finite, non-singular 3×3 matrix, the residuals
        finite and >= 0, ``n_points`` >= 4, the height model (if any) a camera (c_x, c_y, D)
        with D > 0 and >= 2 points. Raises :class:`~kiel_drake.store.StoreError`
        ``"<file>: field '<name>': <reason>"``.
        """
        record = store.Record(store.load(path, KIND, max_version=VERSION), path)
        H = record.array("H", shape=(3, 3))
        singular = np.linalg.svd(H, compute_uv=False)
        if not singular[-1] > 1e-12 * singular[0]:
            record.fail("H", "is singular (not an image-to-plane mapping)")
        rms = record.number("rms_error_m", minimum=0.0)
        worst = record.number("max_error_m", minimum=0.0)
        if worst < rms * (1 - 1e-9):
            record.fail("max_error_m", f"is below rms_error_m ({worst:g} < {rms:g})")
        n_points = record.integer("n_points", minimum=4)
        camera = record.array("camera", shape=(3,), optional=True)
        if camera is None:
            return cls(H, rms, worst, n_points)
        if not camera[2] > 0:
            record.fail("camera", f"height D must be > 0, got {camera[2]:g}")
        return cls(H, rms, worst, n_points, camera,
                   record.number("height_rms_error_m", minimum=0.0),
                   record.integer("height_n_points", minimum=2))


def fit_plane_calibration(image_points: np.ndarray, table_points: np.ndarray) -> PlaneCalibration:
    """Fit the image → table homography to ≥ 4 (needs ≥ 9 for a check) point pairs."""
    img = _points(image_points, "image_points")
    tab = _points(table_points, "table_points")
    if len(img) != len(tab):
        raise ValueError(f"{len(img)} image points but {len(tab)} table points")
    if len(img) < 4:
        raise ValueError(f"a homography needs at least 4 point pairs, got {len(img)}")
    centred = tab - tab.mean(axis=0)
    if np.linalg.svd(centred, compute_uv=False)[-1] < 1e-6 * max(1.0, np.abs(centred).max()):
        raise ValueError("the table points are collinear: the plane mapping is undetermined")
    H, _ = cv2.findHomography(img.astype(np.float64), tab.astype(np.float64), 0)
    if H is None:
        raise ValueError("the homography fit failed (degenerate point set)")
    residual = np.linalg.norm(apply_homography(H, img) - tab, axis=1)
    return PlaneCalibration(H, float(np.sqrt(np.mean(residual**2))), float(residual.max()),
                            len(img))


def fit_height_model(calibration: PlaneCalibration, image_points: np.ndarray,
                     table_points: np.ndarray, heights: np.ndarray) -> PlaneCalibration:
    """``calibration`` with the camera centre (c_x, c_y, D) fitted to points seen at known
    table positions ``heights`` m above the calibrated plane (≥ 2 points, not all at the
    plane's height, not all in one place)."""
    img = _points(image_points, "image_points")
    tab = _points(table_points, "table_points")
    dz = np.asarray(heights, dtype=float).ravel()
    if not (len(img) == len(tab) == len(dz)):
        raise ValueError(f"{len(img)} image points, {len(tab)} table points and {len(dz)} "
                         "heights: they must match")
    if len(img) < 2:
        raise ValueError(f"the height model needs at least 2 raised points, got {len(img)}")
    if not np.all(np.isfinite(dz)) or np.any(np.abs(dz) < 1e-4):
        raise ValueError("every raised point needs a finite height of at least 0.1 mm")
    p0 = calibration.image_to_table(img)
    if np.ptp(p0, axis=0).max() < 0.05:
        raise ValueError("the raised points lie within 5 cm of each other: the camera "
                         "centre is undetermined")
    # p - H(u) = dz (m - w H(u)), unknowns (w, m_x, m_y)
    a = np.zeros((2 * len(img), 3))
    a[0::2, 0], a[1::2, 0] = -dz * p0[:, 0], -dz * p0[:, 1]
    a[0::2, 1], a[1::2, 2] = dz, dz
    b = (tab - p0).ravel()
    (w, mx, my), *_ = np.linalg.lstsq(a, b, rcond=None)
    if not w > 0:
        raise ValueError("the raised points do not look nearer to the camera (fitted camera "
                         "height is not positive): check their heights")
    camera = np.array([mx / w, my / w, 1.0 / w])
    fitted = PlaneCalibration(calibration.H, calibration.rms_error_m, calibration.max_error_m,
                              calibration.n_points, camera)
    residual = np.array([np.linalg.norm(fitted.image_to_table(u[None], h)[0] - t)
                         for u, t, h in zip(img, tab, dz, strict=True)])
    fitted.height_rms_error_m = float(np.sqrt(np.mean(residual**2)))
    fitted.height_n_points = len(img)
    return fitted
