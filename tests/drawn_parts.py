"""Images of flat parts that the tests draw themselves (not rendered by the station).

A lit table with a lighting gradient, the parts anti-aliased (4× supersampling of
``cv2.fillPoly``), a Gaussian blur (the lens) and sensor noise.
"""

from __future__ import annotations

import cv2
import numpy as np

# an asymmetric pentagon (px at scale 1): its mirror image is d2 = 0.159 away (exact outline)
PENTAGON = np.array([[-1, 38], [-41, 1], [-23, -47], [16, -24], [45, 11]], float)
# a scalene triangle (angles 62°, 52°, 66°; 0.25 from its mirror image) and a rectangle (px);
# corners much sharper than 50° come out cut off under a lens blur above 1 px (see
# kiel_drake.vision.image_recognition)
TRIANGLE = np.array([[-40, -25], [45, -25], [-5, 40]], float)
RECTANGLE = np.array([[-45, -20], [45, -20], [45, 20], [-45, 20]], float)


def place(outline, centre, rotation: float, scale: float = 1.0, mirrored: bool = False):
    """Image polygon (u, v) of an outline (y up, px) turned counter-clockwise on screen."""
    p = np.asarray(outline, float) * scale
    p = p - p.mean(axis=0)
    if mirrored:
        p = p * [-1.0, 1.0]
    c, s = np.cos(rotation), np.sin(rotation)
    xy = p @ np.array([[c, -s], [s, c]]).T
    return np.column_stack((centre[0] + xy[:, 0], centre[1] - xy[:, 1]))


def draw_parts(polygons, size=(360, 480), *, dark_on_light: bool = True,
               gradient: float = 70.0, blur: float = 0.8, noise: float = 4.0, seed: int = 0,
               colour: bool = False) -> np.ndarray:
    """Grey (or RGB) uint8 image of the polygons (u, v px) lying on a lit table.

    The table's brightness changes by ``gradient`` grey levels across the image (and half
    that down it); parts are dark on a light table or light on a dark one, with their own
    weaker gradient; then a blur of ``blur`` px and Gaussian noise of ``noise`` levels.
    """
    rng = np.random.default_rng(seed)
    h, w = size
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    ramp = (u / w - 0.5) + 0.5 * (v / h - 0.5)
    table = (180.0 if dark_on_light else 80.0) + gradient * ramp
    part = (50.0 if dark_on_light else 200.0) + 0.3 * gradient * ramp
    ss = 4
    fine = np.zeros((h * ss, w * ss), np.uint8)
    for p in polygons:
        fixed = np.round(((np.asarray(p) + 0.5) * ss - 0.5) * 16).astype(np.int32)
        cv2.fillPoly(fine, [fixed], 255, cv2.LINE_8, 4)
    cover = cv2.resize(fine, (w, h), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    image = table * (1.0 - cover) + part * cover
    image = cv2.GaussianBlur(image, (0, 0), blur)
    image += rng.normal(0.0, noise, image.shape).astype(np.float32)
    grey = np.clip(np.round(image), 0, 255).astype(np.uint8)
    if not colour:
        return grey
    # a bluish cast: the grey conversion of the RGB image is close to, not equal to, grey
    return np.dstack([np.clip(grey * 0.92, 0, 255), grey,
                      np.clip(grey * 1.05 + 4, 0, 255)]).astype(np.uint8)
