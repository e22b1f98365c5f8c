"""Saving and loading learned knowledge: one module, versioned files, atomic writes.

Relations (§1.6), calibrations (§1.2 item 2, §3.4), trajectory structures (§3.5) and RBF
networks (§4.3–4.4) all go through :func:`save` and :func:`load`.

File format: UTF-8 JSON ::

    {"format": "kiel_drake", "kind": "<kind>", "version": <int>,
     "sha256": "<hex of the canonical payload text>", "payload": {...}}

numpy arrays inside the payload are stored as
``{"__ndarray__": [...], "dtype": ..., "shape": ...}`` (``dtype`` one of
:data:`ARRAY_DTYPES`). The write is :func:`kiel_drake.io.write_text`: a temporary file in the
target folder, fsync'ed, then :func:`os.replace`, so a crash never leaves half a file and
never destroys the previous version. :func:`save` and :func:`load` also delete the writer's
temporary files that a killed save left in the folder (older than
:data:`kiel_drake.io.STALE_SECONDS`).

Every problem, with the file or with its content, raises :class:`StoreError` (a
``ValueError``) with a one-line message that starts with the file name, e.g.
``"cal.json: field 'H': must be finite, got NaN"``. Accepted versions are integers from 1 to
the reader's own version (``true`` is refused although Python counts it as an int).

The envelope is checked here; what a kind's payload must hold is declared by the class that
reads it, with :class:`Record` (or the :func:`require` functions)::

    record = store.Record(store.load(path, "plane_calibration", max_version=2), path)
    H = record.array("H", shape=(3, 3))              # float, finite by default
    n = record.integer("n_points", minimum=4)
    rms = record.number("rms_error_m", minimum=0.0)
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from kiel_drake import io

FORMAT = "kiel_drake"

#: dtypes an array in a knowledge file may declare (nothing else is decoded).
ARRAY_DTYPES = frozenset({
    "bool", "int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64",
    "float16", "float32", "float64",
})

__all__ = [
    "StoreError", "save", "load", "FORMAT", "ARRAY_DTYPES", "Record", "require",
    "require_array", "require_float", "require_int", "require_bool", "require_str",
]


class StoreError(ValueError):
    """A knowledge file could not be read or written (message: one line, file name first)."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


def _short(value: Any, limit: int = 40) -> str:
    """A short repr for messages (``true``/``null`` as JSON spells them)."""
    if value is True or value is False:
        text = "true" if value else "false"
    elif value is None:
        text = "null"
    elif isinstance(value, float) and not np.isfinite(value):
        text = "NaN" if np.isnan(value) else ("Infinity" if value > 0 else "-Infinity")
    elif isinstance(value, (dict, list)):
        text = json.dumps(value, default=str)
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


# --------------------------------------------------------------------------- encoding
def _encode(obj: Any, path: Path, where: str) -> Any:
    def fail(reason: str) -> NoReturn:
        raise StoreError(f"{path}: field '{where or 'payload'}': {reason}")

    if isinstance(obj, np.ndarray):
        if str(obj.dtype) not in ARRAY_DTYPES:
            fail(f"arrays of dtype {obj.dtype} cannot be stored")
        return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        for key in obj:
            if not isinstance(key, str):
                fail(f"dictionary keys must be strings, got {type(key).__name__}")
        return {k: _encode(v, path, f"{where}.{k}" if where else k) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_encode(v, path, f"{where}[{i}]") for i, v in enumerate(obj)]
    if obj is None or isinstance(obj, (bool, int, float, str)):
        return obj
    fail(f"cannot store a value of type {type(obj).__name__}")


def _decode_array(obj: dict, path: Path, where: str) -> np.ndarray:
    def fail(reason: str) -> NoReturn:
        raise StoreError(f"{path}: field '{where}': {reason}")

    if set(obj) != {"__ndarray__", "dtype", "shape"}:
        fail(f"an array needs exactly the keys __ndarray__, dtype, shape, got {sorted(obj)}")
    dtype, shape, data = obj["dtype"], obj["shape"], obj["__ndarray__"]
    if not isinstance(dtype, str) or dtype not in ARRAY_DTYPES:
        fail(f"unknown array dtype {_short(dtype)} (allowed: numeric and bool)")
    if not isinstance(shape, list) or any(
        isinstance(n, bool) or not isinstance(n, int) or n < 0 for n in shape
    ):
        fail(f"array shape must be a list of integers >= 0, got {_short(shape)}")
    if not isinstance(data, (list, int, float)) or isinstance(data, bool) and shape:
        fail(f"array data must be a (nested) list of numbers, got {_short(data)}")
    try:
        raw = np.asarray(data)
    except (TypeError, ValueError):
        fail("array data is ragged (rows of different lengths)")
    if raw.size and raw.dtype.kind not in "biuf":
        odd = next((v for v in raw.ravel().tolist()
                    if isinstance(v, bool) or not isinstance(v, (int, float))), None)
        fail(f"array data must be numbers, got {_short(odd)}")
    target = np.dtype(dtype)
    if raw.size and target.kind in "iu" and raw.dtype.kind not in "iu":
        fail(f"array data must be integers for dtype {dtype}")
    if raw.size and target.kind == "b" and raw.dtype.kind != "b":
        fail("array data must be true/false for dtype bool")
    if int(np.prod(shape)) != raw.size or (raw.size and raw.shape != tuple(shape)):
        fail(f"array data of shape {raw.shape} does not match the declared shape "
             f"{tuple(shape)}")
    with np.errstate(over="ignore", invalid="ignore"):
        array = raw.astype(target).reshape(shape)
    if target.kind in "iu" and raw.size and not np.array_equal(array, raw):
        fail(f"array values do not fit dtype {dtype}")
    return array


def _decode(obj: Any, path: Path, where: str) -> Any:
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            return _decode_array(obj, path, where or "payload")
        return {k: _decode(v, path, f"{where}.{k}" if where else k) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_decode(v, path, f"{where}[{i}]") for i, v in enumerate(obj)]
    return obj


def _canonical(payload: Any) -> str:
    return json.dumps(payload, sort_keys=True, separators=(",", ":"))


def _check_version(value: Any, name: str, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise StoreError(f"{where}{name} must be a positive integer, got {_short(value)}")
    return value


def _tidy(folder: Path) -> None:
    """Remove the writer's temporary files a killed save left in ``folder``."""
    io.remove_stale_temp_files(folder)


# --------------------------------------------------------------------------- save / load
def save(path: str | os.PathLike, kind: str, payload: dict, version: int = 1) -> Path:
    """Write ``payload`` as a knowledge file of ``kind`` at ``path``, atomically.

    Returns the path written. The previous file at ``path`` survives any failure.
    """
    path = Path(path)
    if not isinstance(kind, str) or not kind:
        raise StoreError(f"{path}: kind must be a non-empty string, got {_short(kind)}")
    if not isinstance(payload, dict):
        raise StoreError(f"{path}: payload must be a dict, got {type(payload).__name__}")
    _check_version(version, "version", f"{path}: ")
    encoded = _encode(payload, path, "")
    try:
        text = _canonical(encoded)
    except (TypeError, ValueError, RecursionError) as err:
        raise StoreError(f"{path}: cannot store the payload ({err})") from None
    document = {
        "format": FORMAT,
        "kind": kind,
        "version": version,
        "sha256": hashlib.sha256(text.encode()).hexdigest(),
        "payload": encoded,
    }
    _tidy(path.parent)
    try:
        io.write_text(path, json.dumps(document))
    except OSError as err:
        raise StoreError(str(err)) from None
    return path


def load(path: str | os.PathLike, kind: str, max_version: int = 1) -> dict:
    """Read a knowledge file of ``kind`` written by :func:`save` and return its payload.

    Raises :class:`StoreError` when the file is missing, unreadable, truncated, corrupted,
    of another kind, not a kiel_drake file, of a version below 1 or newer than
    ``max_version``, or holds a malformed array. What the payload's fields must be is
    checked by the caller (:class:`Record`).
    """
    path = Path(path)
    _check_version(max_version, "max_version", "")
    _tidy(path.parent)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StoreError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise StoreError(f"{path}: is a folder, not a knowledge file") from None
    except UnicodeDecodeError:
        raise StoreError(f"{path}: not a kiel_drake knowledge file (not UTF-8 text)") from None
    except OSError as err:
        raise StoreError(f"{path}: cannot read ({err.strerror or err})") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError:
        raise StoreError(f"{path}: truncated or not a kiel_drake file (invalid JSON)") from None
    except RecursionError:
        raise StoreError(f"{path}: not a kiel_drake file (JSON nested too deeply)") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT:
        raise StoreError(f"{path}: not a kiel_drake knowledge file")
    if document.get("kind") != kind:
        raise StoreError(f"{path}: holds a {_short(document.get('kind'))}, "
                         f"expected a '{kind}'")
    if "version" not in document:
        raise StoreError(f"{path}: field 'version': missing")
    version = document["version"]
    _check_version(version, "field 'version': ", f"{path}: ")
    if version > max_version:
        raise StoreError(
            f"{path}: version {version} is newer than this kiel_drake reads ({max_version})"
        )
    if not isinstance(document.get("sha256"), str):
        raise StoreError(f"{path}: field 'sha256': missing (not a kiel_drake file)")
    payload = document.get("payload")
    try:
        digest = hashlib.sha256(_canonical(payload).encode()).hexdigest()
    except (TypeError, ValueError, RecursionError):
        raise StoreError(f"{path}: corrupted (the payload cannot be checked)") from None
    if digest != document["sha256"]:
        raise StoreError(f"{path}: corrupted (checksum mismatch)")
    if not isinstance(payload, dict):
        raise StoreError(f"{path}: field 'payload': must be an object, got {_short(payload)}")
    return _decode(payload, path, "")


# --------------------------------------------------------------------------- schemas
class Record:
    """A payload (or a part of one) whose fields are checked as they are read.

    Each accessor returns the field converted (``float``, ``int``, a float ndarray...) or
    raises :class:`StoreError` ``"<file>: field '<name>': <reason>"``; ``prefix`` is put in
    front of field names of nested records (``"layer1[3]."``). ``optional=True`` returns
    ``default`` for a missing field (a field present with ``null`` counts as missing).

    Parameters
    ----------
    payload : dict
        What :func:`load` returned, or a nested dict inside it.
    path : str or os.PathLike
        The file it came from (used in messages).
    prefix : str
        Name of this record inside the payload, e.g. ``"network."``.
    """

    def __init__(self, payload: Any, path: str | os.PathLike, prefix: str = ""):
        self.path = path
        self.prefix = prefix
        if not isinstance(payload, Mapping):
            where = prefix.rstrip(".") or "payload"
            raise StoreError(f"{path}: field '{where}': must be an object, got "
                             f"{_short(payload)}")
        self.payload = payload

    # ------------------------------------------------------------ basics
    def name(self, field: str) -> str:
        """The full name of ``field`` in messages."""
        return f"{self.prefix}{field}"

    def fail(self, field: str, reason: str) -> NoReturn:
        """Raise the :class:`StoreError` for ``field`` (use for checks across fields)."""
        raise StoreError(f"{self.path}: field '{self.name(field)}': {reason}")

    def has(self, field: str) -> bool:
        """True if ``field`` is present and not ``null``."""
        return self.payload.get(field) is not None

    def _value(self, field: str, optional: bool) -> Any:
        value = self.payload.get(field)
        if value is None and not optional:
            self.fail(field, "missing")
        return value

    def _bounds(self, field: str, values: np.ndarray, minimum: float | None,
                maximum: float | None, greater_than: float | None) -> None:
        if values.size == 0:
            return
        with np.errstate(invalid="ignore"):
            checks = (
                (minimum, values < minimum if minimum is not None else None, ">="),
                (maximum, values > maximum if maximum is not None else None, "<="),
                (greater_than, values <= greater_than if greater_than is not None else None,
                 ">"),
            )
        for limit, bad, relation in checks:
            if limit is not None and np.any(bad):
                first = values.ravel()[np.argmax(bad.ravel())]
                got = _short(float(first)) if values.ndim else _short(values.item())
                self.fail(field, f"must be {relation} {limit:g}, got {got}")

    # ------------------------------------------------------------ scalars
    def number(self, field: str, *, finite: bool = True, minimum: float | None = None,
               maximum: float | None = None, greater_than: float | None = None,
               optional: bool = False, default: float | None = None) -> float | None:
        """A real number (an integer is accepted; ``true``/``false`` are not)."""
        value = self._value(field, optional)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(field, f"must be a number, got {_short(value)}")
        value = float(value)
        if finite and not np.isfinite(value):
            self.fail(field, f"must be finite, got {_short(value)}")
        self._bounds(field, np.asarray(value), minimum, maximum, greater_than)
        return value

    def integer(self, field: str, *, minimum: int | None = None, maximum: int | None = None,
                optional: bool = False, default: int | None = None) -> int | None:
        """An integer (not ``true``/``false``, not ``4.0``)."""
        value = self._value(field, optional)
        if value is None:
            return default
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(field, f"must be an integer, got {_short(value)}")
        self._bounds(field, np.asarray(value), minimum, maximum, None)
        return value

    def flag(self, field: str, *, optional: bool = False,
             default: bool | None = None) -> bool | None:
        """``true`` or ``false``."""
        value = self._value(field, optional)
        if value is None:
            return default
        if not isinstance(value, bool):
            self.fail(field, f"must be true or false, got {_short(value)}")
        return value

    def text(self, field: str, *, choices: Sequence[str] | None = None, nonempty: bool = True,
             optional: bool = False, default: str | None = None) -> str | None:
        """A string, optionally one of ``choices``."""
        value = self._value(field, optional)
        if value is None:
            return default
        if not isinstance(value, str):
            self.fail(field, f"must be a string, got {_short(value)}")
        if nonempty and not value:
            self.fail(field, "must not be empty")
        if choices is not None and value not in choices:
            self.fail(field, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    # ------------------------------------------------------------ arrays and nesting
    def array(self, field: str, *, dtype: str = "float",
              shape: Sequence[int | None] | None = None, finite: bool = True,
              minimum: float | None = None, maximum: float | None = None,
              greater_than: float | None = None, optional: bool = False,
              default: np.ndarray | None = None) -> np.ndarray | None:
        """A numeric array (a stored ndarray or a plain nested list of numbers).

        ``dtype``: ``"float"`` (any numeric values, returned as float64), ``"int"``
        (integers, returned as int64) or ``"bool"``. ``shape``: the expected shape, ``None``
        for a free axis, e.g. ``(None, 2)``. ``finite`` refuses NaN and infinity;
        ``minimum``/``maximum``/``greater_than`` bound every element.
        """
        value = self._value(field, optional)
        if value is None:
            return default
        if dtype not in ("float", "int", "bool"):
            raise ValueError(f"dtype must be 'float', 'int' or 'bool', got {dtype!r}")
        if isinstance(value, np.ndarray):
            arr = value
        elif isinstance(value, (list, int, float)) and not isinstance(value, bool):
            try:
                arr = np.asarray(value)
            except (TypeError, ValueError):
                self.fail(field, "must be an array of numbers (rows of equal length)")
            if isinstance(value, list) and not value:
                arr = np.zeros(0)
        else:
            self.fail(field, f"must be an array of numbers, got {_short(value)}")
        kinds = {"float": "biuf", "int": "iu", "bool": "b"}[dtype]
        if arr.size and (arr.dtype.kind not in kinds
                         or (dtype == "float" and arr.dtype.kind == "b")):
            what = {"float": "numbers", "int": "integers", "bool": "true/false values"}[dtype]
            self.fail(field, f"must hold {what}, got dtype {arr.dtype}")
        if shape is not None:
            want = tuple(shape)
            ok = arr.ndim == len(want) and all(
                w is None or w == n for w, n in zip(want, arr.shape, strict=True))
            if not ok:
                shown = "(" + ", ".join("n" if w is None else str(w) for w in want) + (
                    ",)" if len(want) == 1 else ")")
                self.fail(field, f"must be an array of shape {shown}, got shape {arr.shape}")
        arr = arr.astype({"float": np.float64, "int": np.int64, "bool": bool}[dtype])
        if finite and dtype == "float" and not np.all(np.isfinite(arr)):
            self.fail(field, "contains NaN or infinity")
        self._bounds(field, arr, minimum, maximum, greater_than)
        return arr

    def record(self, field: str, *, optional: bool = False) -> Record | None:
        """A nested object, as a :class:`Record` whose messages name ``field.<name>``."""
        value = self._value(field, optional)
        if value is None:
            return None
        return Record(value, self.path, f"{self.name(field)}.")

    def sequence(self, field: str, *, min_length: int = 0, max_length: int | None = None,
                 optional: bool = False) -> list | None:
        """A list (its items unchecked), with ``min_length`` ≤ length ≤ ``max_length``."""
        value = self._value(field, optional)
        if value is None:
            return None
        if not isinstance(value, list):
            self.fail(field, f"must be a list, got {_short(value)}")
        if len(value) < min_length:
            self.fail(field, f"must hold at least {min_length} item(s), got {len(value)}")
        if max_length is not None and len(value) > max_length:
            self.fail(field, f"must hold at most {max_length} item(s), got {len(value)}")
        return value

    def records(self, field: str, *, min_length: int = 0,
                max_length: int | None = None) -> list[Record]:
        """A list of nested objects, each a :class:`Record` named ``field[i].``."""
        items = self.sequence(field, min_length=min_length, max_length=max_length)
        return [Record(item, self.path, f"{self.name(field)}[{i}].")
                for i, item in enumerate(items)]


def require(payload: Mapping, path: str | os.PathLike, field: str, kind: str = "array",
            **rules: Any) -> Any:
    """Check one field of a payload and return it converted; see :class:`Record`.

    ``kind``: ``"array"``, ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"list"`` or
    ``"object"``; ``rules`` are the keyword arguments of the matching :class:`Record`
    method, e.g. ``require(p, path, "H", kind="array", shape=(3, 3), finite=True)``.
    """
    record = Record(payload, path)
    methods = {"array": record.array, "float": record.number, "int": record.integer,
               "bool": record.flag, "str": record.text, "list": record.sequence,
               "object": record.record}
    if kind not in methods:
        raise ValueError(f"kind must be one of {sorted(methods)}, got {kind!r}")
    return methods[kind](field, **rules)


def require_array(payload: Mapping, path: str | os.PathLike, field: str,
                  **rules: Any) -> np.ndarray | None:
    """:meth:`Record.array` of one field."""
    return Record(payload, path).array(field, **rules)


def require_float(payload: Mapping, path: str | os.PathLike, field: str,
                  **rules: Any) -> float | None:
    """:meth:`Record.number` of one field."""
    return Record(payload, path).number(field, **rules)


def require_int(payload: Mapping, path: str | os.PathLike, field: str,
                **rules: Any) -> int | None:
    """:meth:`Record.integer` of one field."""
    return Record(payload, path).integer(field, **rules)


def require_bool(payload: Mapping, path: str | os.PathLike, field: str,
                 **rules: Any) -> bool | None:
    """:meth:`Record.flag` of one field."""
    return Record(payload, path).flag(field, **rules)


def require_str(payload: Mapping, path: str | os.PathLike, field: str,
                **rules: Any) -> str | None:
    """:meth:`Record.text` of one field."""
    return Record(payload, path).text(field, **rules)
