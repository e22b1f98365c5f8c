"""Headless Chromium opens the demo site and its Meshcat recordings (skipped without
Chromium). A recording must show the robot and the scene: the meshes under /drake are
counted by the page's own JavaScript, and an empty viewer (grid only) is caught."""

import subprocess
import tempfile

import numpy as np
import pytest

from kiel_drake.demo import CHROMIUM_FLAGS, check_recording, chromium, count_recording_meshes

CHROMIUM = chromium()
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium is not installed (.ci/run installs Debian's chromium)")


def _chromium(*args: str, virtual_time_ms: int | None = 8000) -> subprocess.CompletedProcess:
    """Headless Chromium on a page; ``virtual_time_ms`` None: no virtual-time budget."""
    budget = [] if virtual_time_ms is None else [f"--virtual-time-budget={virtual_time_ms}"]
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, "--enable-logging=stderr", "--v=0",
                               *budget, "--window-size=1200,800",
                               f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=120)


def _console_errors(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines()
            if "CONSOLE" in line and ("Uncaught" in line or "Error" in line)]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    """The site of the real demo, run for pick-place with a recording (small camera)."""
    from kiel_drake.behaviors import pick_place
    from kiel_drake.demo import run_demo

    out = tmp_path_factory.mktemp("site")
    small = pick_place.BEHAVIOUR.load_scenario(None, [
        "station.cameras[0].width=64", "station.cameras[0].height=64",
        "station.cameras[0].focal.x=117.5", "station.cameras[0].focal.y=117.5"])
    from dataclasses import replace

    behaviour = replace(pick_place.BEHAVIOUR, load_scenario=lambda path, overrides: small)
    sections, ok = run_demo(out, record=True, log=lambda m: None, behaviours=[behaviour])
    assert ok, sections[0].error
    return out


@pytest.fixture(scope="module")
def empty_recording(tmp_path_factory):
    from pydrake.geometry import StartMeshcat

    meshcat = StartMeshcat()
    meshcat.Delete()
    meshcat.DeleteRecording()
    meshcat.StartRecording()
    meshcat.StopRecording()
    meshcat.PublishRecording()
    path = tmp_path_factory.mktemp("empty") / "recording.html"
    path.write_text(meshcat.StaticHtml())
    return path


def test_index_and_behaviour_pages_render(site):
    proc = _chromium("--dump-dom", f"file://{site / 'index.html'}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "pick and place" in proc.stdout and "ok" in proc.stdout
    assert not _console_errors(proc.stderr)
    page = _chromium("--dump-dom", f"file://{site / 'pick_place.html'}")
    assert "<table>" in page.stdout and "final block position error" in page.stdout
    assert "<iframe" in page.stdout and "pick_place_seed0_final.png" in page.stdout


def test_every_recording_shows_the_robot_and_the_scene(site, empty_recording):
    recordings = sorted(site.glob("*/recording.html"))
    assert recordings
    for path in recordings:
        check = check_recording(path)  # one Chromium: the meshes, the canvas, the console
        assert check.meshes >= 10, f"{path} shows an empty scene"
        assert check.canvas and not check.console_errors, check.console_errors
    assert count_recording_meshes(empty_recording) == 0  # the check can fail


def test_recording_screenshot_is_not_the_empty_viewer(site, empty_recording, tmp_path):
    from PIL import Image

    shots = []
    for name, page in (("scene", site / "pick_place" / "recording.html"),
                       ("empty", empty_recording)):
        shot = tmp_path / f"{name}.png"
        # No virtual-time budget: under one, Chromium plays the recording's animation frame
        # by frame in SwiftShader before the shot (4.4-6.3 s per shot, budgets 100-8000 ms);
        # without one the shot is taken once the page has drawn its first frame (2.0-3.1 s,
        # the whole scene drawn in 5 of 5 shots with both cores busy).
        _chromium(f"--screenshot={shot}", page.as_uri(), virtual_time_ms=None)
        shots.append(np.asarray(Image.open(shot).convert("L"), dtype=float))
    assert shots[0].shape == shots[1].shape
    changed = np.abs(shots[0] - shots[1]) > 25
    assert changed.mean() > 0.01  # the robot and the table cover part of the picture
