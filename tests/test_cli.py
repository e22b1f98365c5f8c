"""The command line: every bad value is refused in one line with exit code 2 before any work
starts (each case listed here), and nothing is written for a refused command."""

import subprocess
import sys

import pytest

from kiel_drake.cli import main


def _cli(*args, cwd=None, timeout=600):
    return subprocess.run([sys.executable, "-m", "kiel_drake.cli", *args],
                          capture_output=True, text=True, cwd=cwd, timeout=timeout)


def test_help_lists_behaviours_evaluations_and_benchmarks():
    # the command as a process: module entry point, exit code, output streams
    proc = _cli("--help")
    assert proc.returncode == 0
    for word in ("pick-place", "evaluations", "benchmarks", "recognition-synthetic", "model",
                 "recognise"):
        assert word in proc.stdout


BAD = [
    (["run", "dance"], "unknown behaviour 'dance' (known: pick-place"),
    (["evaluate", "dance"], "unknown behaviour 'dance'"),
    (["run", "pick-place", "--scenario", "/nonexistent.yaml"], "scenario file not found"),
    (["run", "pick-place", "--scenario", "/tmp"], "is a directory"),
    (["run", "pick-place", "--set", "station.q0=[0,0,.nan,0,0,0]"], "field 'station.q0'"),
    (["run", "pick-place", "--set", "nonsense=1"], "field 'nonsense' is unknown"),
    (["run", "pick-place", "--set", "novalue"], "expected key=value"),
    (["run", "pick-place", "--pick", "0.6,0,0", "--place", "2.0,0,0"], "out of reach"),
    (["run", "pick-place", "--pick", "0.6,0"], "x,y,yaw"),
    (["run", "pick-place", "--pick", "nan,0,0", "--place", "0.5,0,0"], "finite"),
    (["run", "pick-place", "--trials", "0"], "--trials must be at least 1"),
    (["run", "pick-place", "--trials", "-3"], "--trials must be at least 1"),
    (["run", "pick-place", "--seed", "-1"], "--seed must lie in"),
    (["run", "pick-place", "--seed", "x"], "--seed must be an integer"),
    (["evaluate", "pick-place", "--trials", "0"], "--trials must be at least 1"),
    (["evaluate", "pick-place", "--workers", "0"], "--workers must be at least 1"),
    (["evaluate", "pick-place", "--resume"], "--resume needs --results"),
    (["evaluate", "pick-place", "--workers", "2", "--ray", "127.0.0.1:1"], "not both"),
    (["evaluate", "pick-place", "--pick", "0,0,0"], "unrecognized arguments: --pick"),
    (["evaluate", "pick-place", "--results", "/tmp/x.txt", "--workers", "1"],
     ".csv or .parquet"),
    (["bench", "nothing"], "unknown benchmark 'nothing'"),
    (["bench", "rbf", "--trials", "0"], "--trials must be at least 1"),
    (["bench", "rbf", "--trials", "-3"], "--trials must be at least 1"),
    (["demo", "--only", "dance"], "unknown behaviour(s) dance"),
    (["run", "arrange", "--relation", "dance"], "--relation dance: no such relation"),
    (["run", "arrange", "--knowledge-dir", "/nonexistent/dir"], "--knowledge-dir"),
    (["run", "arrange", "--set", "relations[0].grasped=l_bracket"], "not a model"),
    (["run", "arrange", "--set", "relations[0].relative=[0.0, 0.0, 0.0]"],
     "into the half_circle_block"),
    (["run", "arrange", "--set", "objects[0].outline=[[0,0],[0.05,0.05],[0.05,0],[0,0.05]]",
      "--set", "objects[0].shape="], "field 'objects[0].outline'"),
    (["run", "arrange", "--set", "relations[0].demonstration.target=[1.5, 0.0, 0.0]"],
     "out of the overhead camera's view"),
    (["evaluate", "arrange", "--set", "random.count=[1, 9]"], "field 'random.count'"),
    (["frobnicate"], "invalid choice"),
]


@pytest.mark.parametrize("args, message", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_is_one_line_exit_2(tmp_path, capsys, args, message):
    # In this process (the command line's own main; the installed command is run as a
    # process below and in test_recognition_cli): one Python start per case cost 2 s.
    out = tmp_path / "out"
    extra = ["--out", str(out)] if args[0] in ("run", "evaluate", "demo") else []
    code = main([*args, *extra])
    stderr = capsys.readouterr().err
    assert code == 2, stderr
    assert message in stderr, stderr
    assert "Traceback" not in stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    for folder in ("pick_place", "evaluate_pick_place", "arrange", "evaluate_arrange",
                   "arrange_knowledge"):
        assert not (out / folder).exists(), folder


def test_out_is_checked_before_any_work(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", "pick-place", "--out", str(blocker / "deeper" / "out")]) == 2
    stderr = capsys.readouterr().err
    assert "--out" in stderr and "does not exist" in stderr
    assert main(["run", "pick-place", "--out", str(blocker)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_benchmark_needing_an_extra_names_it(monkeypatch):
    from kiel_drake.benchmarks.catalog import Benchmark, MissingExtraError

    bench = Benchmark(name="x", summary="-", run=lambda **k: [],
                      requires=("a_package_that_is_not_there",))
    with pytest.raises(MissingExtraError, match=r"kiel-drake\[bench\]"):
        bench.check_requirements()
