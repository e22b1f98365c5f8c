"""The vision's numba kernels, compiled once per machine and announced.

numba compiles a kernel at its first call and keeps the machine code on disk
(in one folder per user, found again from any clone or installation of the same code:
:mod:`kiel_drake.vision.kernel_cache`).
The first extraction and recognition on a machine compile some fifty kernels: about a
minute and a half of CPU on a 2-core machine, where every later process loads them in
about a second.
Two things go wrong without this module: that minute passes without a word, and processes
that start together on a fresh installation (pytest-xdist workers, Ray workers, notebook
kernels) all compile the same kernels at the same time.

So the first time a vision module (contours, turning, recognition) fetches its kernels in
a process, :func:`ensure_compiled` looks for a stamp of that kernel module in the cache
directory (named by a hash of its source and the numba and Python versions). Without one
it takes a lock (a file in the temporary directory, ``fcntl.flock``), says that it is
compiling (on stderr, when that is a terminal or in a notebook), compiles every kernel by
running the module's small warm-up (a drawn scene through its functions), writes the
stamp and releases the lock; a process that finds the lock taken says that it waits, and
then loads what the first one compiled. (A warm-up may fetch the kernels of a module below
it, contours those of turning: the locks are taken in that one order.) Where numba has no
writable cache directory nothing is kept: the kernels are compiled in every process, as
numba does, and nothing is announced.

Hand-written: numba has no compile-once-per-machine step of its own. Not in the report.
"""

from __future__ import annotations

import hashlib
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType

from kiel_drake.io import write_text

__all__ = ["ensure_compiled", "compile_once"]

_done: set[str] = set()  # kernel modules checked in this process


def _stderr(message: str) -> None:
    """On a terminal or in a notebook only: a command's captured or logged stderr (an
    error message a script parses, a Ray worker's log) is not for these lines."""
    stream = sys.stderr
    if stream is not None and (getattr(stream, "isatty", lambda: False)()
                               or "ipykernel" in sys.modules):
        print(f"kiel_drake: {message}", file=stream, flush=True)


def ensure_compiled(kernels: ModuleType, warm_up: Callable[[], None]) -> None:
    """Make sure the numba ``kernels`` module is compiled and cached, by ``warm_up``
    (which calls every kernel) if its stamp is missing; see the module docstring.

    Cheap after the first call per module in a process. Never raises: a failed warm-up
    leaves the kernels to be compiled on use, where an error shows at the call.
    """
    name = kernels.__name__.rsplit(".", 1)[-1]
    if name in _done:
        return
    _done.add(name)  # (also while warming up: the warm-up fetches the kernels again)
    try:
        where = _cache_directory(kernels)
        if where is not None:
            compile_once(where, _stamp(kernels), warm_up, log=_stderr,
                         what=name.replace("_", " "))
    except Exception as err:  # pragma: no cover - numba internals or the file system
        _stderr(f"compiling the {name} ahead failed ({err}); they compile on use")


def compile_once(cache_dir: Path, stamp: str, compile_all: Callable[[], None], *,
                 log: Callable[[str], None] = _stderr, what: str = "vision kernels") -> bool:
    """Run ``compile_all`` unless ``cache_dir`` holds ``stamp``; one process at a time.

    Returns True when this call compiled. The stamp is written only after
    ``compile_all`` returned; the lock is released whatever happens.
    """
    marker = Path(cache_dir) / stamp
    if marker.is_file():
        return False
    key = hashlib.sha1(f"{Path(cache_dir).resolve()} {stamp}".encode()).hexdigest()[:12]
    lock = Path(tempfile.gettempdir()) / f"kiel_drake-kernels-{key}.lock"
    with _locked(lock, lambda: log(f"waiting for another process compiling the {what}")):
        if marker.is_file():
            return False
        log(f"compiling the {what} with numba (once per machine and version, about a minute; "
            f"cached in {cache_dir})")
        start = time.perf_counter()
        compile_all()
        write_text(marker, f"compiled in {time.perf_counter() - start:.1f} s\n")  # atomic
        log(f"{what} compiled in {time.perf_counter() - start:.0f} s")
        return True


@contextmanager
def _locked(path: Path, on_wait: Callable[[], None]):
    """An exclusive ``flock`` on ``path`` (``on_wait`` called once if it is taken)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX: no lock, each process compiles
        yield
        return
    with open(path, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            on_wait()
            fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _stamp(kernels: ModuleType) -> str:
    import numba

    digest = hashlib.sha1(Path(kernels.__file__).read_bytes())
    digest.update(f"{numba.__version__} {sys.version}".encode())
    name = kernels.__name__.rsplit(".", 1)[-1]
    return f"kiel_drake.{name}-{digest.hexdigest()[:16]}.compiled"


def _cache_directory(kernels: ModuleType) -> Path | None:
    """numba's cache directory of ``kernels``, or None when it keeps nothing on disk."""
    for value in vars(kernels).values():
        cache = getattr(value, "_cache", None)
        if cache is not None and hasattr(value, "py_func"):  # a numba dispatcher
            path = getattr(cache, "_cache_path", None)  # (numba's NullCache has none)
            return None if path is None else Path(path)
    return None
