"""Headless Chromium opens the demo site and a Meshcat recording (skipped without Chromium)."""

import shutil
import subprocess
import tempfile

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="Chromium is not installed (.ci/run installs Debian's chromium)")

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-logging=stderr", "--v=0", "--virtual-time-budget=8000",
         "--window-size=1200,800"]


def _chromium(*args: str) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=120)


def _console_errors(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines()
            if "CONSOLE" in line and ("Uncaught" in line or "Error" in line)]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from pydrake.geometry import StartMeshcat
    from pydrake.systems.analysis import Simulator

    from kiel_drake.cli import write_png
    from kiel_drake.demo import DemoSection, write_site
    from kiel_drake.robot.station import build_station, load_scenario

    out = tmp_path_factory.mktemp("site")
    scenario = load_scenario()
    scenario.cameras = []
    meshcat = StartMeshcat()
    station = build_station(scenario, meshcat=meshcat)
    context = station.CreateDefaultContext()
    station.GetInputPort("rx90.position").FixValue(context, np.asarray(scenario.q0) + 0.3)
    station.GetInputPort("gripper.position").FixValue(context, [0.02])
    meshcat.StartRecording(frames_per_second=20.0)
    Simulator(station, context).AdvanceTo(0.5)
    meshcat.StopRecording()
    meshcat.PublishRecording()
    (out / "demo").mkdir()
    (out / "demo" / "recording.html").write_text(meshcat.StaticHtml())
    write_png(out / "demo" / "figure.png", np.full((32, 32), 128, np.uint8))
    section = DemoSection("demo", "A behaviour", "§1", ok=True,
                          rows=[{"metric": "error", "measured": "0.5 mm", "target": "<= 2 mm"}],
                          figures=["demo/figure.png"], recording="demo/recording.html")
    write_site(out, [section, DemoSection("broken", "A failing one", "§2", error="boom")])
    return out


def test_index_page_renders(site):
    proc = _chromium("--dump-dom", f"file://{site / 'index.html'}")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "A behaviour" in proc.stdout and "failed" in proc.stdout
    assert not _console_errors(proc.stderr)
    page = _chromium("--dump-dom", f"file://{site / 'demo.html'}")
    assert "<table>" in page.stdout and "0.5 mm" in page.stdout and "<iframe" in page.stdout


def test_recording_renders_a_3d_canvas(site, tmp_path):
    url = f"file://{site / 'demo' / 'recording.html'}"
    dom = _chromium("--dump-dom", url)
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert "<canvas" in dom.stdout
    assert not _console_errors(dom.stderr), _console_errors(dom.stderr)
    shot = tmp_path / "recording.png"
    _chromium(f"--screenshot={shot}", url)
    assert shot.is_file() and shot.stat().st_size > 10_000
