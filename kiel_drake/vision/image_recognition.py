"""Models and recognition from a user's own images (report §1.4.1–1.4.3, on arrays).

The modelling phase of §1.4.1 ("an image of each object lying alone") and the recognition
of §1.4.3 for images that do not come from the simulated camera: photographs or scans of
a user's parts, grey or colour, dark parts on a light background or light on dark.

Segmentation (by a global grey level, as the report's images are separated from the table)
-----------------------------------------------------------------------------------------
1. The image becomes an 8-bit grey image (:func:`as_grey`: RGB(A) weighted as
   ``cv2.COLOR_RGB2GRAY``, alpha composited over white, 16-bit and [0, 1] float images
   scaled).
2. The grey level T that separates parts from background is the level given, or Otsu's
   threshold (``cv2.threshold`` with ``THRESH_OTSU``) of the lightly blurred image once
   its lighting is flattened: a quadratic surface in (u, v), fitted by least squares to
   the background class (three rounds, starting from all pixels), is subtracted. With
   Otsu, a difference of less than ``min_contrast`` grey levels between the two classes
   means there is no object.
3. Polarity: given, or (``"auto"``) the background is the class that holds most of the
   pixels along the image's border (a part lying alone does not fill the border).
4. With Otsu's threshold, the flattened image goes to
   :func:`~kiel_drake.vision.contours.extract_objects`, which does the rest as for the
   camera's images: the mask, the sub-pixel boundary (where the grey level is half way
   between the part's and the background's, locally), the polygon. With a given
   threshold T the image is first clipped to ``[T − 16, T + 16]`` and stretched:
   everything darker (for dark parts) than ``T − 16`` is part, everything brighter than
   ``T + 16`` is background, whatever the lighting, while the edges, which cross T, keep
   their grey-level profile, so that the boundary lies on the iso-line of T (of the image
   blurred by 1 px). Either image is padded with background so that the background is
   the majority even when a part fills most of the view (the extractor takes the median
   grey level for the background). The extractor's own pre-blur is halved (0.5 px
   instead of 1 px, which suits the crisp simulated camera): photographs are blurred by
   their lens already.

Limits (measured on drawn images, 10 views of a part against its model made from another
image, noise 2–6 grey levels): with a lens blur of 0.6 px the largest ``d_O`` was 0.05 for
a pentagon and 0.06 for a right triangle with a 37° corner; with 1.2 px, 0.05 for the
pentagon but 0.29–0.34 for the triangle, whose acute corner the polygon then cuts off
(4–5 vertices; the extractor's default 1 px pre-blur: 0.31, 6 vertices); from 2 px on the
extractor's sub-pixel boundary breaks up (16–88 vertices, ``d_O`` 0.5–1.1). Keep photos
sharp (or reduce them so that an edge is about a pixel wide) and parts large.

:func:`model_from_image` needs exactly one part in view (specks below 5 % of the largest
object's area are ignored); :func:`recognise_image` matches every part with the library's
per-model acceptance (:mod:`kiel_drake.vision.recognition`). :func:`draw_recognitions`
and :func:`model_figure` give the annotated pictures (OpenCV drawing; a matplotlib
``Figure`` created here, never pyplot).

Hand-written: the lighting surface (least squares by NumPy), the polarity rule, the
clipping and padding, the checks; OpenCV does the conversion, Otsu, blur and drawing.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import cv2
import numpy as np

from kiel_drake.vision.contours import FlatObject, extract_objects
from kiel_drake.vision.images import MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE, check_image_size
from kiel_drake.vision.recognition import (
    ModelLibrary,
    ObjectModel,
    Recognition,
    model_from_object,
    recognise,
)

__all__ = [
    "POLARITIES",
    "as_grey",
    "Segmentation",
    "segment",
    "find_objects",
    "model_from_image",
    "recognise_image",
    "draw_recognitions",
    "model_figure",
    "figure_to_rgb",
]

POLARITIES = ("auto", "dark-on-light", "light-on-dark")
CLIP = 16.0
"""Half width (grey levels) of the band around T that keeps the edges' profile."""
_STRETCH = 4.0  # grey levels of the clipped image per grey level of the input
SPECK_FRACTION = 0.05
"""Objects smaller than this fraction of the largest are specks to :func:`model_from_image`."""


def as_grey(image: Any, name: str = "image") -> np.ndarray:
    """An image as a contiguous ``(H, W)`` uint8 grey image.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W)`` grey, ``(H, W, 1)``, ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA (alpha
        composited over white); dtype uint8, uint16 (scaled by 1/257), bool, or float with
        values in [0, 1]. Arrays read by OpenCV are BGR: convert them first (or use
        :func:`kiel_drake.vision.image_files.read_image`, which does).
    name : str
        Name used in error messages.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` uint8.

    Raises
    ------
    TypeError
        Not a numpy array.
    ValueError
        Empty, wrong shape or dtype, values out of range.
    """
    if not isinstance(image, np.ndarray):
        raise TypeError(f"{name}: expected a numpy array, got {type(image).__name__}")
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3, 4)):
        raise ValueError(f"{name}: expected a grey (H, W) or colour (H, W, 3|4) image, got "
                         f"shape {image.shape}")
    if image.size == 0:
        raise ValueError(f"{name}: empty image ({image.shape[0]} × {image.shape[1]} pixels)")
    if image.dtype == np.uint8:
        data = image
    elif image.dtype == np.uint16:
        data = np.round(image / 257.0).astype(np.uint8)
    elif image.dtype == np.bool_:
        data = image.astype(np.uint8) * 255
    elif np.issubdtype(image.dtype, np.floating):
        if not np.isfinite(image).all():
            raise ValueError(f"{name}: the image contains NaN or infinite values")
        lo, hi = float(image.min()), float(image.max())
        if lo < 0.0 or hi > 1.0:
            raise ValueError(f"{name}: a float image must have values in [0, 1], got "
                             f"{lo:.3g} to {hi:.3g}")
        data = np.round(image * 255.0).astype(np.uint8)
    else:
        raise ValueError(f"{name}: expected dtype uint8, uint16, bool or float, got "
                         f"{image.dtype}")
    if data.ndim == 3:
        if data.shape[2] == 1:
            data = data[:, :, 0]
        elif data.shape[2] == 3:
            data = cv2.cvtColor(np.ascontiguousarray(data), cv2.COLOR_RGB2GRAY)
        else:
            alpha = data[:, :, 3:].astype(np.float32) / 255.0
            rgb = data[:, :, :3].astype(np.float32) * alpha + 255.0 * (1.0 - alpha)
            data = cv2.cvtColor(np.round(rgb).astype(np.uint8), cv2.COLOR_RGB2GRAY)
    if data.shape[0] < 3 or data.shape[1] < 3:
        raise ValueError(f"{name}: expected at least 3 × 3 pixels, got {data.shape[0]} × "
                         f"{data.shape[1]}")
    return np.ascontiguousarray(data)


@dataclasses.dataclass(frozen=True)
class Segmentation:
    """How :func:`segment` separated parts from background.

    Attributes
    ----------
    threshold : float
        Grey level T (0–255) of the boundary.
    polarity : str
        ``"dark-on-light"`` or ``"light-on-dark"``.
    otsu : bool
        T came from Otsu's method (not given).
    contrast : float
        Difference of the mean grey levels of the two classes.
    objects : list of FlatObject
        The parts found (sorted by decreasing area), coordinates of the input image.
    """

    threshold: float
    polarity: str
    otsu: bool
    contrast: float
    objects: list[FlatObject]

    def describe(self) -> str:
        """``"Otsu threshold 132, dark-on-light"`` and the like."""
        how = "Otsu threshold" if self.otsu else "threshold"
        return f"{how} {self.threshold:.0f}, {self.polarity}"


def _check_polarity(polarity: Any) -> str:
    if not isinstance(polarity, str) or polarity not in POLARITIES:
        raise ValueError(f"polarity: expected one of {', '.join(POLARITIES)}, got "
                         f"{polarity!r}")
    return polarity


def _check_threshold(threshold: Any) -> float | None:
    if threshold is None:
        return None
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float, np.integer,
                                                                  np.floating)):
        raise TypeError(f"threshold: expected a grey level (number), got "
                        f"{type(threshold).__name__}")
    t = float(threshold)
    if not np.isfinite(t) or not 0.0 < t < 255.0:
        raise ValueError(f"threshold: expected a grey level between 0 and 255, got {t}")
    return t


def _otsu(values: np.ndarray) -> float:
    """Otsu's threshold of float grey levels (0–255 after clipping), between two levels."""
    t, _ = cv2.threshold(np.clip(np.round(values), 0, 255).astype(np.uint8), 0, 255,
                         cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return float(t) + 0.5  # the class "above" is > t


def _border_polarity(blurred: np.ndarray, threshold: float) -> str:
    """The background is the class that holds most of the pixels along the border."""
    ring = np.concatenate((blurred[0], blurred[-1], blurred[1:-1, 0], blurred[1:-1, -1]))
    return "dark-on-light" if np.count_nonzero(ring >= threshold) * 2 >= ring.size else \
        "light-on-dark"


def _lighting(blurred: np.ndarray, polarity: str) -> tuple[np.ndarray, float, str]:
    """The background's lighting as a quadratic surface in (u, v), Otsu's threshold of the
    image minus that surface, and the polarity.

    Fitted three times by least squares to the pixels of the background class (every
    fourth pixel in each direction), starting from the background class of Otsu's threshold
    of the image itself (under a strong gradient that is only part of the background, but
    a surface fitted to part of a smooth background extends to the rest of it); the
    surface is offset to keep the background's mean grey level, so the threshold stays a
    grey level.
    """
    h, w = blurred.shape
    vv, uu = np.mgrid[0:h:4, 0:w:4].astype(np.float64)
    uu, vv = uu.ravel() / w - 0.5, vv.ravel() / h - 0.5
    basis = np.column_stack((np.ones_like(uu), uu, vv, uu * uu, uu * vv, vv * vv))
    sample = blurred[0:h:4, 0:w:4].ravel().astype(np.float64)
    t = _otsu(sample)
    chosen = _border_polarity(blurred, t) if polarity == "auto" else polarity
    table = sample >= t if chosen == "dark-on-light" else sample < t
    coef = np.zeros(6)
    for _ in range(3):
        if np.count_nonzero(table) < 12:
            break
        coef = np.linalg.lstsq(basis[table], sample[table], rcond=None)[0]
        resid = sample - basis @ coef + coef[0]
        t = _otsu(resid)
        if polarity == "auto":
            chosen = _border_polarity(blurred - _surface(coef, h, w), t)
        table = resid >= t if chosen == "dark-on-light" else resid < t
    surface = _surface(coef, h, w)
    flat = blurred - surface
    threshold = _otsu(flat)
    if polarity == "auto":
        chosen = _border_polarity(flat, threshold)
    return surface, threshold, chosen


def _surface(coef: np.ndarray, h: int, w: int) -> np.ndarray:
    """The quadratic lighting surface minus its constant term, ``(h, w)`` float32."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    u = u / np.float32(w) - 0.5
    v = v / np.float32(h) - 0.5
    c = coef.astype(np.float32)
    return c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v


def segment(
    image: Any,
    *,
    threshold: float | None = None,
    polarity: str = "auto",
    min_area: float = 80.0,
    epsilon: float = 1.2,
    min_contrast: float = 20.0,
    blur_sigma: float = 0.5,
) -> Segmentation:
    """Find the parts of an image by a global grey level (see the module docstring).

    Parameters
    ----------
    image : numpy.ndarray
        Grey or colour image (:func:`as_grey`).
    threshold : float, optional
        Grey level (0–255) between parts and background; default Otsu's.
    polarity : {"auto", "dark-on-light", "light-on-dark"}
        Dark parts on a light background or the reverse; "auto" decides by the border.
    min_area, epsilon : float
        As :func:`~kiel_drake.vision.contours.extract_objects` (px², px).
    min_contrast : float
        With Otsu's threshold: fewer grey levels than this between the classes means no
        object (the result has no objects).
    blur_sigma : float
        The extractor's pre-blur (px); see the module docstring.

    Returns
    -------
    Segmentation
        With the parts (possibly none), the threshold and polarity used.
    """
    grey = as_grey(image)
    check_image_size(grey)  # the user's image, before the margin added below
    threshold = _check_threshold(threshold)
    polarity = _check_polarity(polarity)
    h, w = grey.shape
    work = grey.astype(np.float32)
    blurred = cv2.GaussianBlur(work, (0, 0), 1.0)
    otsu = threshold is None
    if otsu:  # Otsu's threshold once the lighting is flattened
        surface, threshold, polarity = _lighting(blurred, polarity)
        work -= surface
        blurred -= surface
    below = blurred < threshold
    n_below = int(np.count_nonzero(below))
    if n_below in (0, below.size):
        contrast = 0.0
    else:
        contrast = float(blurred[~below].mean()) - float(blurred[below].mean())
    if polarity == "auto":
        polarity = _border_polarity(blurred, threshold)
    result = Segmentation(threshold, polarity, otsu, contrast, [])
    if contrast == 0.0 or (otsu and contrast < min_contrast):
        return result
    dark = polarity == "dark-on-light"
    if otsu:  # the flattened image; the extractor finds its own level for each part
        prepared = np.clip(np.round(work), 0, 255).astype(np.uint8)
        table = blurred >= threshold if dark else blurred < threshold
        background = int(np.clip(np.round(np.median(work[table])), 0, 255))
    else:  # clip to the band around T and stretch it: flat plateaus either side of T
        low = threshold - CLIP
        prepared = np.round((np.clip(work, low, threshold + CLIP) - low) * _STRETCH)
        prepared = prepared.astype(np.uint8)  # 0 .. 2 CLIP · stretch = 128
        background = int(round(2.0 * CLIP * _STRETCH)) if dark else 0
    parts = int(np.count_nonzero(below if dark else ~below))
    pad = _margin(h, w, parts)
    padded = cv2.copyMakeBorder(prepared, pad, pad, pad, pad, cv2.BORDER_CONSTANT,
                                value=background)
    found = extract_objects(padded, polarity="dark" if dark else "bright", min_area=min_area,
                            epsilon=epsilon, background_size=0, blur_sigma=blur_sigma,
                            min_contrast=min_contrast if otsu else 20.0)
    shift = np.array([pad, pad], dtype=float)
    objects = []
    for o in found:
        contour = o.contour - pad
        u, v = contour[:, 0], contour[:, 1]
        whole = not bool(((u <= 0) | (u >= w - 1) | (v <= 0) | (v >= h - 1)).any())
        objects.append(dataclasses.replace(
            o, polygon=o.polygon - shift, centroid=o.centroid - shift, contour=contour,
            boundary=o.boundary - shift, whole=whole))
    return dataclasses.replace(result, objects=objects)


def _margin(h: int, w: int, parts: int) -> int:
    """The background margin (px a side) around an image for the extractor, whose table
    level is the padded image's median (``background_size=0``): a quarter of the longer
    side, which leaves the background at least 5/9 of the pixels whatever the parts cover;
    where that would pass the size limit (a photo of 8 Mpx or more), the least margin that
    still leaves the background 3/5 of the pixels (the parts cover ``parts`` pixels)."""
    pad = int(np.ceil(0.25 * max(h, w))) + 2
    if (h + 2 * pad) * (w + 2 * pad) <= MAX_IMAGE_PIXELS and max(h, w) + 2 * pad <= \
            MAX_IMAGE_SIDE:
        return pad
    need = 2.5 * parts  # padded pixels for the parts to be at most 2/5 of them
    # (h + 2p)(w + 2p) >= need: the positive root of 4p² + 2(h + w)p + hw - need = 0
    root = (-(h + w) + np.sqrt((h + w) ** 2 - 4.0 * (h * w - need))) / 4.0
    pad = max(2, int(np.ceil(root)) + 2)
    if (h + 2 * pad) * (w + 2 * pad) > MAX_IMAGE_PIXELS or max(h, w) + 2 * pad > \
            MAX_IMAGE_SIDE:
        raise ValueError(
            f"image is {h} × {w} pixels and the parts cover {100.0 * parts / (h * w):.0f} % "
            f"of it: with the background margin the segmentation needs it passes the limit "
            f"of {MAX_IMAGE_PIXELS} pixels (kiel_drake.vision.images.MAX_IMAGE_PIXELS); "
            "scale it down first")
    return pad


def find_objects(image: Any, *, threshold: float | None = None, polarity: str = "auto",
                 min_area: float = 80.0, epsilon: float = 1.2) -> list[FlatObject]:
    """The parts of an image (:func:`segment`), sorted by decreasing area."""
    return segment(image, threshold=threshold, polarity=polarity, min_area=min_area,
                   epsilon=epsilon).objects


def model_from_image(
    name: str,
    image: Any,
    *,
    threshold: float | None = None,
    polarity: str = "auto",
    min_area: float = 80.0,
    epsilon: float = 1.2,
) -> ObjectModel:
    """Model (§1.4.3) of the one part shown in an image (the modelling phase of §1.4.1).

    Parameters
    ----------
    name : str
        Model name.
    image : numpy.ndarray
        Grey or colour image of the part alone (:func:`as_grey`).
    threshold, polarity, min_area, epsilon
        As :func:`segment`.

    Returns
    -------
    ObjectModel

    Raises
    ------
    ValueError
        No object found, several objects where one is expected, the object touches the
        image border, or its contour is unusable; the message says which and how the
        image was segmented.
    """
    seg = segment(image, threshold=threshold, polarity=polarity, min_area=min_area,
                  epsilon=epsilon)
    how = seg.describe()
    if not seg.objects:
        grey = as_grey(image)
        if int(grey.max()) == int(grey.min()):
            raise ValueError(f"no object found: the image is uniform (grey level "
                             f"{int(grey.min())})")
        if seg.otsu and seg.contrast < 20.0:
            raise ValueError(f"no object found: too little contrast (the classes of Otsu's "
                             f"threshold differ by {seg.contrast:.0f} grey levels, at least 20 "
                             "needed)")
        raise ValueError(f"no object found ({how}); try another threshold or polarity")
    largest = seg.objects[0].area
    parts = [o for o in seg.objects if o.area >= SPECK_FRACTION * largest]
    if len(parts) > 1:
        areas = ", ".join(f"{o.area:.0f}" for o in parts[:5])
        cut = sum(not o.whole for o in parts)
        where = f", {cut} at the image border" if cut else ""
        raise ValueError(f"{len(parts)} objects found where one is expected (areas {areas} "
                         f"px²{where}; {how}); show the part alone")
    if not parts[0].whole:
        raise ValueError(f"the object touches the image border ({how}); a model needs the "
                         "whole part in view")
    return model_from_object(name, parts[0])


def recognise_image(
    image: Any,
    library: ModelLibrary,
    *,
    threshold: float | None = None,
    polarity: str = "auto",
    min_area: float = 80.0,
    epsilon: float = 1.2,
    acceptance: float | None = None,
    **recognise_kwargs: Any,
) -> list[Recognition]:
    """Find the parts of an image (:func:`segment`) and recognise them (§1.4.3).

    Parameters
    ----------
    image : numpy.ndarray
        Grey or colour image (:func:`as_grey`).
    library : ModelLibrary
        The models, their negatives and per-model acceptance.
    threshold, polarity, min_area, epsilon
        Segmentation, as :func:`segment` (``threshold`` is a grey level).
    acceptance : float, optional
        One acceptance threshold on ``d_O`` for every model instead of the library's own
        (``threshold`` of :func:`~kiel_drake.vision.recognition.recognise`).
    **recognise_kwargs
        Further arguments of :func:`~kiel_drake.vision.recognition.recognise`.

    Returns
    -------
    list of Recognition
        One per part found, by decreasing area (empty when there is none).
    """
    if not isinstance(library, ModelLibrary):
        raise TypeError(f"library: expected a ModelLibrary, got {type(library).__name__}")
    objects = find_objects(image, threshold=threshold, polarity=polarity, min_area=min_area,
                           epsilon=epsilon)
    return recognise(objects, library, threshold=acceptance, **recognise_kwargs)


_GREEN, _RED, _GREY, _BLUE = (30, 170, 30), (210, 40, 40), (140, 140, 140), (40, 90, 220)


def draw_recognitions(image: Any, recognitions: list[Recognition],
                      library: ModelLibrary | None = None) -> np.ndarray:
    """The image (in grey) with each part's contour and label drawn, as RGB.

    Accepted parts green, labelled with the model name and ``d_O``, with the model's
    outline mapped onto them in blue when ``library`` is given; refused parts red, labelled
    ``?`` and their nearest candidate; parts touching the border grey.

    Returns
    -------
    numpy.ndarray
        ``(H, W, 3)`` uint8 RGB.
    """
    grey = as_grey(image)
    canvas = cv2.cvtColor(grey, cv2.COLOR_GRAY2RGB)
    scale = max(1.0, max(grey.shape) / 512.0)
    font, size, thick = cv2.FONT_HERSHEY_SIMPLEX, 0.4 * scale, max(1, int(round(scale)))
    for k, r in enumerate(recognitions):
        if r.accepted:
            colour = _GREEN
            label = f"{k}: {r.model} {r.distance:.2f}"
        elif r.candidate is None:
            colour, label = _GREY, f"{k}: -"
        else:
            colour, label = _RED, f"{k}: ? ({r.candidate} {r.distance:.2f})"
        cv2.polylines(canvas, [np.round(r.object.polygon).astype(np.int32)], True, colour,
                      thick, cv2.LINE_AA)
        if r.accepted and library is not None and r.model in library:
            mapped = r.model_to_image(library[r.model].polygon)
            cv2.polylines(canvas, [np.round(mapped).astype(np.int32)], True, _BLUE, 1,
                          cv2.LINE_AA)
        u, v = (int(round(c)) for c in r.centroid)
        cv2.drawMarker(canvas, (u, v), colour, cv2.MARKER_CROSS, int(8 * scale), thick)
        (tw, _), _ = cv2.getTextSize(label, font, size, thick)
        x = int(np.clip(u - tw // 2, 2, max(2, canvas.shape[1] - tw - 2)))
        y = int(np.clip(v - 8 * scale, 12 * scale, canvas.shape[0] - 4))
        cv2.putText(canvas, label, (x, y), font, size, colour, thick, cv2.LINE_AA)
    return canvas


def figure_to_rgb(fig) -> np.ndarray:
    """Render a matplotlib ``Figure`` (with the Agg canvas, no pyplot) to ``(H, W, 3)`` RGB."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return np.ascontiguousarray(np.asarray(canvas.buffer_rgba())[:, :, :3])


def model_figure(model: ObjectModel, image: Any | None = None,
                 library: ModelLibrary | None = None):
    """A matplotlib ``Figure``: the model's contour (on its image) and turning function.

    Left, the model image (when given) with the polygon and its vertex 0; right, the
    turning function Θ(s) of eq. 5 (and, when ``library`` holds the model, that of its
    mirror image at the best shift and rotation, dashed, and the acceptance figures). The
    figure is created here (``matplotlib.figure.Figure``), not through pyplot; save it
    with ``savefig`` or render it with :func:`figure_to_rgb`.
    """
    from matplotlib.figure import Figure

    from kiel_drake.vision.recognition import mirror_model
    from kiel_drake.vision.turning import turning_distance

    if not isinstance(model, ObjectModel):
        raise TypeError(f"model: expected an ObjectModel, got {type(model).__name__}")
    fig = Figure(figsize=(10, 4.2), layout="constrained")
    ax_img, ax_tf = fig.subplots(1, 2, width_ratios=[1, 1.3])
    poly = np.vstack([model.polygon, model.polygon[:1]])
    if image is not None:
        ax_img.imshow(as_grey(image), cmap="gray", vmin=0, vmax=255)
    ax_img.plot(poly[:, 0], poly[:, 1], "-", color="tab:green", lw=1.2)
    ax_img.plot(model.polygon[:, 0], model.polygon[:, 1], ".", color="tab:green", ms=4)
    ax_img.plot(*model.polygon[0], "o", color="tab:red", ms=5, label="vertex 0 (s = 0)")
    ax_img.plot(*model.centroid, "+", color="tab:blue", ms=9, label="centre of area")
    pad = 0.15 * float(np.ptp(model.polygon, axis=0).max()) + 5.0
    ax_img.set_xlim(model.polygon[:, 0].min() - pad, model.polygon[:, 0].max() + pad)
    ax_img.set_ylim(model.polygon[:, 1].max() + pad, model.polygon[:, 1].min() - pad)
    ax_img.set_aspect("equal")
    ax_img.set_xlabel("u (px)")
    ax_img.set_ylabel("v (px)")
    ax_img.legend(loc="upper right", fontsize=7)
    ax_img.set_title(f"'{model.name}': {len(model.polygon)} vertices, F_O {model.area:.0f} "
                     f"px², l_O {model.length:.0f} px", fontsize=9)

    def steps(tf):
        s = np.append(tf.breakpoints, 1.0)
        return s, np.append(tf.angles, tf.angles[-1])

    s, theta = steps(model.turning)
    ax_tf.step(s, np.degrees(theta), where="post", color="tab:green", label="Θ(s), eq. 5")
    title = f"turning function, F_A = {model.normalised_area:.4f}"
    if library is not None and model.name in library:
        a = library.acceptance(model.name)
        mirror = mirror_model(model).turning
        best = turning_distance(mirror, model.turning)  # Θ_mirror(s + t) + φ ≈ Θ(s)
        grid = (np.arange(4000) + 0.5) / 4000.0
        shifted = mirror(grid + best.shift)
        shifted += float(np.mean(model.turning(grid) - shifted))  # φ, not wrapped
        ax_tf.plot(grid, np.degrees(shifted), color="tab:gray", ls="--", lw=1.0,
                   label=f"mirror image, best aligned (d2 {best.distance:.3f})")
        rule = "the cap" if a.rule.startswith("the cap") else "half the nearest"
        title += (f"\nspread {a.spread:.3f}, acceptance {a.threshold:.3f} ({rule}, "
                  f"d_O {a.nearest_distance:.3f})")
    ax_tf.set_xlabel("s (fraction of the contour length)")
    ax_tf.set_ylabel("Θ (deg)")
    ax_tf.set_xlim(0.0, 1.0)
    ax_tf.grid(alpha=0.3)
    ax_tf.legend(loc="upper left", fontsize=7)
    ax_tf.set_title(title, fontsize=9)
    return fig
