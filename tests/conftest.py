"""Shared fixtures: small cameras keep closed-loop tests fast."""

import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# One BLAS and one OpenCV thread per process. The suite runs a process per core
# (pytest-xdist), and the notebook kernels, command-line subprocesses and Ray workers it
# starts inherit this environment. Idle pool threads spin while they wait for work: on this
# 2-core machine 400 products of 300x300 matrices took 0.22 s in one process with OpenBLAS's
# two threads, 1.54 s in each of two such processes side by side, and 0.40 s in each with one
# thread; 300 rounds of blur, edges, resizing and template matching on a 512² image 1.29 s
# alone with OpenCV's two threads, 1.78 s in each of two, 1.32-1.39 s in each with one. (The
# software renderer keeps its threads: one made a stereo pair 36 -> 48 ms next to a busy
# process.) Set here, before anything in the worker imports numpy or cv2; a user's value wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OPENCV_FOR_THREADS_NUM", "1")


@pytest.fixture
def small_table_scenario():
    """The chapter-1/2 scenario with its overhead camera shrunk to 128 x 128."""
    from kiel_drake.robot.station import load_scenario

    scenario = load_scenario()
    for camera in scenario.cameras:
        scale = 128 / camera.width
        camera.width = camera.height = 128
        camera.focal.x *= scale
        camera.focal.y *= scale
    return scenario


def _run_folder(tmp_path_factory, worker_id) -> Path:
    """A folder of this test run that every pytest-xdist worker sees (their own temporary
    folders have the run's folder as parent)."""
    root = tmp_path_factory.getbasetemp()
    return root if worker_id == "master" else root.parent


@pytest.fixture(scope="session")
def fridge_knowledge_folder(tmp_path_factory, worker_id):
    """The refrigerator's knowledge as the behaviour learns it (``fridge.prepare``, seed 0:
    the HME on the rendered dot sheet, the IK mixture of 12000 samples), learned once for
    the whole run (6-9 s) and loaded by the fridge modules and notebook 04; the first worker
    that asks learns it under a file lock. Read-only: take a copy to write beside it."""
    from filelock import FileLock

    from kiel_drake.behaviors import fridge

    root = _run_folder(tmp_path_factory, worker_id)
    folder = root / "fridge_knowledge"
    with FileLock(str(root / "fridge_knowledge.lock")):
        fridge.prepare(folder, seed=0, log=lambda m: None)  # loads what is there
    return folder


@pytest.fixture(scope="session")
def fridge_ik(fridge_knowledge_folder):
    """The behaviour's IK mixture (:func:`fridge_knowledge_folder`). Read-only."""
    from kiel_drake.behaviors.fridge.knowledge import IK_FILE
    from kiel_drake.learning.ik_mixture import IKMixture

    return IKMixture.load(fridge_knowledge_folder / IK_FILE)


@pytest.fixture(scope="session")
def fridge_rendered_hme(fridge_knowledge_folder):
    """The behaviour's HME, trained on the rendered dot-sheet calibration
    (:func:`fridge_knowledge_folder`). Read-only."""
    from kiel_drake.behaviors.fridge.knowledge import HME_FILE
    from kiel_drake.learning.hme import HMEReconstructor

    return HMEReconstructor.load(fridge_knowledge_folder / HME_FILE)


@pytest.fixture(scope="session")
def arrange_models_folder(tmp_path_factory, worker_id):
    """The default table's models and plane calibration (calibration block put by hand),
    learned once for the whole run (4-6 s) and kept in a knowledge folder.

    pytest-xdist's workers share it (their temporary folders have one parent per run): the
    first that asks learns under a file lock, the others load. The example scenario of
    test_arrange_example.py has the same objects and station, so the same fingerprint.
    Consumers take a copy (:func:`arrange_knowledge_dir`): ``prepare`` writes the relations
    it learns into its folder."""
    from filelock import FileLock

    from kiel_drake.behaviors import arrange

    root = _run_folder(tmp_path_factory, worker_id)
    folder = root / "arrange_models"
    with FileLock(str(root / "arrange_models.lock")):
        if not (folder / "scenario.sha").is_file():
            scenario = arrange.load_arrange_scenario(None, ["calibration.by_robot=false"])
            learned = arrange.models_and_calibration(scenario, folder, log=lambda m: None)
            assert set(learned.library.names) == ({o.name for o in scenario.models}
                                                  | {arrange.BLOCK})
            assert learned.calibration.rms_error_m < 0.001
            assert learned.calibration.height_rms_error_m < 0.001
            assert len(learned.rows) == len(scenario.calibration.positions) + len(
                scenario.calibration.risers)
    return folder


@pytest.fixture
def arrange_knowledge_dir(arrange_models_folder, tmp_path):
    """A knowledge folder of the test's own, holding the shared models and calibration."""
    return shutil.copytree(arrange_models_folder, tmp_path / "arrange_knowledge")


#: The run's Ray head (``ray start --head`` on 127.0.0.1), while a test needs it:
#: {"address", "process", "temp"}.
_RAY_HEAD: dict = {}
RAY_COMMAND = shutil.which("ray")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _start_ray_head() -> None:
    """`ray start --head --block` in its own process group, in a short temporary folder
    (Ray's socket paths must stay under 107 characters), once it answers."""
    from kiel_drake.evaluation.distributed import RayError, check_ray_address

    port = _free_port()
    temp = tempfile.mkdtemp(prefix="kr", dir="/tmp")
    env = {**os.environ, "RAY_ADDRESS": ""}
    head = subprocess.Popen(
        [RAY_COMMAND, "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
         "--node-ip-address=127.0.0.1", "--include-dashboard=false", f"--temp-dir={temp}",
         "--disable-usage-stats"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        env=env, start_new_session=True)
    _RAY_HEAD.update(address=f"127.0.0.1:{port}", process=head, temp=temp)
    deadline = time.time() + 90
    while True:
        try:
            check_ray_address(_RAY_HEAD["address"], timeout=1.0)
            break
        except RayError:
            if time.time() > deadline or head.poll() is not None:
                _stop_ray_head()
                raise RuntimeError("the Ray head did not start") from None
            time.sleep(0.5)
    time.sleep(2.0)  # the raylet registers after the GCS port opens


def _stop_ray_head() -> None:
    """Kill the head's process group (everything Ray started for it is in it, so no other
    Ray on the machine is touched): `ray start --block` takes over 8 s to stop on SIGTERM."""
    if not _RAY_HEAD:
        return
    head = _RAY_HEAD["process"]
    os.killpg(head.pid, signal.SIGTERM)
    try:
        head.wait(timeout=1)
    except subprocess.TimeoutExpired:
        os.killpg(head.pid, signal.SIGKILL)
        head.wait(timeout=10)
    shutil.rmtree(_RAY_HEAD["temp"], ignore_errors=True)
    _RAY_HEAD.clear()


@pytest.fixture
def ray_head():
    """The address of a Ray head on 127.0.0.1 started with ``ray start --head`` (2 CPUs).
    Kept for the next test if that needs it too (or :func:`local_ray`), and stopped once
    the next test needs neither (:func:`pytest_runtest_teardown`)."""
    if RAY_COMMAND is None:
        pytest.skip("the ray command is not installed")
    if not _RAY_HEAD:
        _start_ray_head()
    yield _RAY_HEAD["address"]


@pytest.fixture
def local_ray():
    """A Ray of two CPUs on this machine for a test that runs on one without testing how it
    starts: this process joins the run's Ray head (:func:`ray_head`; one head for the
    command-line test and these, instead of a local Ray started anew, 4-7 s of both cores),
    or, without the ``ray`` command, starts a local Ray. It is left running for the next
    test if that asks for it too (an evaluation on Ray reuses a running Ray and leaves it
    so) and stopped once the next test does not (:func:`pytest_runtest_teardown`: an idle
    Ray takes some 5 % of a core)."""
    from kiel_drake.evaluation.distributed import start_ray

    if RAY_COMMAND is None:
        start_ray(workers=2)
    else:
        if not _RAY_HEAD:
            _start_ray_head()
        start_ray(address=_RAY_HEAD["address"])
    yield


def _uses_ray(item, names=("local_ray", "ray_head")) -> bool:
    return item is not None and any(name in item.fixturenames for name in names)


def pytest_runtest_teardown(item, nextitem):
    if _uses_ray(item, ("local_ray",)) and not _uses_ray(nextitem, ("local_ray",)):
        from kiel_drake.evaluation.distributed import stop_ray

        stop_ray()
    if _uses_ray(item) and not _uses_ray(nextitem):
        _stop_ray_head()


def pytest_sessionfinish(session, exitstatus):
    _stop_ray_head()  # a run stopped early (-x, a selection) leaves no head behind


#: The slowest tests (node-id prefixes, by seconds of a run, most first), measured with
#: --durations=0. They are collected first, so that pytest-xdist hands them out first and
#: the short tests fill in behind them: no long test starts last while the other worker
#: idles. The test command's ``--dist loadgroup`` hands out one test (or one group, below)
#: at a time; with xdist's default chunks (a quarter of a worker's share sent at once) the
#: first worker got all of them: 193 tests in 547 s while the other ran 1351 in 128 s.
#: In a clean clone the first notebook compiles the vision's numba kernels (about 27 s,
#: :mod:`kiel_drake.vision.compiled`); the Ray tests, which need none of them, come second,
#: so that the other worker runs them meanwhile instead of waiting for the kernels.
SLOW_FIRST = (
    "tests/test_notebooks.py::test_notebook_runs_and_shows_its_figures[01",
    "tests/evaluation/test_evaluation_ray.py",
    "tests/learning/test_parallel_training.py",
    "tests/test_notebooks.py",
    "tests/behaviors/test_arrange.py",
    "tests/behaviors/test_fridge_loop.py",
    "tests/test_browser.py",
    "tests/behaviors/test_spanner.py",
    "tests/behaviors/test_arrange_example.py",
    "tests/test_recognition_cli.py",
    "tests/behaviors/test_pick_place.py",
)

#: Modules run whole on one worker (an ``xdist_group`` each, honoured by ``--dist
#: loadgroup``). Most have module-scoped fixtures that learn or build something costly
#: (arrange's demonstrations, the spanner's learning 8-9 s, the browser's site 5-8 s, the
#: wheel 1 s, the IK mixtures 1-3 s, the boundary loop 0.6 s): handed out one test at a
#: time, a module's tests ran on both workers and each worker built its fixtures again. The
#: three fridge modules share one group (and the run's fridge knowledge above). The two Ray
#: modules share one group: two local Ray clusters at once, one per worker, would only
#: contend for the two cores.
ONE_WORKER = {
    "tests/behaviors/test_arrange.py": "arrange",
    "tests/behaviors/test_fridge_loop.py": "fridge",
    "tests/systems/test_navigation_systems.py": "fridge",
    "tests/behaviors/test_fridge.py": "fridge",
    "tests/test_browser.py": "browser",
    "tests/behaviors/test_spanner.py": "spanner",
    "tests/test_packaging.py": "packaging",
    "tests/learning/test_ik_mixture.py": "ik_mixture",
    "tests/behaviors/test_boundary_loop.py": "boundary_loop",
    "tests/evaluation/test_evaluation_ray.py": "ray",
    "tests/learning/test_parallel_training.py": "ray",
}


def pytest_collection_modifyitems(session, config, items):
    def key(item):
        return next((k for k, prefix in enumerate(SLOW_FIRST)
                     if item.nodeid.startswith(prefix)), len(SLOW_FIRST))

    items.sort(key=key)  # stable: every module's own order is kept
    for item in items:
        group = ONE_WORKER.get(item.nodeid.split("::", 1)[0])
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))
