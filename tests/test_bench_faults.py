"""``kiel-drake bench faults``: one row per fault from a behaviour's evaluation runner, the
declared successes checked against ground truth, interrupted runs continued.

(No ``from __future__ import annotations``: the fake scenario is dumped with Drake's
yaml_dump_typed, which needs real field types.)"""

from dataclasses import dataclass, field
from typing import Any

import pytest

from kiel_drake.behaviors.description import Behaviour, Evaluation, RunOutcome
from kiel_drake.benchmarks import faults as bench
from kiel_drake.cli import main
from kiel_drake.robot.faults_config import CameraFaultsConfig


@dataclass
class FakeScenario:
    gain: float = 1.0
    camera_faults: CameraFaultsConfig = field(default_factory=CameraFaultsConfig)


class Runner:
    """Ground truth fails for odd seeds under dropped frames; the loop believes every
    dropped-frame trial succeeded (a boastful loop), and calls frozen ones failures."""

    calls: list[tuple[str, int]] = []

    def __init__(self, scenario: FakeScenario) -> None:
        self.faults = scenario.camera_faults.spec()

    def run_trial(self, seed: int) -> dict[str, Any]:
        Runner.calls.append((str(self.faults), seed))
        success = not (self.faults.drop > 0 and seed % 2)
        declared = success if self.faults.freeze == 0 else False
        if self.faults.drop > 0:
            declared = True
        return {"success": success, "reason": "", "declared_success": declared,
                "error_mm": float(seed % 3), "wall_s": 0.0}


FAKE = Behaviour(
    name="fake-faults", title="fake", section="-", summary="-",
    load_scenario=lambda path, overrides: FakeScenario(),
    run=lambda out, **kw: RunOutcome(values={}), metrics=(),
    evaluation=Evaluation(prepare=lambda out, **kw: {"ready": True},
                          make_runner=lambda scenario, knowledge: Runner(scenario),
                          summarise=lambda rows: {}, summary_metrics=(),
                          error_columns=("error_mm",)))


def test_one_row_per_fault_with_honesty_counts(tmp_path):
    Runner.calls = []
    faults = [("none", "none"), ("drop", "drop=0.05"), ("freeze", "freeze=0.02")]
    rows = bench.fault_rows(FAKE, seeds=[100, 101, 102, 103], out=tmp_path, faults=faults,
                            log=lambda s: None)
    by = {r["fault"]: r for r in rows}
    assert [r["fault"] for r in rows] == ["none", "drop", "freeze"]
    assert by["none"]["success"] == 4 and by["none"]["false successes"] == 0 \
        and by["none"]["false failures"] == 0
    assert by["drop"]["success"] == 2 and by["drop"]["declared success"] == 4
    assert by["drop"]["false successes"] == 2 and by["drop"]["false failures"] == 0
    assert by["freeze"]["false failures"] == 4 and by["freeze"]["false successes"] == 0
    assert by["none"]["error mean"] == "1.000 error_mm"  # seeds % 3: 1, 2, 0, 1
    assert len(Runner.calls) == 12
    # a second run continues the files: nothing is run (or prepared) again, same rows
    logged = []
    again = bench.fault_rows(FAKE, seeds=[100, 101, 102, 103], out=tmp_path, faults=faults,
                             log=logged.append)
    assert len(Runner.calls) == 12 and not any("knowledge" in m for m in logged)
    assert again == rows
    # more seeds: only the new ones run
    bench.fault_rows(FAKE, seeds=[100, 101, 102, 103, 104], out=tmp_path, faults=faults[:1],
                     log=lambda s: None)
    assert Runner.calls[12:] == [("none", 104)]


def test_the_default_behaviours_are_those_with_camera_faults():
    names = [b.name for b in bench.fault_behaviours()]
    assert "boundary" in names and "spanner" in names and "pick-place" not in names
    with pytest.raises(ValueError, match="--behaviour nope: unknown behaviour"):
        bench.fault_behaviours("nope")
    with pytest.raises(ValueError, match="--behaviour pick-place: its scenario has no "
                       "camera_faults"):
        bench.fault_behaviours("pick-place")


def test_cli_refuses_a_bad_behaviour_option(capsys):
    assert main(["bench", "faults", "--behaviour", "nope"]) == 2
    assert "--behaviour nope" in capsys.readouterr().err
    assert main(["bench", "rbf", "--behaviour", "boundary"]) == 2
    assert "only of 'bench faults'" in capsys.readouterr().err
