import subprocess
import sys

import numpy as np
import pytest


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "kiel_drake.cli", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=600)


def test_help_lists_behaviours():
    proc = _cli("--help")
    assert proc.returncode == 0
    assert "pick-place" in proc.stdout and "bench" in proc.stdout


@pytest.mark.parametrize("args, message", [
    (["run", "dance"], "unknown behaviour 'dance'"),
    (["run", "pick-place", "--scenario", "/nonexistent.yaml"], "scenario file not found"),
    (["run", "pick-place", "--trials", "1", "--pick", "0.6,0,0", "--place", "2.0,0,0"],
     "out of reach"),
    (["run", "pick-place", "--pick", "0.6,0"], "x,y,yaw"),
    (["bench", "nothing"], "unknown benchmark"),
])
def test_bad_input_is_one_line_exit_2(tmp_path, args, message):
    proc = _cli(*args, "--out", str(tmp_path / "out")) if args[0] == "run" else _cli(*args)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr
    assert "Traceback" not in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_malformed_scenario_exit_2(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("directives: [\n  - {add_model: 3\n")
    proc = _cli("run", "pick-place", "--scenario", str(bad), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "malformed scenario" in proc.stderr and "Traceback" not in proc.stderr


def test_corrupt_calibration_file_is_reported_and_kept(tmp_path):
    from kiel_drake.vision.plane import fit_plane_calibration

    knowledge = tmp_path / "knowledge"
    knowledge.mkdir()
    pts = np.array([[0, 0], [500, 0], [500, 500], [0, 500], [250, 250.0]])
    fit_plane_calibration(pts, pts / 1000).save(knowledge / "plane_calibration.json")
    path = knowledge / "plane_calibration.json"
    corrupt = path.read_text()[:-30]
    path.write_text(corrupt)
    proc = _cli("run", "arrange", "--knowledge", str(knowledge), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2
    assert "plane_calibration.json" in proc.stderr and "Traceback" not in proc.stderr
    assert path.read_text() == corrupt  # nothing overwritten
