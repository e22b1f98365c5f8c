"""The vision's kernels are cached per user and found again from another clone of the same
code; an edited kernel is compiled again; nowhere writable falls back (kernel_cache)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from kiel_drake.vision import contour_kernels, kernel_cache, recognition_kernels, turning_kernels
from kiel_drake.vision.compiled import _cache_directory

KERNEL = '''
from kiel_drake.vision.kernel_cache import jit

@jit
def twice(x):
    return 2.0 * x + {offset}
'''

PROBE = '''
import json, sys
sys.path.insert(0, sys.argv[1])
import probe_kernels as k
value = k.twice(1.5)
print(json.dumps({"value": value, "hits": sum(k.twice.stats.cache_hits.values()),
                  "misses": sum(k.twice.stats.cache_misses.values()),
                  "path": str(k.twice._cache._cache_path)}))
'''


def _run(folder: Path, env: dict) -> dict:
    proc = subprocess.run([sys.executable, "-c", PROBE, str(folder)], capture_output=True,
                          text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _clone(folder: Path, offset: float = 0.0) -> Path:
    folder.mkdir(parents=True)
    (folder / "probe_kernels.py").write_text(KERNEL.format(offset=offset), encoding="utf-8")
    return folder


def _env(tmp_path: Path, **extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    return {**env, "XDG_CACHE_HOME": str(tmp_path / "cache"),
            "PYTHONDONTWRITEBYTECODE": "1", **extra}


def test_a_second_clone_loads_what_the_first_compiled_and_an_edit_compiles_again(tmp_path):
    env = _env(tmp_path)
    first = _run(_clone(tmp_path / "clone_a"), env)
    assert first["value"] == 3.0 and first["misses"] == 1 and first["hits"] == 0
    assert Path(first["path"]) == tmp_path / "cache" / "kiel_drake" / "numba" / "probe_kernels"
    # the same code in another folder (a new clone, a new virtual environment): loaded
    again = _run(_clone(tmp_path / "clone_b"), env)
    assert again["value"] == 3.0 and again["hits"] == 1 and again["misses"] == 0
    assert again["path"] == first["path"]
    assert not any((tmp_path / "clone_b").rglob("*.nbi"))  # nothing kept in the clone
    # an edited kernel: the entry on disk is stale and is compiled again, not loaded
    edited = _run(_clone(tmp_path / "clone_c", offset=1.0), env)
    assert edited["value"] == 4.0 and edited["misses"] == 1 and edited["hits"] == 0


def test_an_unwritable_cache_home_falls_back_to_numbas_own_folders(tmp_path):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("a file where the cache folder would go", encoding="utf-8")
    result = _run(_clone(tmp_path / "clone"), _env(tmp_path, XDG_CACHE_HOME=str(blocker)))
    assert result["value"] == 3.0
    assert Path(result["path"]) == tmp_path / "clone" / "__pycache__"  # numba's in-tree cache


def test_numba_cache_dir_set_by_the_user_wins(tmp_path):
    result = _run(_clone(tmp_path / "clone"),
                  _env(tmp_path, NUMBA_CACHE_DIR=str(tmp_path / "mine")))
    assert result["value"] == 3.0
    assert Path(result["path"]).parent == tmp_path / "mine"


def test_the_vision_kernels_live_in_the_per_user_folder():
    if os.environ.get("NUMBA_CACHE_DIR"):
        pytest.skip("NUMBA_CACHE_DIR is set: the user's own folder wins (tested above)")
    for kernels in (contour_kernels, turning_kernels, recognition_kernels):
        name = kernels.__name__.rsplit(".", 1)[-1]
        assert _cache_directory(kernels) == kernel_cache.cache_root() / name


def test_kernels_compile_in_memory_where_nothing_can_be_written(monkeypatch):
    """numba raises RuntimeError when no cache location is writable: the kernel is then
    compiled in memory only, through this module's cache class or numba's own."""
    import numba

    def twice(x):
        return 2.0 * x

    class NowhereToWrite:
        def __init__(self, py_func):
            raise RuntimeError("cannot cache function 'twice': no locator available")

    monkeypatch.setattr(kernel_cache, "_KERNEL_CACHE", NowhereToWrite)
    assert kernel_cache.jit(twice)(1.5) == 3.0
    # a numba whose caching classes this module does not know: plain njit(cache=True)
    calls = []
    real = numba.njit

    def njit(**options):
        calls.append(options["cache"])
        if options["cache"]:
            raise RuntimeError("cannot cache function 'twice': no locator available")
        return real(**options)

    monkeypatch.setattr(kernel_cache, "_KERNEL_CACHE", None)
    monkeypatch.setattr(kernel_cache.numba, "njit", njit)
    assert kernel_cache.jit(twice)(1.5) == 3.0 and calls == [True, False]


def test_a_relative_cache_home_is_ignored(monkeypatch, tmp_path):
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/cache")
    assert kernel_cache.cache_root() == tmp_path / ".cache" / "kiel_drake" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert kernel_cache.cache_root() == tmp_path / "xdg" / "kiel_drake" / "numba"
