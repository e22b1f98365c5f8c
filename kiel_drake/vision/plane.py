"""Image ↔ table-plane mapping (report §1.2 item 2 "Calibration", §2.5).

The report calibrates "by multiple positioning of an object in the scene" and relies on the
localisation procedure. Here the robot places a known object at known positions, the
recogniser finds its centre of area in the image, and a plane homography H (image → table,
``cv2.findHomography`` by least squares) is fitted to the pairs. The mapping holds for the
plane of the object's top face, which is the plane every flat object of the same height
shows to the overhead camera.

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
]

KIND = "plane_calibration"
VERSION = 1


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
    """Homography from image (u, v) px to table (x, y) m, with its fit residuals."""

    H: np.ndarray
    rms_error_m: float
    max_error_m: float
    n_points: int

    def image_to_table(self, points: np.ndarray) -> np.ndarray:
        return apply_homography(self.H, points)

    def table_to_image(self, points: np.ndarray) -> np.ndarray:
        return apply_homography(np.linalg.inv(self.H), points)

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
        store.save(path, KIND, {"H": self.H, "rms_error_m": self.rms_error_m,
                                "max_error_m": self.max_error_m, "n_points": self.n_points},
                   version=VERSION)

    @classmethod
    def load(cls, path: str | os.PathLike) -> PlaneCalibration:
        data = store.load(path, KIND, max_version=VERSION)
        try:
            H = np.asarray(data["H"], dtype=float)
            if H.shape != (3, 3) or not np.all(np.isfinite(H)):
                raise ValueError("H is not a finite 3x3 matrix")
            return cls(H, float(data["rms_error_m"]), float(data["max_error_m"]),
                       int(data["n_points"]))
        except (KeyError, TypeError, ValueError) as err:
            raise store.StoreError(f"{path}: invalid plane calibration ({err})") from None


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
