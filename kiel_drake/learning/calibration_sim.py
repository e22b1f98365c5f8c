"""Synthetic calibration sequence for learning reconstruction from optical flow (§4.3 item 1).

Report §4.3 item 1: "A sheet of paper depicting a regular distributed set of calibration
dots is put at a fixed place of a ground plane. Beginning in a near position the camera is
moving off the sheet in discrete steps with the optical axis approximately normal to it
(e.g. 10 steps of 50mm each). At each step an image is taken and the calibration points are
extracted."

This module fakes the *extracted dots* of that sequence with pure numpy: a regular dot grid
on a plane, a wide-angle camera (4.2 mm lens, 512×512 pixels, about 75° horizontal field of
view before distortion) with OpenCV's radial (barrel) distortion model applied by formula,
and Gaussian detection noise. It stands in for dots detected in rendered images until the
Drake station provides those.

Camera frame: X right, Y down, Z along the optical axis (OpenCV convention), metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from kiel_drake.learning.hme import FlowSample

__all__ = ["SyntheticCalibration", "synthesise_calibration", "project_points", "intrinsics"]


def intrinsics(width: int = 512, height: int = 512, fov_deg: float = 75.0) -> np.ndarray:
    """Pinhole camera matrix K for a horizontal field of view ``fov_deg`` (radians inside).

    ``f = (width / 2) / tan(fov / 2)`` pixels; principal point at the image centre.
    For the defaults ``f ≈ 333.6`` px, i.e. a 4.2 mm lens on 12.6 µm pixels.
    """
    if not (0 < fov_deg < 180):
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg!r}")
    if width < 2 or height < 2:
        raise ValueError(f"image size must be at least 2x2, got {width}x{height}")
    f = 0.5 * width / np.tan(np.radians(fov_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0], [0.0, f, (height - 1) / 2.0], [0, 0, 1.0]])


def _max_monotonic_radius(k1: float, k2: float) -> float:
    """Largest normalised radius up to which r(1 + k1 r^2 + k2 r^4) still increases."""
    r = np.linspace(0.0, 5.0, 5001)
    deriv = 1.0 + 3.0 * k1 * r**2 + 5.0 * k2 * r**4
    bad = np.flatnonzero(deriv <= 0)
    return float(r[bad[0]]) if bad.size else float(r[-1])


def project_points(xyz: np.ndarray, K: np.ndarray, dist: tuple[float, float] = (0.0, 0.0)):
    """Project camera-frame points with the radial distortion model of OpenCV.

    ``x' = X/Z``, ``r^2 = x'^2 + y'^2``, ``x'' = x' (1 + k1 r^2 + k2 r^4)``,
    ``u = fx x'' + cx`` (the same as ``cv2.projectPoints`` with distortion ``(k1, k2, 0, 0)``).

    Parameters
    ----------
    xyz : array_like, shape (N, 3)
        Points in the camera frame, Z > 0.
    K : array_like, shape (3, 3)
        Camera matrix.
    dist : (k1, k2)
        Radial distortion coefficients.

    Returns
    -------
    uv : ndarray, shape (N, 2)
        Image points (u, v).
    r_undist : ndarray, shape (N,)
        Normalised undistorted radius of each point (to test the model's validity).
    """
    xyz = np.asarray(xyz, dtype=float)
    K = np.asarray(K, dtype=float)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise ValueError(f"xyz must have shape (N, 3), got {xyz.shape}")
    if K.shape != (3, 3):
        raise ValueError(f"K must be 3x3, got {K.shape}")
    if np.any(xyz[:, 2] <= 0):
        raise ValueError("all points must lie in front of the camera (Z > 0)")
    k1, k2 = (float(v) for v in dist)
    xn = xyz[:, :2] / xyz[:, 2:3]
    r2 = (xn * xn).sum(1)
    xd = xn * (1.0 + k1 * r2 + k2 * r2 * r2)[:, None]
    uv = np.column_stack([K[0, 0] * xd[:, 0] + K[0, 2], K[1, 1] * xd[:, 1] + K[1, 2]])
    return uv, np.sqrt(r2)


@dataclass
class SyntheticCalibration:
    """A synthetic calibration sequence (§4.3 item 1).

    Attributes
    ----------
    K : ndarray (3, 3)
        Camera matrix.
    dist : tuple (k1, k2)
        Radial distortion used.
    image_size : (width, height)
    depths : ndarray, shape (S,)
        Distance of the camera from the dot plane at each step (along the optical axis).
    dots : ndarray, shape (D, 2)
        Dot positions (X, Y) on the plane in the frame of the camera axis foot point.
    image_points : list of ndarray (M_s, 2)
        Detected (noisy) image points of the visible dots at step s.
    dot_ids : list of ndarray (M_s,)
        Index into ``dots`` of every detected point.
    pairs : list of FlowSample
        For every two successive steps (s, s+1): the dots visible in both, their image
        points in image s (``p1``) and s+1 (``p2``), and their 3D positions relative to
        camera s+1 (``xyz``): the training structure of :meth:`HMEReconstructor.fit`.
    baseline : float
        Camera displacement between successive steps (away from the plane), metres.
    """

    K: np.ndarray
    dist: tuple[float, float]
    image_size: tuple[int, int]
    depths: np.ndarray
    dots: np.ndarray
    image_points: list[np.ndarray] = field(default_factory=list)
    dot_ids: list[np.ndarray] = field(default_factory=list)
    pairs: list[FlowSample] = field(default_factory=list)
    baseline: float = 0.05


def synthesise_calibration(
    *,
    n_steps: int = 10,
    step: float = 0.05,
    start_depth: float = 0.2,
    image_size: tuple[int, int] = (512, 512),
    fov_deg: float = 75.0,
    k1: float = -0.3,
    k2: float = 0.1,
    pitch: float = 0.04,
    extent: float = 0.75,
    offset: tuple[float, float] = (0.0071, -0.0043),
    noise_px: float = 0.1,
    seed: int = 0,
) -> SyntheticCalibration:
    """Make the dot images of a camera backing away from a calibration sheet (§4.3 item 1).

    Parameters
    ----------
    n_steps : int
        Number of camera steps; there are ``n_steps + 1`` images and ``n_steps`` pairs.
    step : float
        Camera displacement per step, metres (report: 50 mm), away from the sheet.
    start_depth : float
        Distance of the first camera position from the sheet, metres.
    image_size : (width, height)
        Image size in pixels.
    fov_deg : float
        Horizontal field of view of the undistorted pinhole model, degrees.
    k1, k2 : float
        OpenCV radial distortion coefficients (barrel for ``k1 < 0``).
    pitch : float
        Dot spacing on the sheet, metres.
    extent : float
        Half-width of the square dot grid, metres.
    offset : (float, float)
        Position of the grid origin relative to the optical axis, metres (breaks symmetry).
    noise_px : float
        Standard deviation of the Gaussian detection noise per image coordinate, pixels.
    seed : int
        Seed of the noise generator.

    Returns
    -------
    SyntheticCalibration
    """
    for name, val in (
        ("step", step),
        ("start_depth", start_depth),
        ("pitch", pitch),
        ("extent", extent),
    ):
        if not np.isfinite(val) or val <= 0:
            raise ValueError(f"{name} must be a positive number, got {val!r}")
    if not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
        raise ValueError(f"n_steps must be a positive int, got {n_steps!r}")
    if noise_px < 0:
        raise ValueError(f"noise_px must be >= 0, got {noise_px!r}")
    width, height = (int(v) for v in image_size)
    K = intrinsics(width, height, fov_deg)
    rng = np.random.default_rng(seed)
    ticks = np.arange(-extent, extent + 1e-9, pitch)
    gx, gy = np.meshgrid(ticks + offset[0], ticks + offset[1])
    dots = np.column_stack([gx.ravel(), gy.ravel()])
    r_ok = _max_monotonic_radius(k1, k2)
    depths = start_depth + step * np.arange(n_steps + 1)
    image_points, dot_ids = [], []
    for depth in depths:
        xyz = np.column_stack([dots, np.full(len(dots), depth)])
        uv, r = project_points(xyz, K, (k1, k2))
        vis = (
            (r < r_ok)
            & (uv[:, 0] >= 0)
            & (uv[:, 0] <= width - 1)
            & (uv[:, 1] >= 0)
            & (uv[:, 1] <= height - 1)
        )
        ids = np.flatnonzero(vis)
        noisy = uv[ids] + noise_px * rng.standard_normal((ids.size, 2))
        image_points.append(noisy)
        dot_ids.append(ids)
    pairs = []
    for s in range(n_steps):
        common, i1, i2 = np.intersect1d(dot_ids[s], dot_ids[s + 1], return_indices=True)
        xyz = np.column_stack([dots[common], np.full(common.size, depths[s + 1])])
        pairs.append(FlowSample(image_points[s][i1], image_points[s + 1][i2], xyz))
    return SyntheticCalibration(
        K=K,
        dist=(float(k1), float(k2)),
        image_size=(width, height),
        depths=depths,
        dots=dots,
        image_points=image_points,
        dot_ids=dot_ids,
        pairs=pairs,
        baseline=float(step),
    )
