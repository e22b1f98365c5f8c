"""Benchmark of the chapter-2 snake (report §2.3–2.4) against exact ground truth.

Synthetic 512×512 scenes drawn from exact polygons with anti-aliasing (16×16 supersampling,
area-averaged), so the true boundary is known to sub-pixel precision:

* :func:`arch_scene` – the arch of Fig. 9/10: a 120×70 mm rectangle with a 50×35 mm
  notch from the middle of the bottom side, drawn at ``px_per_mm`` (default 1.0 px/mm,
  i.e. 120×70 px; the report's images are about 0.85 px/mm);
* :func:`assembly_scene` – three objects (rectangle, triangle, disc) with gaps of 12–20 px;
  the length rule must bridge them, the truth is their convex hull;
* every scene takes ``fluctuation`` (smooth background noise, peak ±5 grey levels by
  default) and ``salt_pepper`` (fraction of pixels set to 0 or 255, e.g. 0.01).

:func:`run` measures the report's combined rules on the arch, the length rule on the
assembly (clean and with 1 % salt and pepper), scikit-image's Kass snake
(``skimage.segmentation.active_contour``) from the same initial points, and the wall time
of the combined snake with about 200 points. :func:`run_on_image` measures one snake on an
image supplied by the caller.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from kiel_drake.vision.metrics import convex_hull_polygon, hausdorff, mean_distance
from kiel_drake.vision.snake import (
    combined_snake,
    initial_points_around,
    polygon_length,
    resample_closed,
    snake,
)

__all__ = [
    "Scene",
    "draw_polygons",
    "arch_polygon",
    "arch_scene",
    "assembly_scene",
    "run",
    "run_on_image",
    "print_rows",
]

SIZE = 512
BACKGROUND = 170
OBJECT = 60
SUPERSAMPLE = 16


@dataclass(frozen=True)
class Scene:
    """A synthetic test image with its exact ground truth.

    Attributes
    ----------
    image : (H, W) uint8 ndarray
        The grey image.
    polygons : list of (K, 2) ndarray
        Exact object outlines (u, v) in px (pixel centres at integer coordinates).
    truth : (K, 2) ndarray
        The boundary the snake should find: the object outline for a single object, the
        convex hull for an assembly.
    initial_points : (N, 2) ndarray
        A rectangle of points ``margin`` px round the objects, 5 px apart.
    """

    image: np.ndarray
    polygons: list
    truth: np.ndarray
    initial_points: np.ndarray


def draw_polygons(
    polygons: Sequence[np.ndarray],
    shape: tuple[int, int] = (SIZE, SIZE),
    background: float = BACKGROUND,
    foreground: float = OBJECT,
    fluctuation: float = 5.0,
    salt_pepper: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """Draw filled polygons anti-aliased: area coverage by 16×16 supersampling.

    Pixel ``(u, v)`` covers ``[u - 0.5, u + 0.5] × [v - 0.5, v + 0.5]``; its grey level is
    ``background + coverage · (foreground - background)`` plus a smooth fluctuation field
    (Gaussian-filtered noise scaled to peak ``±fluctuation``) and salt and pepper.
    ``cv2.fillPoly`` includes the last sub-pixel of every span (right and bottom edges);
    shifting the polygon by half a sub-pixel makes that bias a symmetric growth by half a
    sub-pixel, which is removed by first offsetting the polygon inwards by as much. The
    fill runs in strips to keep memory small.
    """
    h, w = shape
    f = SUPERSAMPLE
    shift = 8
    cover = np.zeros((h, w), np.float32)
    polys = [
        (_offset_polygon(np.asarray(poly, float), -0.5 / f) + 0.5) * f - 0.5 - 0.5
        for poly in polygons
    ]
    strip = 32  # output rows per strip
    for r0 in range(0, h, strip):
        rows = min(strip, h - r0)
        big = np.zeros((rows * f, w * f), np.uint8)
        pts = [
            np.rint((p - [0.0, r0 * f]) * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
            for p in polys
        ]
        if pts:
            cv2.fillPoly(big, pts, 1, lineType=cv2.LINE_8, shift=shift)
        sums = big.reshape(rows, f, w, f).sum(axis=(1, 3), dtype=np.int32)
        cover[r0 : r0 + rows] = sums / float(f * f)
    img = background + cover * (foreground - background)
    rng = np.random.default_rng(seed)
    if fluctuation > 0:
        noise = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 6.0)
        noise *= fluctuation / max(float(np.abs(noise).max()), 1e-9)
        img = img + noise
    img = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    if salt_pepper > 0:
        mask = rng.random((h, w)) < salt_pepper
        img[mask] = np.where(rng.random(int(mask.sum())) < 0.5, 0, 255).astype(np.uint8)
    return img


def _offset_polygon(poly: np.ndarray, delta: float) -> np.ndarray:
    """Move every edge of a simple polygon outwards by ``delta`` px (inwards if < 0)."""
    if len(poly) < 3 or delta == 0:
        return poly
    x, y = poly[:, 0], poly[:, 1]
    sign = np.sign(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) or 1.0
    nxt = np.roll(poly, -1, axis=0)
    d = nxt - poly
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
    normal = sign * np.column_stack([d[:, 1], -d[:, 0]])  # outward normal of edge i
    n_prev, n_next = np.roll(normal, 1, axis=0), normal
    bis = n_prev + n_next
    scale = 1.0 + np.einsum("ij,ij->i", n_prev, n_next)
    return poly + delta * bis / np.maximum(scale, 1e-6)[:, None]


def _transform(poly: np.ndarray, center: tuple[float, float], angle_deg: float) -> np.ndarray:
    a = np.deg2rad(angle_deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return poly @ rot.T + np.asarray(center, float)


def arch_polygon(
    px_per_mm: float = 1.0,
    center: tuple[float, float] = (255.3, 250.6),
    angle_deg: float = 0.0,
) -> np.ndarray:
    """Exact outline of the arch (Fig. 9/10): 120×70 mm with a 50×35 mm bottom notch.

    Returns an (8, 2) polygon (u, v) in px; v points down, so the notch opens downwards.
    """
    w, h, nw, nh = 120.0, 70.0, 50.0, 35.0
    poly = np.array(
        [
            (-w / 2, -h / 2),
            (w / 2, -h / 2),
            (w / 2, h / 2),
            (nw / 2, h / 2),
            (nw / 2, h / 2 - nh),
            (-nw / 2, h / 2 - nh),
            (-nw / 2, h / 2),
            (-w / 2, h / 2),
        ]
    )
    return _transform(poly * px_per_mm, center, angle_deg)


def _bbox(polys: Sequence[np.ndarray]) -> tuple[float, float, float, float]:
    allp = np.vstack(polys)
    return (*allp.min(axis=0), *allp.max(axis=0))


def arch_scene(
    px_per_mm: float = 1.0,
    angle_deg: float = 0.0,
    margin: float = 40.0,
    fluctuation: float = 5.0,
    salt_pepper: float = 0.0,
    seed: int = 0,
) -> Scene:
    """The arch of Fig. 9/10 on a fluctuating background; initial points ``margin`` px
    outside its bounding box."""
    poly = arch_polygon(px_per_mm, angle_deg=angle_deg)
    img = draw_polygons([poly], fluctuation=fluctuation, salt_pepper=salt_pepper, seed=seed)
    init = initial_points_around(_bbox([poly]), margin, 5.0, shape=img.shape)
    return Scene(img, [poly], poly, init)


def _disc(center: tuple[float, float], radius: float, n: int = 96) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack([center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)])


def assembly_scene(
    margin: float = 40.0,
    fluctuation: float = 5.0,
    salt_pepper: float = 0.0,
    seed: int = 0,
) -> Scene:
    """Three objects (rectangle, triangle, disc) with gaps of 12–20 px between them; the
    truth is the convex hull of the assembly."""
    rect = np.array([(160.2, 190.4), (250.7, 190.4), (250.7, 280.6), (160.2, 280.6)])
    tri = np.array([(268.3, 285.1), (350.6, 215.2), (362.4, 300.8)])
    disc = _disc((230.5, 330.2), 30.3)
    polys = [rect, tri, disc]
    img = draw_polygons(polys, fluctuation=fluctuation, salt_pepper=salt_pepper, seed=seed)
    init = initial_points_around(_bbox(polys), margin, 5.0, shape=img.shape)
    return Scene(img, polys, convex_hull_polygon(polys), init)


# ------------------------------------------------------------------------ metrics


# ---------------------------------------------------------------------- runners


def _kass(image: np.ndarray, init: np.ndarray) -> np.ndarray:
    """scikit-image's Kass et al. snake with documented parameters.

    The image is scaled to [0, 1] and smoothed with a Gaussian (σ = 3 px) so that the edge
    force reaches a few pixels; alpha=0.015, beta=10, gamma=0.001 are the values of
    scikit-image's own example (elastic, stiff, small time step); w_edge=1, w_line=0;
    2500 iterations at most. Points are passed as (row, col) = (v, u).
    """
    from skimage.filters import gaussian
    from skimage.segmentation import active_contour

    smooth = gaussian(image.astype(float) / 255.0, sigma=3.0, preserve_range=True)
    rc = active_contour(
        smooth,
        init[:, ::-1].astype(float),
        alpha=0.015,
        beta=10.0,
        gamma=0.001,
        w_line=0.0,
        w_edge=1.0,
        max_num_iter=2500,
        boundary_condition="periodic",
    )
    return rc[:, ::-1]


def run_on_image(
    image: np.ndarray,
    true_polygon_px: np.ndarray,
    initial_points: np.ndarray,
    rule: str = "combined",
    scene: str = "custom",
    target: str = "",
    **snake_kwargs,
) -> dict:
    """Run one snake on a supplied image and measure it against the true boundary.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
        Grey image.
    true_polygon_px : (K, 2) array_like
        The exact boundary the snake should find, (u, v) px (for the length rule on an
        assembly: the convex hull).
    initial_points : (N, 2) array_like
        Initial snake points (u, v).
    rule : {"combined", "length", "area", "kass"}
        The report's combined rules (§2.4), one rule (§2.3.1 / §2.3.2), or
        scikit-image's Kass snake (see :func:`_kass` for its parameters).
    scene, target : str
        Labels for the row.
    **snake_kwargs
        Passed to :func:`combined_snake` / :func:`snake`.

    Returns
    -------
    dict
        ``scene, method, points, iterations, found, mean_px, hausdorff_px, time_s,
        target``: mean distance of the snake points to the true boundary polyline,
        symmetric Hausdorff distance between the snake polygon and the true polygon (both
        sampled every 0.25 px), wall time of the snake call.
    """
    truth = np.asarray(true_polygon_px, float)
    init = np.asarray(initial_points, float)
    if truth.ndim != 2 or truth.shape[1] != 2 or len(truth) < 3:
        raise ValueError(f"true_polygon_px must be (K >= 3, 2), got {truth.shape}")
    if rule not in ("combined", "length", "area", "kass"):
        raise ValueError(f"rule must be combined, length, area or kass, got {rule!r}")
    t0 = time.perf_counter()
    if rule == "combined":
        res = combined_snake(image, init, **snake_kwargs)
    elif rule == "kass":
        res = None
        pts = _kass(image, init)
    else:
        res = snake(image, init, rule=rule, **snake_kwargs)
    elapsed = time.perf_counter() - t0
    iterations = None
    found = True
    if res is not None:
        pts, iterations, found = res.points, res.iterations, res.found
    ok = len(pts) >= 3
    return {
        "scene": scene,
        "method": "skimage-kass" if rule == "kass" else f"report-{rule}",
        "points": int(len(pts)),
        "iterations": iterations,
        "found": bool(found),
        "mean_px": round(mean_distance(pts, truth), 3) if len(pts) else None,
        "hausdorff_px": round(hausdorff(pts, truth), 3) if ok else None,
        "time_s": round(elapsed, 4),
        "target": target,
    }


def run(seed: int = 0, kass: bool = True) -> list[dict]:
    """Measure the snake on the standard scenes; one row per (scene, method).

    Rows: the arch (Fig. 9/10) with the combined rules from points 40 px outside its
    bounding box (targets: mean ≤ 1 px, Hausdorff ≤ 3 px), the same arch rotated by 17°
    and with 1 % salt and pepper (no target; robustness); the assembly with the length
    rule against its convex hull, clean and with 1 % salt and pepper (target: mean ≤ 1.5
    px); scikit-image's Kass snake from the same points on the same images; and the wall
    time of the combined snake with 200 points on a 512×512 image (target ≤ 0.5 s).

    Parameters
    ----------
    seed : int
        Seed of the background fluctuation and the salt and pepper.
    kass : bool
        Include the scikit-image comparison (needs scikit-image).
    """
    rows: list[dict] = []
    arch_target = "mean<=1 H<=3"
    hull_target = "mean<=1.5"
    cases = [
        ("arch", arch_scene(seed=seed), "combined", arch_target),
        ("arch rot17", arch_scene(angle_deg=17.0, seed=seed), "combined", ""),
        ("arch s&p1%", arch_scene(salt_pepper=0.01, seed=seed), "combined", ""),
        ("assembly", assembly_scene(seed=seed), "length", hull_target),
        ("assembly s&p1%", assembly_scene(salt_pepper=0.01, seed=seed), "length", hull_target),
    ]
    for name, sc, rule, target in cases:
        rows.append(run_on_image(sc.image, sc.truth, sc.initial_points, rule, name, target))
        if kass:
            rows.append(run_on_image(sc.image, sc.truth, sc.initial_points, "kass", name))
    # speed: the combined snake with 200 points on a 512x512 image (arch at 1.6 px/mm)
    sc = arch_scene(px_per_mm=1.6, margin=40.0, seed=seed)
    init = resample_closed(sc.initial_points, polygon_length(sc.initial_points) / 200.0)
    row = run_on_image(sc.image, sc.truth, init, "combined", "speed 200pts", "time<=0.5s")
    row["points"] = f"{len(init)}->{row['points']}"
    rows.append(row)
    return rows


def print_rows(rows: list[dict]) -> None:
    """Print benchmark rows as an aligned table."""
    if not rows:
        print("(no rows)")
        return
    keys = list(rows[0].keys())
    widths = {k: max(len(k), *(len(str(r.get(k, ""))) for r in rows)) for k in keys}
    print("  ".join(k.ljust(widths[k]) for k in keys))
    for r in rows:
        print("  ".join(str(r.get(k, "")).ljust(widths[k]) for k in keys))


if __name__ == "__main__":  # pragma: no cover
    print_rows(run())
