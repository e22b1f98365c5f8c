"""The demo site: a failing behaviour is shown, the others still written, exit non-zero."""

import subprocess
import sys

import numpy as np

from kiel_drake import demo


def _good(out, meshcat):
    from kiel_drake.cli import write_png

    write_png(out / "figure.png", np.zeros((8, 8), np.uint8))
    return [{"metric": "error", "measured": "1 mm", "report": "3 mm", "target": "2 mm"}], \
        ["figure.png"], True


def _broken(out, meshcat):
    raise RuntimeError("the arm fell over")


def test_failure_in_the_middle_still_writes_every_page(tmp_path, monkeypatch):
    monkeypatch.setattr(demo, "SECTIONS", [("one", "First", "§1", _good),
                                           ("two", "Second", "§2", _broken),
                                           ("three", "Third", "§3", _good)])
    lines = []
    sections, ok = demo.run_demo(tmp_path, record=False, log=lines.append)
    assert not ok
    assert [s.ok for s in sections] == [True, False, True]
    index = (tmp_path / "index.html").read_text()
    assert "First" in index and "Third" in index and "failed" in index
    assert "the arm fell over" in (tmp_path / "two.html").read_text()
    assert "1 mm" in (tmp_path / "one.html").read_text()
    assert (tmp_path / "one" / "figure.png").is_file()
    assert any("FAILED" in line and "the arm fell over" in line for line in lines)


def test_unwritable_out_is_a_one_line_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    proc = subprocess.run([sys.executable, "-m", "kiel_drake.cli", "demo", "--no-record",
                           "--out", str(blocker / "site")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "not writable" in proc.stderr and "Traceback" not in proc.stderr
