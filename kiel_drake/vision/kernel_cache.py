"""Where numba keeps the vision's compiled kernels: one folder per user, found by content.

numba's own cache (``cache=True``) lives next to the source file (``__pycache__``) or in a
user-wide folder named by a hash of the source file's *path*. Either way a new clone or a
new installation of the same code, in another folder, finds nothing and compiles all the
vision's kernels again: about 40 s of CPU on this project's 2-core machine
(:mod:`kiel_drake.vision.compiled`), in every fresh checkout, CI run and virtual
environment.

:func:`jit` is ``numba.njit(cache=True)`` with one change: the kernels are kept in
``$XDG_CACHE_HOME/kiel_drake/numba/<module>`` (``~/.cache/...`` without it), a folder named
by the kernel module alone, so the same code compiled once on a machine is found again
from any folder. This is safe because numba checks every entry before loading it:

- the source stamp is a hash of the source file's content (here, whatever numba's own
  stamp is), so an edited kernel module is compiled again and its entry overwritten;
- each entry is keyed by the signature and by the machine (CPU name and features), and
  the index by the numba and Python versions.

Two checkouts whose kernel sources differ, used in turn, overwrite each other's entries
in the one folder: each compiles again when it next runs (correct, only slower; the
compile is then not announced, since :mod:`kiel_drake.vision.compiled` finds its stamp).

The folder is tried first; when it cannot be written (a read-only home, a sandbox),
numba's own locations are tried as before (``NUMBA_CACHE_DIR``, ``__pycache__``, numba's
user-wide folder), and with none of them writable the kernel is compiled in memory only.
``NUMBA_CACHE_DIR`` set by the user wins over this folder, as numba documents it. With a
numba whose private caching classes differ from what this module expects, :func:`jit`
falls back to plain ``numba.njit(cache=True)``.

Hand-written (numba has no content-addressed cache folder of its own). Not in the report.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba

__all__ = ["jit", "cache_root"]


def cache_root() -> Path:
    """The folder the vision's kernels are cached under (per user)."""
    base = os.environ.get("XDG_CACHE_HOME", "")
    if not os.path.isabs(base):  # unset, empty or relative: ignored, as the XDG spec says
        base = str(Path.home() / ".cache")
    return Path(base) / "kiel_drake" / "numba"


def _kernel_cache_class() -> type | None:
    """numba's ``FunctionCache`` with this module's locator tried first, or None when
    numba's caching classes are not the ones this was written against."""
    try:
        from numba.core import caching, config
    except ImportError:  # pragma: no cover - numba's layout changed
        return None
    needed = ("FunctionCache", "CompileResultCacheImpl", "_CacheLocator",
              "_SourceFileBackedLocatorMixin")
    if not all(hasattr(caching, name) for name in needed):  # pragma: no cover
        return None

    class KernelLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
        """``<cache_root>/<module>``: the same folder for the same module from anywhere."""

        def __init__(self, py_func: Callable, py_file: str) -> None:
            self._py_file = py_file
            self._lineno = py_func.__code__.co_firstlineno
            self._cache_path = str(cache_root() / Path(py_file).stem)

        def get_cache_path(self) -> str:
            return self._cache_path

        def get_source_stamp(self) -> str:
            return hashlib.sha256(Path(self._py_file).read_bytes()).hexdigest()

        @classmethod
        def from_function(cls, py_func: Callable, py_file: str):
            if config.CACHE_DIR:  # the user's NUMBA_CACHE_DIR wins, as numba documents
                return None
            try:  # (no home folder: numba's own locations are tried next)
                return super().from_function(py_func, py_file)
            except (RuntimeError, OSError):
                return None

    class KernelCacheImpl(caching.CompileResultCacheImpl):
        _locator_classes = [KernelLocator, *caching.CompileResultCacheImpl._locator_classes]

    class KernelCache(caching.FunctionCache):
        _impl_class = KernelCacheImpl

    return KernelCache


_KERNEL_CACHE = _kernel_cache_class()


def jit(fn: Callable | None = None, **options: Any):
    """``numba.njit(cache=True, nogil=True, **options)`` kept in :func:`cache_root`
    (see the module docstring); compiled in memory only where nothing can be written.

    Use as ``@jit`` or ``@jit(fastmath={"reassoc"})``.
    """
    if fn is None:
        return lambda f: jit(f, **options)
    options = {"nogil": True, **options}
    if _KERNEL_CACHE is not None:
        dispatcher = numba.njit(**options)(fn)
        try:
            dispatcher._cache = _KERNEL_CACHE(dispatcher.py_func)  # = enable_caching()
            return dispatcher
        except RuntimeError:  # no locator could write anywhere: numba raises this
            return dispatcher
    try:
        return numba.njit(cache=True, **options)(fn)
    except RuntimeError:  # numba found no writable cache directory
        return numba.njit(cache=False, **options)(fn)
