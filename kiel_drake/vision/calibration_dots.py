"""Calibration dots: detection and grid association in wide-angle images (report §4.3 item 1).

Report §4.3 item 1: "A sheet of paper depicting a regular distributed set of calibration dots
is put at a fixed place of a ground plane. ... At each step an image is taken and the
calibration points are extracted."

* :func:`detect_dots` — dark dots on bright paper: Otsu threshold and
  ``cv2.connectedComponentsWithStats`` (OpenCV), components filtered by area, fill ratio
  and aspect; the centre is the *intensity-weighted* centroid of the dot's window (darkness
  below the local paper level as weight), which is sub-pixel accurate on anti-aliased and
  distorted dots, unlike the centroid of the binary blob.
* :func:`grid_indices` — which sheet dot each image dot is. Hand-written (OpenCV's
  ``findCirclesGrid`` needs the whole grid in view and fails under strong barrel
  distortion): a marker dot (larger than the others) fixes the origin; a breadth-first walk
  steps from each assigned dot to its four grid neighbours, predicting each neighbour by the
  local step vector (the distortion bends the grid only slowly) and accepting the nearest
  detected dot within ``tolerance`` of a step. No camera model is needed: the distortion is
  what the HME of §4.3 is to learn.
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np

__all__ = ["detect_dots", "find_marker", "grid_indices"]


def _check_image(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray):
        raise TypeError(f"image must be a numpy array, got {type(image).__name__}")
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"image must be a 2-D uint8 grey image, got {image.dtype} {image.shape}")
    if min(image.shape) < 8:
        raise ValueError(f"image too small: {image.shape}")
    return np.ascontiguousarray(image)


def detect_dots(
    image: np.ndarray,
    *,
    min_area: int = 4,
    max_area: int | None = None,
    min_fill: float = 0.45,
    max_aspect: float = 2.5,
    border: int = 2,
) -> tuple[np.ndarray, np.ndarray]:
    """Dark calibration dots on bright paper (§4.3 item 1).

    Parameters
    ----------
    image : ndarray of uint8, shape (H, W)
    min_area, max_area : int
        Accepted component areas in pixels (default ``max_area``: 2 % of the image).
    min_fill : float
        Minimum ratio of component area to its bounding-box area.
    max_aspect : float
        Maximum bounding-box aspect ratio.
    border : int
        Components closer than this to the image border are dropped (cut dots).

    Returns
    -------
    centres : ndarray, shape (N, 2)
        Sub-pixel dot centres (u, v); shape (0, 2) if none.
    areas : ndarray, shape (N,)
        Areas of the binary components, pixels.
    """
    img = _check_image(image)
    h, w = img.shape
    if max_area is None:
        max_area = int(0.02 * h * w)
    if min_area < 1 or max_area < min_area:
        raise ValueError(f"need 1 <= min_area <= max_area, got {min_area}, {max_area}")
    _, binary = cv2.threshold(img, 0, 255, cv2.THRESH_BINARY_INV | cv2.THRESH_OTSU)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    centres, areas = [], []
    f = img.astype(np.float64)
    for k in range(1, n):
        x, y, bw, bh, area = (int(v) for v in stats[k])
        if not (min_area <= area <= max_area):
            continue
        if area < min_fill * bw * bh or max(bw, bh) > max_aspect * max(min(bw, bh), 1):
            continue
        if x < border or y < border or x + bw > w - border or y + bh > h - border:
            continue
        pad = 2
        x0, y0 = max(x - pad, 0), max(y - pad, 0)
        x1, y1 = min(x + bw + pad, w), min(y + bh + pad, h)
        win = f[y0:y1, x0:x1]
        own = labels[y0:y1, x0:x1]
        ring = win[(own != k) & (binary[y0:y1, x0:x1] == 0)]
        paper = float(np.median(ring)) if ring.size else float(win.max())
        # Weight: darkness below the paper level, only on this dot's pixels and their rim.
        mask = cv2.dilate((own == k).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        wgt = np.where(mask, np.clip(paper - win, 0.0, None), 0.0)
        total = wgt.sum()
        if total <= 0:
            continue
        vv, uu = np.mgrid[y0:y1, x0:x1]
        centres.append([(wgt * uu).sum() / total, (wgt * vv).sum() / total])
        areas.append(area)
    if not centres:
        return np.zeros((0, 2)), np.zeros(0)
    return np.array(centres, dtype=float), np.array(areas, dtype=float)


def find_marker(centres: np.ndarray, areas: np.ndarray, *, min_ratio: float = 2.0) -> int | None:
    """Index of the marker dot: area at least ``min_ratio`` times its 4 neighbours' median.

    Returns None when no dot qualifies (marker out of view).
    """
    C = np.asarray(centres, dtype=float).reshape(-1, 2)
    A = np.asarray(areas, dtype=float).ravel()
    if C.shape[0] != A.shape[0]:
        raise ValueError(f"centres and areas disagree: {C.shape[0]} vs {A.shape[0]}")
    if C.shape[0] < 5:
        return None
    d = np.linalg.norm(C[:, None] - C[None], axis=2)
    np.fill_diagonal(d, np.inf)
    nn = np.argsort(d, axis=1)[:, :4]
    ratio = A / np.maximum(np.median(A[nn], axis=1), 1e-9)
    best = int(np.argmax(ratio))
    return best if ratio[best] >= min_ratio else None


def grid_indices(
    centres: np.ndarray,
    marker: int,
    axis_i: np.ndarray,
    axis_j: np.ndarray,
    *,
    tolerance: float = 0.35,
) -> np.ndarray:
    """Grid coordinates (i, j) of detected dots by a walk from the marker (§4.3 item 1).

    Parameters
    ----------
    centres : array_like, shape (N, 2)
        Dot centres (u, v).
    marker : int
        Index of the marker dot (grid (0, 0)).
    axis_i, axis_j : array_like, shape (2,)
        Approximate image directions of the sheet's +i and +j axes at the marker (only the
        direction matters; e.g. from the robot's forward kinematics).
    tolerance : float
        A neighbour is accepted within this fraction of the local step of its prediction.

    Returns
    -------
    ndarray of int, shape (N, 2)
        (i, j) per dot; (INT_MIN, INT_MIN) rows for dots not reached.
    """
    C = np.asarray(centres, dtype=float).reshape(-1, 2)
    n = C.shape[0]
    unset = np.iinfo(np.int64).min
    out = np.full((n, 2), unset, dtype=np.int64)
    if n == 0:
        return out
    if not (0 <= int(marker) < n):
        raise ValueError(f"marker must index one of the {n} dots, got {marker}")
    ai = np.asarray(axis_i, dtype=float).ravel()
    aj = np.asarray(axis_j, dtype=float).ravel()
    if ai.shape != (2,) or aj.shape != (2,) or np.linalg.norm(ai) == 0 or np.linalg.norm(aj) == 0:
        raise ValueError("axis_i and axis_j must be non-zero 2-vectors")
    ai, aj = ai / np.linalg.norm(ai), aj / np.linalg.norm(aj)
    m = int(marker)
    d = np.linalg.norm(C - C[m], axis=1)
    d[m] = np.inf
    near = np.argsort(d)[: min(8, n - 1)]
    if near.size == 0:
        out[m] = (0, 0)
        return out
    vec = C[near] - C[m]
    unit = vec / np.linalg.norm(vec, axis=1, keepdims=True)
    ei = vec[int(np.argmax(unit @ ai))]
    ej = vec[int(np.argmax(unit @ aj))]
    from scipy.spatial import cKDTree

    tree = cKDTree(C)
    taken: dict[tuple[int, int], int] = {(0, 0): m}
    out[m] = (0, 0)
    basis = {m: (ei.copy(), ej.copy())}
    queue = deque([m])
    while queue:
        k = queue.popleft()
        i, j = (int(v) for v in out[k])
        bi, bj = basis[k]
        for di, dj, step in ((1, 0, bi), (-1, 0, -bi), (0, 1, bj), (0, -1, -bj)):
            key = (i + di, j + dj)
            if key in taken:
                continue
            pred = C[k] + step
            dist, idx = tree.query(pred)
            if not np.isfinite(dist) or dist > tolerance * np.linalg.norm(step):
                continue
            idx = int(idx)
            if out[idx, 0] != unset:
                continue
            out[idx] = key
            taken[key] = idx
            actual = C[idx] - C[k]
            if di:
                basis[idx] = (actual * di, bj.copy())
            else:
                basis[idx] = (bi.copy(), actual * dj)
            queue.append(idx)
    return out
