"""One atomic writer for every file kiel_drake writes (PNG figures, text pages, JSON, knowledge).

A write goes to a temporary file in the target's own folder (``.<name>.<8 random>.tmp``,
made by :func:`tempfile.mkstemp`), is flushed and ``fsync``'ed, given mode 0644 and then
moved over the target with :func:`os.replace`. A reader therefore sees the old file or the
new one, never half a file, and a failed write leaves the previous version in place. A write
killed between the two steps (power cut, SIGKILL) can leave its temporary file behind;
:func:`remove_stale_temp_files` deletes such leftovers, and it matches only the names this
module makes (a dot, the target's name, a dot, the 8 characters :func:`tempfile.mkstemp`
draws, ``.tmp``).

Every failure to write raises :class:`WriteError` (an :class:`OSError`) whose message is one
line naming the path and the reason. :func:`check_writable_dir` checks an output folder
before any work starts, so a long run does not end with "cannot write".

No pydrake here; OpenCV only for :func:`write_png` (``cv2.imencode``).
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "WriteError",
    "write_figure",
    "write_bytes",
    "write_text",
    "write_json",
    "write_png",
    "check_writable_dir",
    "remove_stale_temp_files",
    "is_temp_file",
    "TEMP_SUFFIX",
    "STALE_SECONDS",
]

#: Suffix of the writer's temporary files (``.<name>.<8 characters>.tmp``).
TEMP_SUFFIX = ".tmp"
#: Default age (s) after which a temporary file of this writer counts as orphaned: no write
#: of kiel_drake takes that long, so a file this old belongs to a write that was killed.
STALE_SECONDS = 600.0
FILE_MODE = 0o644

# tempfile.mkstemp draws 8 characters from "abcdefghijklmnopqrstuvwxyz0123456789_".
_TEMP_NAME = re.compile(r"^\.(?P<target>.+)\.[a-z0-9_]{8}" + re.escape(TEMP_SUFFIX) + r"$")


class WriteError(OSError):
    """A file or folder could not be written; the message names the path and the reason."""

    def __init__(self, path: str | os.PathLike, reason: str, errno: int | None = None):
        message = f"{path}: {reason}"
        super().__init__(" ".join(message.split()))
        self.path = Path(path)
        self.reason = reason
        self.errno = errno


def _reason(err: OSError) -> str:
    return err.strerror or str(err) or type(err).__name__


def write_bytes(path: str | os.PathLike, data: bytes | bytearray | memoryview, *,
                make_parents: bool = True) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, :func:`os.replace`).

    ``make_parents``: create missing parent folders (as ``mkdir -p``). Returns the path.
    Raises :class:`WriteError` naming the path when anything fails; the previous file at
    ``path`` is then unchanged and no temporary file is left behind.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"data must be bytes, got {type(data).__name__}")
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise WriteError(path, "is not a file name")
    folder = path.parent
    try:
        if path.is_dir():
            raise WriteError(path, "is a folder, not a file")
        if make_parents:
            folder.mkdir(parents=True, exist_ok=True)
        elif not folder.is_dir():
            raise WriteError(path, f"cannot write: folder {folder} does not exist")
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMP_SUFFIX,
                                        dir=folder)
    except WriteError:
        raise
    except OSError as err:
        raise WriteError(path, f"cannot write: {_reason(err)}", err.errno) from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp_name, FILE_MODE)
        os.replace(tmp_name, path)
    except BaseException as err:
        try:
            os.unlink(tmp_name)
        except OSError:
            pass
        if isinstance(err, OSError):
            raise WriteError(path, f"cannot write: {_reason(err)}", err.errno) from None
        raise
    return path


def write_text(path: str | os.PathLike, text: str, *, make_parents: bool = True) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`write_bytes`."""
    if not isinstance(text, str):
        raise TypeError(f"text must be a str, got {type(text).__name__}")
    return write_bytes(path, text.encode("utf-8"), make_parents=make_parents)


def write_json(path: str | os.PathLike, obj: Any, *, indent: int | None = 2,
               sort_keys: bool = False, make_parents: bool = True) -> Path:
    """Write ``obj`` as JSON (UTF-8, a final newline) to ``path`` atomically.

    NaN and infinity are refused (they are not JSON): :class:`ValueError` naming the path.
    An object JSON cannot hold raises :class:`TypeError`. Nothing is written in either case.
    """
    try:
        text = json.dumps(obj, indent=indent, sort_keys=sort_keys, allow_nan=False)
    except ValueError as err:
        raise ValueError(f"{path}: cannot write as JSON: {err}") from None
    except TypeError as err:
        raise TypeError(f"{path}: cannot write as JSON: {err}") from None
    return write_text(path, text + "\n", make_parents=make_parents)


def write_png(path: str | os.PathLike, image: np.ndarray, *, make_parents: bool = True) -> Path:
    """Encode ``image`` as PNG (``cv2.imencode``) and write it to ``path`` atomically.

    ``image``: (H, W) grey or (H, W, 3) BGR / (H, W, 4) BGRA, uint8 or uint16 (OpenCV's
    channel order). Raises :class:`ValueError` for an image PNG cannot hold.
    """
    import cv2

    if not isinstance(image, np.ndarray):
        raise TypeError(f"image must be a numpy array, got {type(image).__name__}")
    if image.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"image for {path} must be uint8 or uint16, got {image.dtype}")
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] in (1, 3, 4))):
        raise ValueError(f"image for {path} must be (H, W), (H, W, 3) or (H, W, 4), "
                         f"got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"image for {path} is empty (shape {image.shape})")
    ok, encoded = cv2.imencode(".png", np.ascontiguousarray(image))
    if not ok:
        raise ValueError(f"cannot encode the image for {path} as PNG")
    return write_bytes(path, encoded.tobytes(), make_parents=make_parents)


def is_temp_file(path: str | os.PathLike) -> bool:
    """True for a name this writer gives its temporary files (``.<name>.<8 chars>.tmp``)."""
    return _TEMP_NAME.match(Path(path).name) is not None


def remove_stale_temp_files(folder: str | os.PathLike, *, older_than: float = STALE_SECONDS,
                            target: str | None = None) -> list[Path]:
    """Delete this writer's orphaned temporary files in ``folder``; return what was removed.

    Only regular files whose name matches the writer's pattern (:func:`is_temp_file`) and
    whose last change is more than ``older_than`` seconds ago are removed (a younger one may
    belong to a write in progress in another process); ``target`` limits it to the
    temporary files of one target name. Best effort: a missing or read-only folder, or a
    file that vanishes meanwhile, is skipped silently.
    """
    if not np.isfinite(older_than) or older_than < 0:
        raise ValueError(f"older_than must be a number of seconds >= 0, got {older_than!r}")
    folder = Path(folder)
    now = time.time()
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        match = _TEMP_NAME.match(entry.name)
        if match is None or (target is not None and match["target"] != target):
            continue
        try:
            if not entry.is_file(follow_symlinks=False):
                continue
            if now - entry.stat(follow_symlinks=False).st_mtime <= older_than:
                continue
            os.unlink(entry.path)
        except OSError:
            continue
        removed.append(Path(entry.path))
    return removed


def check_writable_dir(path: str | os.PathLike, *, create: bool = True, what: str = "--out",
                       report: Callable[[str], None] | None = None) -> Path:
    """Check, before any work, that ``path`` is a folder this process can write into.

    A folder that does not exist is created when ``create`` is true, but only when its
    parent exists (a mistyped ``/nonexistent/dir`` is refused rather than built from the
    root); ``report`` (e.g. ``print``) is then told in one line that it was created.
    Writability is tested by creating and removing a temporary file in it (permission bits
    alone do not tell, e.g. for root or on a read-only mount).

    Returns the folder. Raises :class:`WriteError` whose message starts with ``what`` (the
    option or field the folder came from) and names the folder and the reason.
    """
    folder = Path(path)
    label = f"{what} {folder}" if what else str(folder)
    if str(path) == "":
        raise WriteError(label, "an empty path is not a folder")
    created = False
    if folder.exists():
        if not folder.is_dir():
            raise WriteError(label, "exists and is not a folder")
    elif not create:
        raise WriteError(label, "no such folder")
    else:
        parent = folder.absolute().parent
        if not parent.is_dir():
            raise WriteError(label, f"its parent folder {parent} does not exist "
                                    "(create it first, or check the path)")
        try:
            folder.mkdir()
        except FileExistsError:
            if not folder.is_dir():
                raise WriteError(label, "exists and is not a folder") from None
        except OSError as err:
            raise WriteError(label, f"cannot create the folder: {_reason(err)}",
                             err.errno) from None
        else:
            created = True
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-check.", suffix=TEMP_SUFFIX, dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise WriteError(label, f"is not writable: {_reason(err)}", err.errno) from None
    if created and report is not None:
        report(f"created folder {folder} for {what}" if what else f"created folder {folder}")
    return folder


def write_figure(path: str | os.PathLike, figure: Any, dpi: int = 100) -> Path:
    """Write a matplotlib ``figure`` as a PNG atomically. No backend is chosen here: the
    figure renders through the canvas it was created with (a bare
    ``matplotlib.figure.Figure`` uses Agg for PNG)."""
    import io as _io

    buffer = _io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return write_bytes(path, buffer.getvalue())
