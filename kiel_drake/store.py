"""Saving and loading learned knowledge: one module, versioned files, atomic writes.

Relations (§1.6), calibrations (§1.2 item 2, §3.4), trajectory structures (§3.5) and RBF
networks (§4.3–4.4) all go through :func:`save` and :func:`load`.

File format: UTF-8 JSON ::

    {"format": "kiel_drake", "kind": "<kind>", "version": <int>,
     "sha256": "<hex of the canonical payload text>", "payload": {...}}

numpy arrays inside the payload are stored as
``{"__ndarray__": [...], "dtype": ..., "shape": ...}``.
A write goes to a temporary file in the target folder, is flushed and fsync'ed, and then
replaces the target with :func:`os.replace`, so a crash never leaves half a file and never
destroys the previous version. A truncated, corrupted, foreign or newer file raises
:class:`StoreError` (a ``ValueError``) naming the file and the problem.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "kiel_drake"

__all__ = ["StoreError", "save", "load", "FORMAT"]


class StoreError(ValueError):
    """A knowledge file could not be read or written."""


def _encode(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        if obj.dtype == object:
            raise StoreError("object arrays cannot be stored")
        return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        for key in obj:
            if not isinstance(key, str):
                raise StoreError(f"dictionary keys must be strings, got {type(key).__name__}")
        return {k: _encode(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v) for v in obj]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    raise StoreError(f"cannot store a value of type {type(obj).__name__}")


def _decode(obj: Any) -> Any:
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            data = np.asarray(obj["__ndarray__"], dtype=obj["dtype"])
            return data.reshape(obj["shape"])
        return {k: _decode(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    return obj


def _canonical(payload: Any) -> str:
    return json.dumps(payload, sort_keys=True, separators=(",", ":"))


def save(path: str | os.PathLike, kind: str, payload: dict, version: int = 1) -> Path:
    """Write ``payload`` as a knowledge file of ``kind`` at ``path``, atomically.

    Returns the path written. The previous file at ``path`` survives any failure.
    """
    if not isinstance(kind, str) or not kind:
        raise StoreError("kind must be a non-empty string")
    if not isinstance(payload, dict):
        raise StoreError(f"payload must be a dict, got {type(payload).__name__}")
    if not isinstance(version, int) or version < 1:
        raise StoreError(f"version must be a positive int, got {version!r}")
    path = Path(path)
    encoded = _encode(payload)
    text = _canonical(encoded)
    document = {
        "format": FORMAT,
        "kind": kind,
        "version": version,
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
        "payload": encoded,
    }
    folder = path.parent if str(path.parent) else Path(".")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise StoreError(f"cannot write {path}: {err.strerror or err}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            json.dump(document, handle)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp_name, path)
    except BaseException as err:
        try:
            os.unlink(tmp_name)
        except OSError:
            pass
        if isinstance(err, OSError):
            raise StoreError(f"cannot write {path}: {err.strerror or err}") from None
        raise
    return path


def load(path: str | os.PathLike, kind: str, max_version: int = 1) -> dict:
    """Read a knowledge file of ``kind`` written by :func:`save` and return its payload.

    Raises :class:`StoreError` when the file is missing, truncated, corrupted, of another
    kind, not a kiel_drake file, or newer than ``max_version``.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StoreError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise StoreError(f"{path}: cannot read ({err})") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError:
        raise StoreError(f"{path}: truncated or not a kiel_drake file (invalid JSON)") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise StoreError(f"{path}: not a kiel_drake knowledge file")
    if document.get("kind") != kind:
        raise StoreError(f"{path}: holds a '{document.get('kind')}', expected a '{kind}'")
    version = document.get("version")
    if not isinstance(version, int):
        raise StoreError(f"{path}: missing version")
    if version > max_version:
        raise StoreError(
            f"{path}: version {version} is newer than this kiel_drake reads ({max_version})"
        )
    payload = document.get("payload")
    digest = hashlib.sha256(_canonical(payload).encode()).hexdigest()
    if digest != document.get("sha256"):
        raise StoreError(f"{path}: corrupted (checksum mismatch)")
    return _decode(payload)
