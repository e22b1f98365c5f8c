"""The demo site: every behaviour's page from the registry's data; a failing behaviour is
shown, the others still written, exit non-zero."""

import numpy as np

from kiel_drake import demo
from kiel_drake.behaviors.description import Behaviour, Metric, RunOutcome, Target
from kiel_drake.cli import main
from kiel_drake.io import write_png


def _good(out, **kwargs):
    return RunOutcome(values={"error_mm": 1.0},
                      figures=[write_png(out / "figure.png", np.zeros((8, 8), np.uint8))],
                      tables={"per seed": [{"seed": 0, "error_mm": 1.0}]})


def _broken(out, **kwargs):
    raise RuntimeError("the arm fell over")


def _missed(out, **kwargs):
    return RunOutcome(values={"error_mm": 5.0})


def _behaviour(name, run):
    return Behaviour(name=name, title=name.title(), section="§1", summary="-",
                     load_scenario=lambda path, overrides: None, run=run,
                     metrics=(Metric(key="error_mm", label="error", unit="mm", report="3 mm",
                                     target=Target(op="<=", bound=2.0)),))


def test_failure_in_the_middle_still_writes_every_page(tmp_path):
    lines = []
    behaviours = [_behaviour("one", _good), _behaviour("two", _broken),
                  _behaviour("three", _missed), _behaviour("four", _good)]
    sections, ok = demo.run_demo(tmp_path, record=False, log=lines.append,
                                 behaviours=behaviours)
    assert not ok
    assert [s.ok for s in sections] == [True, False, False, True]
    index = (tmp_path / "index.html").read_text()
    assert "One" in index and "Four" in index and "failed" in index
    assert "the arm fell over" in (tmp_path / "two.html").read_text()
    page = (tmp_path / "one.html").read_text()
    assert "1.000 mm" in page and "&lt;= 2 mm" in page and "3 mm" in page  # measured/target/report
    assert 'src="one/figure.png"' in page and "per seed" in page
    assert "missed targets: error" in (tmp_path / "three.html").read_text()
    assert (tmp_path / "one" / "figure.png").is_file()
    assert any("FAILED" in line and "the arm fell over" in line for line in lines)


def test_only_unknown_behaviour_lists_the_known_ones(tmp_path, capsys):
    # the command line's main in this process (the installed command runs as a process in
    # tests/test_cli.py and tests/evaluation/test_evaluation_ray.py)
    assert main(["demo", "--only", "dance", "--out", str(tmp_path / "site")]) == 2
    assert "unknown behaviour(s) dance (known: pick-place" in capsys.readouterr().err
    assert not (tmp_path / "site").exists()


def test_unwritable_out_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["demo", "--no-record", "--out", str(blocker / "site")]) == 2
    stderr = capsys.readouterr().err
    assert "--out" in stderr and str(blocker) in stderr
    assert "Traceback" not in stderr and len(stderr.strip().splitlines()) == 1


def test_a_wide_table_of_few_rows_is_turned_and_a_long_one_is_not():
    wide = [{"relation": name, **{f"field_{k}": k + j for k in range(12)}}
            for j, name in enumerate(("beside", "on_top"))]
    html = demo._table(wide)
    rows = html.split("<tr>")[1:]
    assert len(rows) == 1 + 12  # a heading row, then one row per field
    assert "<th>beside</th><th>on_top</th>" in rows[0]
    assert rows[1].startswith("<th>field_0</th><td>0</td><td>1</td>")
    one = demo._table(wide[:1]).split("<tr>")[1:]
    assert one[0] == "<th>field</th><th>value</th></tr>" and len(one) == 1 + 13
    assert one[1] == "<th>relation</th><td>beside</td></tr>"
    long = [{"seed": j, **{f"field_{k}": k for k in range(12)}} for j in range(10)]
    assert len(demo._table(long).split("<tr>")[1:]) == 1 + 10  # one row per item
    narrow = [{"seed": 0, "error_mm": 1.0}]
    assert demo._table(narrow) == ("<table><tr><th>seed</th><th>error_mm</th></tr>"
                                   "<tr><td>0</td><td>1.000</td></tr></table>")
