"""One atomic writer for every file kiel_drake writes (PNG, text, JSON, bytes).

A write goes to a temporary file in the target folder and then replaces the target with
:func:`os.replace`, so a reader never sees half a file and a failure never destroys the
previous version. (Placeholder of the lead; the full module with fsync, orphan cleanup and
writable-folder checks replaces it.)
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["WriteError", "write_bytes", "write_text", "write_json", "write_png", "write_figure",
           "check_writable_dir"]


class WriteError(OSError):
    """A file could not be written."""


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise WriteError(f"cannot write {path}: {err.strerror or err}") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as err:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(err, OSError):
            raise WriteError(f"cannot write {path}: {err.strerror or err}") from None
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically."""
    return write_text(path, json.dumps(obj, indent=1))


def write_png(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write a grey or BGR uint8 ``image`` as a PNG atomically."""
    import cv2

    ok, data = cv2.imencode(".png", np.asarray(image))
    if not ok:
        raise WriteError(f"cannot encode the image for {path}")
    return write_bytes(path, data.tobytes())


def write_figure(path: str | os.PathLike, figure: Any, dpi: int = 100) -> Path:
    """Write a matplotlib ``figure`` as a PNG atomically (no backend is chosen here: the
    figure is rendered by whatever canvas it was created with)."""
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return write_bytes(path, buffer.getvalue())


def check_writable_dir(path: str | os.PathLike, *, what: str = "--out", create: bool = True,
                       log=None) -> Path:
    """Make sure ``path`` is a folder this process can write to, before any work starts.

    A missing folder is created (and ``log`` told so) when ``create`` and its parent exists;
    otherwise :class:`WriteError` names ``what``, the path and the reason.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise WriteError(f"{what} {path} is not writable: it is a file, not a folder")
    if not path.exists():
        if not create:
            raise WriteError(f"{what} {path} does not exist")
        if not path.parent.is_dir():
            raise WriteError(f"{what} {path} is not writable: its parent folder "
                             f"{path.parent} does not exist")
        try:
            path.mkdir()
        except OSError as err:
            raise WriteError(f"{what} {path} is not writable: {err.strerror or err}") from None
        if log is not None:
            log(f"created {what} folder {path}")
    try:
        fd, probe = tempfile.mkstemp(prefix=".write_test.", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise WriteError(f"{what} {path} is not writable: {err.strerror or err}") from None
    return path
