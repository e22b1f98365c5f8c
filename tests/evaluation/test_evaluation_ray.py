"""Evaluation on Ray: a local Ray (``--workers 2``), a real head started with ``ray start``
on localhost (``--ray 127.0.0.1:PORT``), determinism, a worker dying mid-trial, bad input."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import fake_behaviour as fake
import pytest
import ray
import ray.cloudpickle

from kiel_drake.evaluation import TIMING_COLUMNS, evaluate
from kiel_drake.evaluation.distributed import RayError, check_ray_address

ray.cloudpickle.register_pickle_by_value(fake)  # the workers cannot import the test module


def _comparable(rows):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def crash_dir(tmp_path, monkeypatch):
    folder = tmp_path / "crashes"
    folder.mkdir()
    monkeypatch.setattr(fake, "CRASH_DIR", folder)
    return folder


def test_local_ray_gives_the_rows_of_one_worker_and_retries_a_dead_worker(tmp_path, crash_dir):
    seeds = [10, 11, 12, 13, 14, 15, 66]
    (crash_dir / "crashed_13").touch()  # in this process seed 13 must not crash
    serial = evaluate(fake.BEHAVIOUR, scenario=None, out=tmp_path / "one", seeds=seeds[:-1],
                      workers=1, progress=False, log=lambda m: None)
    (crash_dir / "crashed_13").unlink()  # let seed 13 crash its worker once on Ray
    parallel = evaluate(fake.BEHAVIOUR, scenario=None, out=tmp_path / "two", seeds=seeds,
                        workers=2, progress=False, log=lambda m: None)
    assert not ray.is_initialized()  # the evaluation stopped the Ray it started
    by_seed = {r["seed"]: r for r in parallel.rows}
    assert (crash_dir / "crashed_13").exists() and by_seed[13].get("retried") is True
    assert by_seed[13]["success"] in (True, False) and "error_mm" in by_seed[13]
    assert by_seed[66]["success"] is False and "died twice" in by_seed[66]["reason"]
    assert _comparable([by_seed[s] for s in seeds[:-1]]) == _comparable(serial.rows)
    workers = {r["worker"] for r in parallel.rows if r["seed"] != 66}
    assert len(workers) >= 2 and all(":" in w for w in workers)


def test_unreachable_cluster_is_one_line_within_30_s():
    start = time.perf_counter()
    with pytest.raises(RayError, match="cannot reach"):
        check_ray_address(f"127.0.0.1:{_free_port()}")
    with pytest.raises(RayError, match="HOST:PORT"):
        check_ray_address("nonsense")
    proc = subprocess.run([sys.executable, "-m", "kiel_drake.cli", "evaluate", "pick-place",
                           "--ray", f"127.0.0.1:{_free_port()}", "--trials", "1"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "cannot reach" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert time.perf_counter() - start < 30


def test_real_head_on_localhost_through_the_cli(tmp_path, ray_head, monkeypatch, capsys):
    """`kiel-drake evaluate --ray 127.0.0.1:PORT` joins a head started with `ray start`
    (tests/conftest.py's ``ray_head``, skipped without the ``ray`` command).

    The command line's ``main`` runs in this process, a Ray driver of that head (as the
    ``kiel-drake`` command would be): a second interpreter would only import Drake again,
    and the installed command is run by tests/test_recognition_cli.py."""
    from kiel_drake.cli import main
    from kiel_drake.evaluation.results import read_results

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    small = ["--set", "station.cameras[0].width=64", "--set", "station.cameras[0].height=64",
             "--set", "station.cameras[0].focal.x=117.5", "--set",
             "station.cameras[0].focal.y=117.5"]
    code = main(["evaluate", "pick-place", "--ray", ray_head, "--trials", "1", "--seed", "3",
                 "--out", str(tmp_path / "a"), *small])
    assert code == 0, capsys.readouterr().err[-2000:]
    assert not ray.is_initialized()  # the command left the head's cluster again
    _, rows = read_results(tmp_path / "a" / "evaluate_pick_place" / "results.csv")
    # one trial: that rows of several workers equal the serial ones is shown on the local
    # Ray above (test_local_ray_gives_the_rows_of_one_worker_and_retries_a_dead_worker)
    assert [r["seed"] for r in rows] == [3]
    assert rows[0]["success"] and rows[0]["worker"] != "local"
    # the reference: the same command without Ray
    assert main(["evaluate", "pick-place", "--workers", "1", "--trials", "1", "--seed", "3",
                 "--out", str(tmp_path / "b"), *small]) == 0
    _, reference = read_results(tmp_path / "b" / "evaluate_pick_place" / "results.csv")
    assert _comparable(rows) == _comparable(reference)


def test_knowledge_is_trained_on_the_workers_of_a_ray_evaluation(tmp_path, local_ray):
    # (after the command-line test, whose head this joins, and last in this module: the Ray
    # is kept for the next test that needs one, tests/learning/test_parallel_training.py;
    # tests/conftest.py)
    serial = evaluate(fake.TRAINING_BEHAVIOUR, scenario=None, out=tmp_path / "one", seeds=[1, 2],
                      workers=1, progress=False, log=lambda m: None)
    assert all("squares_sum" not in r for r in serial.rows)  # in-process: no map given
    on_ray = evaluate(fake.TRAINING_BEHAVIOUR, scenario=None, out=tmp_path / "two",
                      seeds=[1, 2], workers=2, progress=False, log=lambda m: None)
    assert [r["squares_sum"] for r in on_ray.rows] == [140, 140]
    assert all(r["training_processes"] >= 1 for r in on_ray.rows)  # ran on Ray workers
    assert _comparable([{k: v for k, v in r.items() if k not in ("squares_sum",
                                                                 "training_processes")}
                        for r in on_ray.rows]) == _comparable(serial.rows)
